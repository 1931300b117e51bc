"""Tests run in Debian's /usr/bin/python3, which imports YADE 2023.02a directly
(rollpack.engines.yade.law.import_yade puts YADE's module folder on sys.path): law
tests drive one in-process Omega, reset before each test; scenario tests start the
run script in subprocesses, as a user would."""
import os

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")  # YADE in-process: one thread (see rollpack.engines)

_PACKED = {}


def _packed(tmp_path_factory, engine):
    """Three small runs on `engine`, two at a time: the base run, the same seed again,
    and the base run with its steady-state window doubled."""
    if engine in _PACKED:
        return _PACKED[engine]
    import runs
    root = tmp_path_factory.mktemp(f"packs-{engine}")
    out = {k: str(root / k) for k in ("base", "again", "window2")}
    out["engine"] = engine
    first = runs.wait_all({"base": runs.start(out["base"], engine=engine),
                           "again": runs.start(out["again"], engine=engine)})
    window = runs.SMALL.get("steady_window", 0.04)
    second = runs.wait_all({"window2": runs.start(out["window2"], engine=engine, steady_window=2 * window)})
    codes = {**first, **second}
    for k, c in codes.items():
        assert c == 0, open(out[k] + ".log").read()[-3000:]
    _PACKED[engine] = out
    return out


@pytest.fixture(scope="session")
def packed(tmp_path_factory):
    """The small runs on the default (native) engine."""
    return _packed(tmp_path_factory, "native")


@pytest.fixture(scope="session", params=["native", "yade"])
def packed_any(request, tmp_path_factory):
    """The same small runs on each engine in turn: the scenario tests hold for both."""
    return _packed(tmp_path_factory, request.param)


# make test runs two pytest-xdist workers (--dist loadgroup): each file's tests go to one worker,
# so a module's fixture runs once, and the two files that read the session's small runs share
# theirs. Files are handed out in collection order, so the longest (the YADE and subprocess ones,
# listed in SLOW) go first, and the two workers end close together.
SHARED = {"test_scenario.py": "packed", "test_reliability.py": "packed"}
SLOW = ("test_scenario.py", "test_reliability.py", "test_methods_engines.py", "test_avalanche.py", "test_sweep.py",
        "test_repose.py", "test_postproc.py", "test_frictionless.py", "test_biaxial.py", "test_slurm.py")


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = os.path.basename(str(item.fspath))
        item.add_marker(pytest.mark.xdist_group(SHARED.get(name, name)))
    rank = {name: k for k, name in enumerate(SLOW)}
    items.sort(key=lambda item: rank.get(os.path.basename(str(item.fspath)), len(SLOW)))
