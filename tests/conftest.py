"""Tests run in Debian's /usr/bin/python3, which imports YADE 2023.02a directly
(rollpack_law.import_yade puts YADE's module folder on sys.path): law tests drive
one in-process Omega, reset before each test; scenario tests start the run
script in subprocesses, as a user would."""
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
for sub in ("yade-law", "scripts", ""):
    path = os.path.join(ROOT, sub)
    if path not in sys.path:
        sys.path.insert(0, path)


@pytest.fixture(scope="session")
def packed(tmp_path_factory):
    """Three small runs, two at a time: the base run, the same seed again, and
    the base run with its steady-state window doubled."""
    import runs
    root = tmp_path_factory.mktemp("packs")
    out = {k: str(root / k) for k in ("base", "again", "window2")}
    first = runs.wait_all({"base": runs.start(out["base"]), "again": runs.start(out["again"])})
    window = runs.SMALL.get("steady_window", 0.04)
    second = runs.wait_all({"window2": runs.start(out["window2"], steady_window=2 * window)})
    codes = {**first, **second}
    for k, c in codes.items():
        assert c == 0, open(out[k] + ".log").read()[-3000:]
    return out
