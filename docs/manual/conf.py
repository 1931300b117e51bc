"""Sphinx configuration of rollpack's manual (``make docs``: HTML in docs/manual/_build/html).

The pages are Markdown (MyST), so they read the same on a code host. The parameter reference
is generated from the package's own declarations (_ext/rollpack_params.py), so it cannot drift:
this file puts ``scripts/`` on sys.path, the one place the manual finds the package.
"""
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
sys.path.insert(0, os.path.join(HERE, "_ext"))

project = "rollpack"
author = "the rollpack authors"
copyright = "the rollpack authors"

extensions = ["myst_parser", "rollpack_params"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "README.md"]
myst_enable_extensions = ["dollarmath"]
# headings get anchors, so pages can link to a section (`page.md#a-heading`)
myst_heading_anchors = 3

html_theme = "alabaster"
html_title = "rollpack manual"
html_static_path = []
html_theme_options = {"description": "2-D DEM of rolling friction in granular packing",
                      "fixed_sidebar": True}
html_sidebars = {"**": ["about.html", "navigation.html", "relations.html", "searchbox.html"]}
