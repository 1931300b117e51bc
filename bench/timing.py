"""The measurements: every timed run in a process of its own, under GNU time for its peak RSS.

bench/worker.py times the native engine and YADE; Debian's `lmp` times LAMMPS, whose output is
read here (its input is written by bench/convert.py). Variants alternate (A B C A B C ...) so
that every variant sees the same machine. Nothing here decides what is measured (bench/bench.py)
or what a number means (bench/sections.py).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import time

import plan
from plan import BenchError

TIME = "/usr/bin/time"
LMP = "lmp"


def wait_for_quiet(most: float, poll: float = 10.0, load=None, sleep=None) -> float:
    """The one-minute load average once it has fallen to QUIET_LOAD, or after `most` seconds.

    A sitting that starts right after other work would otherwise be reported "not quiet" for
    that work's tail in the one-minute average, though nothing runs beside it (2026-12-22).
    load, sleep: os.getloadavg and time.sleep, looked up at the call (tests stand in for them)."""
    load, sleep = load or os.getloadavg, sleep or time.sleep
    waited = 0.0
    now = load()[0]
    if now > plan.QUIET_LOAD and most > 0:
        print(f"bench: load average {now:.2f}; waiting up to {most:.0f} s for it to fall to {plan.QUIET_LOAD}",
              flush=True)
    while now > plan.QUIET_LOAD and waited < most:
        pause = min(poll, most - waited)
        sleep(pause)
        waited += pause
        now = load()[0]
    return now


def timed(cmd: list, rss_file: str) -> list:
    """`cmd` under GNU time, which writes the process's peak RSS [kB] to rss_file. Not the
    parent's own rusage: Linux carries a process's peak RSS across exec, so a child forked from
    this (numpy-laden) process would report at least this process's size."""
    return [TIME, "-f", "%M", "-o", rss_file, *cmd]


def read_rss(rss_file: str) -> int | None:
    try:
        lines = [ln for ln in open(rss_file).read().split() if ln.isdigit()]
    except OSError:
        return None
    finally:
        if os.path.exists(rss_file):
            os.remove(rss_file)
    return int(lines[-1]) if lines else None


def _start(cmd: list, threads: int = 1, cwd: str | None = None):
    """Start `cmd` under GNU time (its peak RSS), in `cwd` (plan.WORK unless given); returns
    what _finish needs."""
    out = tempfile.TemporaryFile(mode="w+")
    fd, rss_file = tempfile.mkstemp(prefix="rss.", suffix=".tmp", dir=plan.WORK)
    os.close(fd)
    proc = subprocess.Popen(timed(cmd, rss_file), stdout=out, stderr=subprocess.STDOUT, cwd=cwd or plan.WORK,
                            env=dict(os.environ, OMP_NUM_THREADS=str(threads)))
    return proc, out, rss_file


def _finish(started, what: str) -> tuple:
    """Wait for a started command: (its output, its peak RSS [kB])."""
    proc, out, rss_file = started
    code = proc.wait()
    out.seek(0)
    text = out.read()
    out.close()
    rss = read_rss(rss_file)
    if code != 0:
        raise BenchError(f"bench: {what} failed (exit {code}):\n{text[-3000:]}")
    return text, rss


def worker_cmd(spec: dict) -> list:
    return [plan.PY, os.path.join(plan.HERE, "worker.py"), json.dumps(spec)]


def measure(spec: dict) -> dict:
    """One worker run (bench/worker.py): its JSON, with the process's peak RSS."""
    text, rss = _finish(_start(worker_cmd(spec), spec.get("options", {}).get("threads", 1)), f"worker {spec}")
    res = json.loads(text.strip().splitlines()[-1])
    res["peak_rss_kb"] = rss
    res["threads"] = spec.get("options", {}).get("threads", 1)
    return res


def measure_together(specs: list) -> list:
    """Worker runs started at once, each its own one-thread process; their results."""
    started = [(_start(worker_cmd(s), s.get("options", {}).get("threads", 1)), s) for s in specs]
    results = []
    for st, s in started:
        text, rss = _finish(st, f"worker {s}")
        res = json.loads(text.strip().splitlines()[-1])
        res.update(peak_rss_kb=rss, threads=s.get("options", {}).get("threads", 1))
        results.append(res)
    return results


def lammps_available() -> bool:
    return shutil.which(LMP) is not None


def parse_lammps(text: str) -> dict:
    """Steps, loop time, atoms and particle contacts of the last run in LAMMPS' output."""
    loops = [ln for ln in text.splitlines() if ln.startswith("Loop time of")]
    if not loops:
        raise BenchError(f"bench: no 'Loop time' in LAMMPS' output:\n{text[-2000:]}")
    w = loops[-1].split()
    wall, steps, atoms = float(w[3]), int(w[8]), int(w[11])
    head = text.rfind("Step Atoms c_nc")
    rows = [ln.split() for ln in text[head:].splitlines()[1:]]
    rows = [r for r in rows if len(r) == 3 and all(c.replace(".", "").replace("e+", "").isdigit() for c in r)]
    version = next((ln.strip()[len("LAMMPS ("):].rstrip(")") for ln in text.splitlines()
                    if ln.startswith("LAMMPS (")), "?")
    return dict(engine="lammps", version=version, steps=steps, wall=wall, n=atoms,
                contacts=int(round(float(rows[-1][2]) / 2)) if rows else None, timings={})


def measure_lammps(paths: dict, steps: int) -> dict:
    cmd = [LMP, "-in", os.path.basename(paths["lammps_in"]), "-log", "none", "-var", "warmup", str(plan.WARMUP),
           "-var", "steps", str(steps)]
    text, rss = _finish(_start(cmd, 1, cwd=os.path.dirname(paths["lammps_in"])), "LAMMPS")
    res = parse_lammps(text)
    res.update(peak_rss_kb=rss, threads=1)
    return res


def alternate(variants: dict, reps: int) -> dict:
    """Run each variant (name -> callable) once per repetition, in turn: A B C A B C ..."""
    res = {k: [] for k in variants}
    for _ in range(reps):
        for k, f in variants.items():
            res[k].append(f())
    return res
