"""Tests run in Debian's /usr/bin/python3, which imports YADE 2023.02a directly
(rollpack_law.import_yade puts YADE's module folder on sys.path): law tests drive
one in-process Omega, reset before each test; scenario tests start the run
script in subprocesses, as a user would."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for sub in ("yade-law", "scripts", ""):
    path = os.path.join(ROOT, sub)
    if path not in sys.path:
        sys.path.insert(0, path)
