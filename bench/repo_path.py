"""The one place the bench scripts set sys.path: each imports this (``import repo_path``)
before anything of rollpack, and finds it because Python puts a script's own folder,
bench/, first on the path.

It adds scripts/ (the package, rollpack); nothing in bench/ imports from tests/. The tests
that load bench modules find them, and this one, through pytest.ini, which puts bench/ on
the path.
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_SCRIPTS = os.path.join(ROOT, "scripts")
if _SCRIPTS not in sys.path:
    sys.path.insert(0, _SCRIPTS)
