"""Small packing runs shared by the scenario and reliability tests.

Each run is the real script (scripts/pack.py) in a subprocess, as a user runs
it, at small N and dt = 1e-6 s (3.3x below the stability limit 3.26e-6 s of
the smallest disk). Runs are cached per test session under one temporary
folder and started two at a time (the machine has two cores).
"""
import json
import os
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = "/usr/bin/python3"
PACK = os.path.join(ROOT, "scripts", "pack.py")

#: the small test packing: 150 disks, rolling resistance on, dt 1e-6 s
SMALL = dict(n=150, b=0.1, mu=0.36, seed=3, dt=1e-6, progress_interval=30)


def words(params: dict) -> list:
    return [f"{k}={v}" for k, v in params.items()]


def start(out: str, env=None, **params) -> subprocess.Popen:
    p = dict(SMALL, **params)
    p["out"] = out
    log = open(out + ".log", "w")
    e = dict(os.environ, OMP_NUM_THREADS="1")
    e.update(env or {})
    return subprocess.Popen([PY, PACK, *words(p)], stdout=log, stderr=subprocess.STDOUT, env=e, cwd=ROOT)


def run(out: str, **params) -> subprocess.CompletedProcess:
    p = dict(SMALL, **params)
    p["out"] = out
    return subprocess.run([PY, PACK, *words(p)], capture_output=True, text=True, cwd=ROOT,
                          env=dict(os.environ, OMP_NUM_THREADS="1"), timeout=1800)


def wait_all(procs: dict) -> dict:
    """Wait for {name: Popen}; return {name: returncode}."""
    return {k: p.wait(timeout=1800) for k, p in procs.items()}


def summary(folder: str) -> dict:
    with open(os.path.join(folder, "summary.json")) as f:
        return json.load(f)


def standin_params(out, **kw) -> dict:
    """Validated parameters of a 30-disk stand-in run: the protocol in milliseconds."""
    from rollpack import params
    return params.validate({**dict(engine="standin", n=30, out=str(out), dt=1e-6, progress_interval=1e9), **kw})


def straight_run(out, **kw) -> dict:
    """A stand-in run from start to end in this process, never interrupted; its summary."""
    from rollpack import protocol
    os.makedirs(out, exist_ok=True)
    assert protocol.main_run(standin_params(out, **kw), str(out)) == 0
    return summary(out)


def sweep_standin(table, out) -> subprocess.CompletedProcess:
    """scripts/sweep.py on `table` into `out`, stand-in rows, no aggregate: how a user starts one."""
    return subprocess.run([PY, os.path.join(ROOT, "scripts", "sweep.py"), str(table), str(out), "--engine", "standin",
                           "--no-aggregate"], capture_output=True, text=True, timeout=120)
