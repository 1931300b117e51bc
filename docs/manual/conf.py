"""Sphinx configuration of rollpack's manual (``make docs``: HTML in docs/manual/_build/html).

The pages are Markdown (MyST), so they read the same on a code host. The parameter reference
is generated from the package's own declarations (_ext/rollpack_params.py), so it cannot drift.
The package and the extension are loaded from their files (as rollpack.engines loads the native
build), so that the manual needs no sys.path edit.
"""
import importlib.util
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def _load(name, path, package=False):
    spec = importlib.util.spec_from_file_location(
        name, os.path.join(path, "__init__.py") if package else path,
        submodule_search_locations=[path] if package else None)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)


if "rollpack" not in sys.modules:
    _load("rollpack", os.path.join(ROOT, "scripts", "rollpack"), package=True)
_load("rollpack_params", os.path.join(HERE, "_ext", "rollpack_params.py"))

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
