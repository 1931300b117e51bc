#!/usr/bin/python3
"""rollpack's benchmarks: ratios measured side by side in one run on one machine.

    /usr/bin/python3 bench/bench.py [--sizes 1000,5000,19186] [--throughput-sizes 5000,19186]
                                    [--reps 3] [--cores 2] [--out bench] [--keep-runs] [--runs-only]
    /usr/bin/python3 bench/bench.py --quick        # small sizes, a few minutes, report in bench/work/quick/

Writes RESULTS.md and results.csv into --out (bench/ by default; bench/work/quick/ with --quick, so
a quick check never overwrites the measurement). Every comparison alternates its variants on the
same state (A B C A B C ...) and reports the median of --reps repetitions; nothing here is a
test and nothing asserts a time. Every measurement runs in a process of its own
(bench/worker.py, or `lmp` for LAMMPS), one at a time unless said, one thread unless said.

Fixtures: real runs of scripts/pack.py on the native engine (engine=native threads=1, b = 0.05,
mu = 0.36, seed 1, the study's dt = 5e-7 s), one per size in --sizes, kept in
bench/work/pack-n<N>/ and re-made when the native build has changed since (--keep-runs: keep
them anyway, marked). Their exported final state (bodies and walls, bench/convert.py) is
loaded into every engine: a native checkpoint, a YADE scene per rolling mode, a LAMMPS data
file (bench/work/states-n<N>/). Contacts are not carried over: they re-form from the overlaps
in the first step, with tangential and rolling springs from zero (the packing then relaxes a
little; each table gives the contacts the engines had after their timed steps).

Sections:
1. throughput: particle-steps per second per core on the settled packings of
   --throughput-sizes: native (1 thread), YADE with the study's exact kr, YADE's stock rolling
   law, Debian's LAMMPS (pair_style granular, the nearest law it has) as the outside reference;
2. YADE's law cost (the kept YADE section): exact kr, stock rolling, no moments, and the share
   of YADE's exact stepping spent in its Python kr pass;
3. threads: native with 2 threads against 1 at the largest size, and two one-thread jobs at once
   (what `make paper` runs on 2 cores) against one alone;
4. memory: peak RSS of the processes of sections 1 and 3 at the largest size, and of the real
   protocol run at that size;
5. time to result: the real runs' own records (summary.json: wall_clock_seconds, steps, phases,
   the share spent outside the engine), and `make paper` from the measured full-size run;
   with --compare-threads K the full-size run is made again on K threads (bench/work/
   pack-n<N>-threads<K>/), so the thread speed-up is measured on a whole run, both runs taking
   the same steps (any thread count gives the same result);
6. faster, same physics (the kept YADE micro-benchmarks, and the native counterpart): YADE's kr
   pass against its first version, YADE's collider Verlet distance and the native engine's
   neighbour skin on disks landing and piling up;
7. throughput and memory against N (--scaling-sizes, up to a million disks): the native engine
   on 1 and 2 threads on packings tiled from the smallest real run's final checkpoint
   (bench/convert.py tile: mirrored copies, contact histories kept).

Dropped from the YADE-only bench, which no longer apply: YADE with 2 threads (YADE is the
reference, run with one thread, whose summation order is reproducible); the kr pass share of
real runs (the real runs are native: no kr pass); the partial 19,186-disk YADE run and the
study projected from it (the full-size run is now measured whole, on the native engine).

Duration on a quiet 2-core machine (`make bench`'s command, native 1.0+9d7f3267917f, a Zen 1
EPYC VM that runs the engine at about half a Zen 4's speed): 88 min from an empty bench/work/.
The real runs take 64 s (1,000 disks), 120 s (2,000), 6.2 min (5,000), 23 min (19,186 disks on
2 threads, --full-threads 2) and 37 min (the same on one, --compare-threads 1); then come about
19 min of conversions and measurements. With the runs kept (same native build): the
measurements only.
"""
from __future__ import annotations

import argparse
import csv
import glob
import io
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)
import convert
from rollpack.export import atomic_write_text, write_json

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PY = "/usr/bin/python3"
WORK = os.path.join(HERE, "work")
LMP = "lmp"
PAPER_TABLE = os.path.join(ROOT, "params", "paper.table")

DEFAULT_SIZES = (1000, 5000, 19186)
DEFAULT_THROUGHPUT = (5000, 19186)
#: section 7: packings tiled from the smallest real run, up to a million disks
DEFAULT_SCALING = (1000, 4000, 16000, 64000, 256000, 1024000)
#: section 7's particle-steps per measurement, and its least number of timed steps
SCALING_BUDGET, SCALING_MIN_STEPS, SCALING_WARMUP = 4.0e8, 1000, 500
QUICK_SIZES = (200, 500)
#: particle-steps timed per measurement, by engine (about 5 s each on one core); --quick: QUICK_SCALE of it
BUDGET = {"native": 1.0e8, "yade": 3.0e6, "lammps": 2.0e7}
QUICK_SCALE = 0.05
MIN_STEPS = 50
WARMUP = 20
#: the throughput variants, in the order they alternate
THROUGHPUT = {"native": "native, 1 thread", "yade_exact": "YADE exact kr", "yade_stock": "YADE stock rolling",
              "yade_none": "YADE no moments", "lammps": "LAMMPS granular"}
#: the collider's Verlet distance (YADE) and the neighbour skin (native), as fractions of the smallest radius
SKINS = (-0.25, -0.5, -1.0)
#: the collapse state of section 6: simulated seconds of deposition from the placement
COLLAPSE_TIME = 0.035


class BenchError(SystemExit):
    pass


# ------------------------------------------------------------------ arguments

def positive_ints(text: str, what: str) -> list:
    try:
        vals = sorted({int(s) for s in text.split(",") if s.strip()})
    except ValueError:
        raise BenchError(f"bench: {what} must be comma-separated positive integers, got {text!r}") from None
    if not vals or any(v <= 0 for v in vals):
        raise BenchError(f"bench: {what} must be positive, got {text!r}")
    return vals


#: the one-minute load average above which the report says the machine was not quiet
QUIET_LOAD = 0.5


def wait_for_quiet(most: float, poll: float = 10.0, load=None, sleep=None) -> float:
    """The one-minute load average once it has fallen to QUIET_LOAD, or after `most` seconds.

    A sitting that starts right after other work would otherwise be reported "not quiet" for
    that work's tail in the one-minute average, though nothing runs beside it (2026-12-22).
    load, sleep: os.getloadavg and time.sleep, looked up at the call (tests stand in for them)."""
    load, sleep = load or os.getloadavg, sleep or time.sleep
    waited = 0.0
    now = load()[0]
    if now > QUIET_LOAD and most > 0:
        print(f"bench: load average {now:.2f}; waiting up to {most:.0f} s for it to fall to {QUIET_LOAD}", flush=True)
    while now > QUIET_LOAD and waited < most:
        pause = min(poll, most - waited)
        sleep(pause)
        waited += pause
        now = load()[0]
    return now


def parse_args(argv) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="rollpack's benchmarks (see the module's docstring)")
    ap.add_argument("--quick", action="store_true", help=f"sizes {QUICK_SIZES}, fewer steps, report in bench/work/quick/")
    ap.add_argument("--sizes", default=None, help="comma-separated N of the real runs (default 1000,5000,19186)")
    ap.add_argument("--throughput-sizes", default=None,
                    help="comma-separated N of the throughput section, among --sizes (default 5000,19186)")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--cores", type=int, default=2, help="cores of the machine `make paper` is projected on")
    ap.add_argument("--out", default=None, help="folder of RESULTS.md and results.csv")
    ap.add_argument("--keep-runs", action="store_true",
                    help="keep real runs made by another native build (marked in the report)")
    ap.add_argument("--runs-only", action="store_true", help="make (or keep) the real runs and their states, then stop")
    ap.add_argument("--full-threads", type=int, default=1,
                    help="threads of the largest real run (section 5; make paper's projection uses both counts)")
    ap.add_argument("--compare-threads", type=int, default=None,
                    help="also make the largest real run on this many threads (its own folder), so section 5 "
                         "measures the thread speed-up on a whole run, not only on a settled state")
    ap.add_argument("--quiet-wait", type=float, default=300.0,
                    help="wait at most this many seconds [s] for the one-minute load average to fall to "
                         f"{QUIET_LOAD} before the first measurement (0: do not wait)")
    ap.add_argument("--scaling-sizes", default=None,
                    help="comma-separated N of section 7, tiled from the smallest real run (default "
                         + ",".join(map(str, DEFAULT_SCALING)) + "; 'none' to skip)")
    a = ap.parse_args(argv)
    a.argv = list(argv)
    default_sizes = QUICK_SIZES if a.quick else DEFAULT_SIZES
    a.sizes = positive_ints(a.sizes, "--sizes") if a.sizes else list(default_sizes)
    if a.full_threads < 1:
        raise BenchError(f"bench: --full-threads must be >= 1, got {a.full_threads}")
    if a.compare_threads is not None and (a.compare_threads < 1 or a.compare_threads == a.full_threads):
        raise BenchError(f"bench: --compare-threads must be >= 1 and differ from --full-threads "
                         f"({a.full_threads}), got {a.compare_threads}")
    if a.scaling_sizes == "none":
        a.scaling_sizes = []
    elif a.scaling_sizes:
        a.scaling_sizes = positive_ints(a.scaling_sizes, "--scaling-sizes")
    else:
        a.scaling_sizes = [] if a.quick else list(DEFAULT_SCALING)
    if a.throughput_sizes:
        a.throughput_sizes = positive_ints(a.throughput_sizes, "--throughput-sizes")
    else:
        a.throughput_sizes = [n for n in (a.sizes if a.quick else DEFAULT_THROUGHPUT) if n in a.sizes] or a.sizes[-1:]
    extra = sorted(set(a.throughput_sizes) - set(a.sizes))
    if extra:
        raise BenchError(f"bench: --throughput-sizes {extra} are not among --sizes {a.sizes}: "
                         f"their packings come from those runs")
    if a.reps < 1:
        raise BenchError("bench: --reps must be positive")
    if not a.quiet_wait >= 0:
        raise BenchError(f"bench: --quiet-wait must be >= 0 seconds, got {a.quiet_wait}")
    if a.cores < 1:
        raise BenchError("bench: --cores must be positive")
    a.full = a.sizes[-1]
    a.compare = None  # the largest run again on --compare-threads, made in main()
    a.scale = QUICK_SCALE if a.quick else 1.0
    a.out = a.out or (os.path.join(WORK, "quick") if a.quick else HERE)
    return a


def steps_for(engine: str, n: int, scale: float) -> int:
    """Timed steps of one measurement: the engine's particle-step budget over n."""
    return max(MIN_STEPS, int(round(BUDGET[engine] * scale / n)))


# ------------------------------------------------------------------ the real runs (fixtures)

def native_version() -> str:
    from rollpack.engines.native import module
    return module().__version__


def pack_command(n: int, out: str, threads: int = 1) -> list:
    return [PY, os.path.join(ROOT, "scripts", "pack.py"), "engine=native", f"threads={threads}", f"n={n}",
            f"b={convert.B}", f"mu={convert.MU}", f"seed={convert.SEED}", f"dt={convert.DT!r}", f"out={out}",
            "progress_interval=60"]


TIME = "/usr/bin/time"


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


def run_matches(summary: dict, n: int) -> list:
    """The parameters in which a finished run differs from the bench's (empty: it is one of ours)."""
    want = dict(engine="native", n=n, b=convert.B, mu=convert.MU, seed=convert.SEED, dt=convert.DT)
    return [k for k, v in want.items() if summary.get(k) != v]


def run_record(n: int, keep: bool, current_version: str, threads: int = 1, tag: str = "") -> dict:
    """The real n-disk run: its summary and the bench's record of how it ran (load averages,
    peak RSS); made when missing, re-made when another native build made it (unless `keep`).
    `tag` names a second run of the same size (pack-n<N><tag>/), e.g. on another thread count."""
    name = f"pack-n{n}{tag}"
    out = os.path.join(WORK, name)
    rec_path = os.path.join(WORK, f"{name}.run.json")
    summary_path = os.path.join(out, "summary.json")
    if os.path.exists(summary_path):
        s = json.load(open(summary_path))
        bad = run_matches(s, n)
        if bad:
            raise BenchError(f"bench: {out} holds a run with other parameters ({', '.join(bad)}); "
                             f"move it away")
        if s.get("finished") and s.get("threads", 1) == threads and (keep or s.get("engine_version") == current_version):
            rec = json.load(open(rec_path)) if os.path.exists(rec_path) else {}
            return dict(summary=s, run=rec, folder=out, stale=s.get("engine_version") != current_version)
        old = f"{out}.old-{s.get('engine_version', 'unknown')}"
        print(f"bench: {out} was made by native {s.get('engine_version')} on {s.get('threads', 1)} thread(s), "
              f"not {current_version} on {threads}: kept as {old}, made again", flush=True)
        shutil.rmtree(old, ignore_errors=True)
        os.replace(out, old)
        for stale in (rec_path, os.path.join(WORK, f"{name}.log")):
            if os.path.exists(stale):
                os.remove(stale)
    os.makedirs(WORK, exist_ok=True)
    print(f"bench: the real run of {n} disks (native, {threads} thread(s)) -> {out}", flush=True)
    cmd = pack_command(n, out, threads)
    load0, t0 = os.getloadavg(), time.time()
    rss_file = os.path.join(WORK, f"{name}.rss")
    with open(os.path.join(WORK, f"{name}.log"), "a") as log:
        code = subprocess.call(timed(cmd, rss_file), stdout=log, stderr=subprocess.STDOUT,
                               env=dict(os.environ, OMP_NUM_THREADS=str(threads)))
    rss = read_rss(rss_file)
    rec = dict(n=n, threads=threads, returncode=code, command=" ".join(cmd), load_start=" ".join(f"{v:.2f}" for v in load0),
               load_end=" ".join(f"{v:.2f}" for v in os.getloadavg()), started=t0, ended=time.time(), maxrss_kb=rss)
    write_json(rec_path, rec)
    if code != 0 or not os.path.exists(summary_path):
        raise BenchError(f"bench: the {n}-disk run failed (exit {code}); see {WORK}/{name}.log")
    print(f"bench: {n} disks done in {time.time() - t0:.0f} s", flush=True)
    s = json.load(open(summary_path))
    return dict(summary=s, run=rec, folder=out, stale=s.get("engine_version") != current_version)


def convert_cmd(*args) -> None:
    r = subprocess.run([PY, os.path.join(HERE, "convert.py"), *map(str, args)], capture_output=True, text=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    if r.returncode != 0:
        raise BenchError(f"bench: convert.py {' '.join(map(str, args))} failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")


def converter_hash() -> str:
    """What the states are made by: bench/convert.py's text (a change to it makes them again)."""
    import hashlib
    return hashlib.sha1(open(os.path.join(HERE, "convert.py"), "rb").read()).hexdigest()[:12]


def make_states(n: int, rec: dict, lammps: bool, version: str) -> dict:
    """The run's final state as each engine's input, in bench/work/states-n<N>/ (made again
    when the run is not the one they were made from; the native checkpoint per native build,
    whose checkpoint format may change)."""
    folder = os.path.join(WORK, f"states-n{n}")
    s = rec["summary"]
    ident = dict(run=rec["folder"], engine_version=s.get("engine_version"), steps=s.get("steps"),
                 wall_clock_seconds=s.get("wall_clock_seconds"), converter=converter_hash())
    src = os.path.join(folder, "source.json")
    if not (os.path.exists(src) and json.load(open(src)) == ident):
        shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder, exist_ok=True)
    paths = dict(native=os.path.join(folder, f"native-{version}.native.npz"),
                 **{f"yade_{m}": p for m, p in convert.yade_paths(os.path.join(folder, "yade")).items()},
                 lammps_data=os.path.join(folder, "lammps.data"), lammps_in=os.path.join(folder, "lammps.in"))
    # the native checkpoint is made anew by every bench run (seconds): its format and the
    # adapter's defaults belong to the native engine, which may have changed since
    print(f"bench: states of {n} disks -> {folder}", flush=True)
    for old in glob.glob(os.path.join(folder, "native-*.native.npz")):
        os.remove(old)
    convert_cmd("native", rec["folder"], paths["native"])
    if not all(os.path.exists(paths[f"yade_{m}"]) for m in convert.YADE_MODES):
        convert_cmd("yade", rec["folder"], os.path.join(folder, "yade"))
    if lammps:
        convert.write_lammps(convert.read_state(rec["folder"]), paths["lammps_data"], paths["lammps_in"])
    write_json(src, ident)
    return paths


def make_collapse(n: int, version: str) -> dict:
    """Disks landing and piling up (section 6): the native engine run from the placement for
    COLLAPSE_TIME, then a native checkpoint per neighbour skin and a YADE scene per Verlet distance."""
    folder = os.path.join(WORK, f"collapse-n{n}")
    state = os.path.join(folder, "state")
    src = os.path.join(folder, "source.json")
    if not (os.path.exists(src) and json.load(open(src)) == dict(converter=converter_hash())):
        shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder, exist_ok=True)
    write_json(src, dict(converter=converter_hash()))
    if not os.path.exists(os.path.join(state, "walls.csv")):
        convert_cmd("collapse", n, state, COLLAPSE_TIME)
    paths = {}
    for old in glob.glob(os.path.join(folder, "native-*.native.npz")):
        os.remove(old)
    for v in SKINS:
        paths[f"native_{-v:g}"] = os.path.join(folder, f"native-{version}-skin{-v:g}.native.npz")
        convert_cmd("native", state, paths[f"native_{-v:g}"], v)  # anew every time, as in make_states
        prefix = os.path.join(folder, f"yade-verlet{-v:g}")
        paths[f"yade_{-v:g}"] = convert.yade_paths(prefix)["exact"]
        if not os.path.exists(paths[f"yade_{-v:g}"]):
            convert_cmd("yade", state, prefix, v, "exact")
    return paths


# ------------------------------------------------------------------ measurements (each in its own process)

def _start(cmd: list, threads: int = 1, cwd: str = WORK):
    """Start `cmd` under GNU time (its peak RSS); returns what _finish needs."""
    out = tempfile.TemporaryFile(mode="w+")
    fd, rss_file = tempfile.mkstemp(prefix="rss.", suffix=".tmp", dir=WORK)
    os.close(fd)
    proc = subprocess.Popen(timed(cmd, rss_file), stdout=out, stderr=subprocess.STDOUT, cwd=cwd,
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
    return [PY, os.path.join(HERE, "worker.py"), json.dumps(spec)]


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
    cmd = [LMP, "-in", os.path.basename(paths["lammps_in"]), "-log", "none", "-var", "warmup", str(WARMUP),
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


# ------------------------------------------------------------------ arithmetic

def rate(r: dict) -> float:
    """Particle-steps per second per core of one measurement."""
    return r["n"] * r["steps"] / r["wall"] / r.get("threads", 1)


def steps_per_s(r: dict) -> float:
    return r["steps"] / r["wall"]


def median_of(results: list, f) -> float:
    return float(statistics.median(f(r) for r in results))


def power_fit(ns, values, n_new):
    """values ~ c * n**p fitted on logs; returns (value at n_new, p)."""
    p, logc = np.polyfit(np.log(np.asarray(ns, float)), np.log(np.asarray(values, float)), 1)
    return float(np.exp(logc) * n_new ** p), float(p)


def rounds(jobs: int, slots: int) -> int:
    """Rounds of equal jobs run `slots` at a time."""
    return math.ceil(jobs / slots)


def fmt_rate(v: float) -> str:
    """Particle-steps per second in millions, three significant figures."""
    return f"{v / 1e6:.3g}"


def paper_rows(path: str = PAPER_TABLE) -> list:
    from rollpack import table
    return [r.values() for r in table.read(path).rows]


# ------------------------------------------------------------------ sections (from measurements to tables)

def section_throughput(tp: dict) -> tuple:
    """tp: {n: {variant: [results]}} -> (markdown lines, csv rows)."""
    md = ["## 1. Throughput: particle-steps per second per core (millions), settled packings", "",
          "| N | native, 1 thread | YADE exact kr | YADE stock rolling | LAMMPS granular | native / YADE exact "
          "| native / YADE stock | native / LAMMPS | contacts after the timed steps (native / YADE exact / LAMMPS) |",
          "|---|---|---|---|---|---|---|---|---|"]
    rows = []
    for n in sorted(tp):
        v = tp[n]
        med = {k: median_of(v[k], rate) for k in v if v[k]}
        for k, x in med.items():
            rows.append(dict(section="throughput", n=n, variant=k, particle_steps_per_s_per_core=x,
                             steps_per_s=median_of(v[k], steps_per_s), contacts=v[k][-1].get("contacts"),
                             steps=v[k][-1]["steps"]))

        def cell(k):
            return fmt_rate(med[k]) if k in med else "not measured"

        def ratio(a, b):
            if a in med and b in med:
                rows.append(dict(section="throughput_ratio", n=n, variant=f"{a}/{b}", value=med[a] / med[b]))
                return f"{med[a] / med[b]:.1f}"
            return "-"

        contacts = " / ".join(str(v[k][-1].get("contacts")) if v.get(k) else "-" for k in ("native", "yade_exact", "lammps"))
        md.append(f"| {n} | {cell('native')} | {cell('yade_exact')} | {cell('yade_stock')} | {cell('lammps')} | "
                  f"{ratio('native', 'yade_exact')} | {ratio('native', 'yade_stock')} | {ratio('native', 'lammps')} | "
                  f"{contacts} |")
    md += ["", "Each cell is the median of the repetitions; the variants alternate on the same state (the real "
           "native run's exported final state, loaded into each engine by bench/convert.py; the top wall held "
           "still, no servo). YADE exact is the study's law in YADE (what `engine=yade` runs); YADE stock is "
           "YADE's alphaKr-based rolling stiffness, not the study's law, with no Python pass. LAMMPS (Debian's "
           "`lmp`, serial) steps the nearest law pair_style granular has: hooke normal, linear_history "
           "tangential, rolling sds with k_roll = 16 b^2 kn (rollpack's kr for equal disks) and no threshold, "
           "frictionless fix wall/gran walls, dimension 2, fix nve/sphere disc, fix enforce2d; LAMMPS has no "
           "local damping, so its contacts are damped instead (0.2 of critical for the mean disk). The contacts re-form from the overlaps in the first step with their "
           "springs at zero, so each packing relaxes a little while it is timed (last column).", ""]
    return md, rows


def section_yade_law(tp: dict) -> tuple:
    md = ["## 2. YADE's law cost (steps per second; the reference engine's own variants)", "",
          "| N | exact kr | stock rolling | no moments | exact / stock | stock / no moments | kr pass share of exact |",
          "|---|---|---|---|---|---|---|"]
    rows = []
    for n in sorted(tp):
        v = tp[n]
        if not all(v.get(k) for k in ("yade_exact", "yade_stock", "yade_none")):
            continue
        s = {k: median_of(v[k], steps_per_s) for k in ("yade_exact", "yade_stock", "yade_none")}
        share = median_of(v["yade_exact"], lambda r: r["timings"].get("kr_pass", 0.0) / r["wall"])
        md.append(f"| {n} | {s['yade_exact']:.1f} | {s['yade_stock']:.1f} | {s['yade_none']:.1f} | "
                  f"{s['yade_exact'] / s['yade_stock']:.2f} | {s['yade_stock'] / s['yade_none']:.2f} | {share:.0%} |")
        rows.append(dict(section="yade_law", n=n, variant="kr_pass_share", value=share))
    md += ["", "The exact kr costs YADE a Python pass over the contacts every step (Debian's YADE ships no headers, "
           "so no compiled plugin); the native engine computes the same kr in C++.", ""]
    return md, rows


def section_threads(th: dict, n: int) -> tuple:
    """th: {"j1": [..], "j2": [..], "two_j1": [[r, r], ...]} at n disks."""
    j1, j2 = median_of(th["j1"], steps_per_s), median_of(th["j2"], steps_per_s)
    per_job = float(statistics.median(statistics.mean(steps_per_s(r) for r in pair) for pair in th["two_j1"]))
    slowdown = j1 / per_job
    md = [f"## 3. Threads (native engine, {n} disks; steps per second)", "",
          "| one job, 1 thread | one job, 2 threads | 2 threads / 1 | two 1-thread jobs at once: each | "
          "together | each / alone |", "|---|---|---|---|---|---|",
          f"| {j1:.0f} | {j2:.0f} | {j2 / j1:.2f} | {per_job:.0f} | {2 * per_job:.0f} | {per_job / j1:.2f} |", "",
          "A fixed thread count gives the same result whatever it is. The last columns are `make paper`'s "
          "question: on 2 cores it runs two one-thread jobs at once; each runs at that share of a lone job's rate "
          "(memory bandwidth and the shared cache), which section 5 applies to the full study.", ""]
    rows = [dict(section="threads", n=n, variant="j1", steps_per_s=j1),
            dict(section="threads", n=n, variant="j2", steps_per_s=j2),
            dict(section="threads", n=n, variant="j2/j1", value=j2 / j1),
            dict(section="threads", n=n, variant="two_j1_jobs_each", steps_per_s=per_job),
            dict(section="threads", n=n, variant="alone/each_of_two", value=slowdown)]
    return md, rows, slowdown


def section_memory(tp: dict, th: dict | None, recs: dict, full: int) -> tuple:
    """Peak RSS [MB] of every measured process, by size: the throughput runs (tp), the two-thread
    native run at the largest size (th) and the real protocol runs (recs)."""
    sizes = sorted(set(tp) | {full})
    md = ["## 4. Memory: peak resident set size (MB)", "",
          "| process | " + " | ".join(f"N = {n}" for n in sizes) + " |", "|---|" + "---|" * len(sizes)]
    rows = []

    def line(label, key, per_size):
        cells = []
        for n in sizes:
            res = [r for r in per_size.get(n, []) if r.get("peak_rss_kb")]
            if not res:
                cells.append("-")
                continue
            kb = median_of(res, lambda r: r["peak_rss_kb"])
            cells.append(f"{kb / 1024:.0f}")
            rows.append(dict(section="memory", n=n, variant=key, peak_rss_kb=kb))
        if any(c != "-" for c in cells):
            md.append(f"| {label} | " + " | ".join(cells) + " |")

    for k, label in THROUGHPUT.items():
        line(f"{label} (loaded state, stepped)", k, {n: tp[n].get(k, []) for n in tp})
    if th:
        line("native, 2 threads (loaded state, stepped)", "native_j2", {full: th["j2"]})
    line("the real protocol run (scripts/pack.py, native; threads: section 5)", "native_protocol_run",
         {n: [dict(peak_rss_kb=(recs[n].get("run") or {}).get("maxrss_kb"))] for n in recs})
    md += ["", "Peak RSS of each whole process (Python and numpy, or LAMMPS and MPI, the engine and the state), "
           "by GNU time; median of the repetitions.", ""]
    return md, rows


def section_time(recs: dict, full: int, slowdown: float | None, cores: int, paper: list,
                 speedup2: float | None = None, compare: dict | None = None) -> tuple:
    """recs: {n: run record}; paper: the paper table's rows (parameter dicts); compare: the
    full-size run again on another thread count (--compare-threads), or None."""
    md = ["## 5. Time to result: real runs of the protocol (native engine, dt = 5e-7 s)", "",
          "| N | threads | native build | steps | simulated s | wall s | steps/s | particle-steps/s | outside the engine "
          "| load average at start → end |", "|---|---|---|---|---|---|---|---|---|---|"]
    rows = []
    for n, rec in [(n, recs[n]) for n in sorted(recs)] + ([(full, compare)] if compare else []):
        s, r = rec["summary"], rec.get("run") or {}
        wall = s["wall_clock_seconds"]
        inside, outside = s.get("seconds_in_engine"), s.get("seconds_outside_engine")
        share = f"{outside / (inside + outside):.1%}" if inside else "not recorded"
        build = s.get("engine_version", "?") + (" (not the current build)" if rec.get("stale") else "")
        load = f"{r.get('load_start', '?').split()[0]} → {r.get('load_end', '?').split()[0]}" if r else "not recorded"
        md.append(f"| {n} | {s.get('threads', 1)} | {build} | {s['steps']} | {s['simulated_time']:.3f} | {wall:.0f} | {s['steps'] / wall:.0f} | "
                  f"{fmt_rate(n * s['steps'] / wall)} M | {share} | {load} |")
        rows.append(dict(section="time", n=n, variant="total" if rec is not compare else f"threads{s.get('threads', 1)}",
                         steps=s["steps"], wall=wall,
                         simulated_time=s["simulated_time"],
                         value=(outside / (inside + outside)) if inside else None))
    md += ["", "| N | phase | steps | simulated s | converged |", "|---|---|---|---|---|"]
    for n in sorted(recs):
        for ph, v in recs[n]["summary"]["phases"].items():
            md.append(f"| {n} | {ph} | {v['steps']} | {v['time']:.3f} | {'yes' if v['converged'] else 'NO'} |")
            rows.append(dict(section="phase", n=n, variant=ph, steps=v["steps"], simulated_time=v["time"]))
    md.append("")
    small = [n for n in sorted(recs) if n != full]
    t_measured = recs[full]["summary"]["wall_clock_seconds"]
    full_threads = recs[full]["summary"].get("threads", 1)
    threads_of = {full_threads: t_measured}
    if compare:
        sc = compare["summary"]
        t_c, threads_c = sc["wall_clock_seconds"], sc.get("threads", 1)
        (t_lo, k_lo), (t_hi, k_hi) = sorted([(t_measured, full_threads), (t_c, threads_c)], key=lambda v: v[1])
        same = sc["steps"] == recs[full]["summary"]["steps"] and \
            {p: v["steps"] for p, v in sc["phases"].items()} == {p: v["steps"] for p, v in recs[full]["summary"]["phases"].items()}
        md += [f"The same {full}-disk run on {k_lo} and on {k_hi} threads: {t_lo / 60:.1f} min against "
               f"{t_hi / 60:.1f} min, **{t_lo / t_hi:.2f}x** measured on a whole run"
               + (f" (section 3's settled packing: {speedup2:.2f}x)" if speedup2 and {k_lo, k_hi} == {1, 2} else "")
               + (". Both took the same steps in every phase (any thread count gives the same result)."
                  if same else ". **The two runs took different steps**: they are not the same run."), ""]
        rows.append(dict(section="time", n=full, variant=f"threads{k_hi}/threads{k_lo}_whole_run", value=t_lo / t_hi))
        threads_of[threads_c] = t_c
    one_measured = 1 in threads_of
    # the one-thread time of the full-size run: measured, or from section 3's thread speed-up
    t_full = threads_of[1] if one_measured else t_measured * (speedup2 or 1.0)
    if full_threads == 2 and speedup2 and not one_measured:
        md += [f"The {full}-disk run used 2 threads: {t_measured / 60:.1f} min. On one thread it would take "
               f"{t_full / 60:.1f} min (section 3's 2-thread speed-up, {speedup2:.2f}x).", ""]
    if len(small) >= 2 and one_measured:
        pred, p = power_fit(small, [recs[n]["summary"]["wall_clock_seconds"] for n in small], full)
        md += [f"Wall time fitted as c·N^p on the runs of {', '.join(map(str, small))} disks: p = {p:.2f}, which "
               f"predicts {pred:.0f} s at N = {full}; measured: {t_full:.0f} s ({t_full / pred:.2f}x the fit).", ""]
        rows.append(dict(section="time_fit", n=full, variant="wall_exponent", value=p))
        rows.append(dict(section="time_fit", n=full, variant="wall_predicted", wall=pred))
    # make paper: the paper table's runs, `cores` one-thread jobs at a time
    jobs = len(paper)
    sizes = sorted({int(r.get("n", 0)) for r in paper})
    per_job = t_full * (slowdown or 1.0)
    k = rounds(jobs, cores)
    total_h = k * per_job / 3600
    md += [f"**`make paper`** ({os.path.relpath(PAPER_TABLE, ROOT)}: {jobs} runs of {', '.join(map(str, sizes))} disks)"
           f", from the measured {full}-disk run ({t_full / 3600:.2f} h alone on one core"
           + (f", {per_job / 3600:.2f} h with another job beside it: section 3's {slowdown:.2f}x)" if slowdown else ")")
           + f": {cores} one-thread jobs at a time, {k} rounds, **{total_h:.1f} h** ({total_h / 24:.2f} days); "
           f"{jobs * t_full / 3600:.1f} core-hours of runs alone.", ""]
    if sizes != [full]:
        md += [f"(The paper's runs have {', '.join(map(str, sizes))} disks, this bench's largest run {full}: "
               f"the projection is of the paper's number of runs at this size.)", ""]
    md += [f"Measured, not projected: the full-size run{'s' if compare else ''} above. Projected: the paper, which assumes every row "
           "takes as long as this one (b = 0.05, mu = 0.36); rows with other b and mu settle in other times "
           "(the phases' steps above are this row's).", ""]
    if speedup2 or 2 in threads_of:
        # measured on a whole run when there is one on 2 threads, else section 3's speed-up
        t_two = threads_of.get(2) or t_full / speedup2
        alone2 = jobs * t_two / 3600
        md += [f"Or one 2-thread job at a time: {jobs} x {t_two / 60:.1f} min = **{alone2:.1f} h**"
               + (" (faster: threads beat two jobs at once here)." if alone2 < total_h else
                  " (slower than two one-thread jobs at once).") , ""]
        rows.append(dict(section="paper", n=full, variant="hours_2threads_one_job", value=alone2))
    rows.append(dict(section="paper", n=full, variant="hours", value=total_h))
    rows.append(dict(section="paper", n=full, variant="rounds", value=k))
    rows.append(dict(section="paper", n=full, variant="core_hours", value=jobs * t_full / 3600))
    return md, rows


def section_scaling(sc: dict | None, source: int) -> tuple:
    """sc: {n: {"j1": [results], "j2": [results]}} on packings tiled from the `source`-disk run."""
    if not sc:
        return [], []
    md = [f"## 7. Throughput against N (native engine; packings tiled from the settled {source}-disk run)", "",
          "| N | contacts | M particle-steps/s, 1 thread | 2 threads, per core | 2 threads / 1 | peak RSS, 1 thread (MB) "
          "| bytes per disk |", "|---|---|---|---|---|---|---|"]
    rows = []
    ns = sorted(sc)
    rss = {n: median_of(sc[n]["j1"], lambda r: r["peak_rss_kb"] or 0) * 1024 for n in ns}
    base = ns[0]
    # the tiled packing's own disk count (a full rectangle of copies: at least the size asked)
    disks = {n: sc[n]["j1"][0].get("n", n) for n in ns}
    for n in ns:
        r1, r2 = median_of(sc[n]["j1"], rate), median_of(sc[n]["j2"], rate)
        per = (rss[n] - rss[base]) / (disks[n] - disks[base]) if n != base else None
        contacts = sc[n]["j1"][0].get("contacts")
        md.append(f"| {disks[n]} | {contacts} | {fmt_rate(r1)} | {fmt_rate(r2)} | {2 * r2 / r1:.2f} | {rss[n] / 1e6:.0f} | "
                  + (f"{per:.0f} |" if per is not None else "– |"))
        rows.append(dict(section="scaling", n=n, variant="native_1thread", value=r1))
        rows.append(dict(section="scaling", n=n, variant="native_2threads_per_core", value=r2))
        rows.append(dict(section="scaling", n=n, variant="peak_rss_bytes", value=rss[n]))
    md += ["", f"Each packing is copies of the settled {source}-disk run's final state side by side and stacked, "
           "each the mirror image of its neighbours across the seam between them, every contact kept with its "
           "history (bench/convert.py tile): the same local structure at every N, so what changes with N is the "
           "cost of memory. The seams are not in equilibrium (a disk meets the image of the disk that pressed on the "
           "wall there, at twice the overlap), so the packing loses some contacts near them before it is timed "
           "(the contacts column, after the timed steps, against about 1.6 per disk in the original). Bytes per "
           "disk: the peak RSS above the smallest packing's, over the disks added (the interpreter and numpy are in "
           f"every process). Timed steps: {SCALING_BUDGET:.0e} particle-steps over N, at least {SCALING_MIN_STEPS}, "
           f"after {SCALING_WARMUP} steps of warm-up.", ""]
    return md, rows


def section_faster(kr: dict | None, skins: dict | None, n: int) -> tuple:
    md = ["## 6. Faster, same physics: each choice against its alternatives", ""]
    rows = []
    if kr:
        md.append(f"* **YADE's kr pass** (n={n}, {kr['contacts']} contacts): the current pass, a for loop over "
                  f"`O.interactions`, takes {kr['loop'] * 1e6:.0f} us against {kr['comprehension'] * 1e6:.0f} us for "
                  f"a list comprehension over `O.interactions.all(True)`: {kr['comprehension'] / kr['loop']:.2f}x "
                  f"faster (the same contacts found, so the same physics).")
        rows.append(dict(section="faster", n=n, variant="kr_pass_comprehension/loop", value=kr["comprehension"] / kr["loop"]))
    if skins:
        for eng, name, label in (("yade", "collider Verlet distance", "YADE"), ("native", "neighbour skin", "native")):
            med = {v: median_of(skins[f"{eng}_{-v:g}"], steps_per_s) for v in SKINS if skins.get(f"{eng}_{-v:g}")}
            if not med:
                continue
            md.append(f"* **{label}: {name}** (n={n}, disks landing and piling up; steps/s): "
                      + ", ".join(f"{-v:g} r_min: {med[v]:.0f}" for v in med)
                      + f". rollpack keeps 0.5 r_min ({med[-0.5] / med[-0.25]:.2f}x the rate at 0.25, "
                        f"{med[-0.5] / med[-1.0]:.2f}x the rate at 1).")
            for v in med:
                rows.append(dict(section="faster", n=n, variant=f"{eng}_skin_{-v:g}rmin", steps_per_s=med[v]))
    md.append("")
    return md, rows


def machine(versions: dict, load_start: float) -> str:
    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{cpu}, {os.cpu_count()} cores, load average {load_start:.2f} at the start; Python "
            f"{platform.python_version()}; " + ", ".join(f"{k} {v}" for k, v in versions.items()))


def write_report(out: str, md: list, rows: list) -> None:
    os.makedirs(out, exist_ok=True)
    atomic_write_text(os.path.join(out, "RESULTS.md"), "\n".join(md) + "\n")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=sorted({k for r in rows for k in r}))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(os.path.join(out, "results.csv"), buf.getvalue())


# ------------------------------------------------------------------ the whole bench

def main(argv=None) -> int:
    a = parse_args(sys.argv[1:] if argv is None else argv)
    if not os.access(TIME, os.X_OK):
        raise BenchError(f"bench: {TIME} (GNU time, for peak RSS) is missing: apt-get install time (make bench does it)")
    load_start = wait_for_quiet(a.quiet_wait)
    t_start = time.time()
    version = native_version()
    # the real runs first (one at a time, nothing else of ours running): fixtures and section 5
    recs = {n: run_record(n, a.keep_runs, version, a.full_threads if n == a.full else 1) for n in a.sizes}
    if a.compare_threads:
        a.compare = run_record(a.full, a.keep_runs, version, a.compare_threads, f"-threads{a.compare_threads}")
    have_lammps = lammps_available()
    states = {n: make_states(n, recs[n], have_lammps, version)
              for n in sorted(set(a.throughput_sizes) | {a.sizes[0], a.full})}
    collapse = make_collapse(a.sizes[0], version)
    if a.runs_only:
        print(f"bench: runs and states ready in {WORK}", flush=True)
        return 0

    def spec(engine, path, steps, **options):
        return dict(engine=engine, path=path, steps=steps, warmup=WARMUP, options=options)

    # 1 and 2: throughput and YADE's law cost, the variants alternated on each packing
    tp = {}
    for n in a.throughput_sizes:
        p = states[n]
        ny, nn = steps_for("yade", n, a.scale), steps_for("native", n, a.scale)
        variants = {"native": lambda p=p, nn=nn: measure(spec("native", p["native"], nn, threads=1))}
        for m in convert.YADE_MODES:
            variants[f"yade_{m}"] = lambda p=p, m=m, ny=ny: measure(spec("yade", p[f"yade_{m}"], ny, rolling_mode=m))
        if have_lammps:
            nl = steps_for("lammps", n, a.scale)
            variants["lammps"] = lambda p=p, nl=nl: measure_lammps(p, nl)
        print(f"bench: throughput at {n} disks", flush=True)
        tp[n] = alternate(variants, a.reps)

    # 3: threads at the largest size (its native state: made for section 1 or now)
    full = a.full
    pf = states[full]
    nf = steps_for("native", full, a.scale)
    print(f"bench: threads at {full} disks", flush=True)
    th = alternate({"j1": lambda: measure(spec("native", pf["native"], nf, threads=1)),
                    "j2": lambda: measure(spec("native", pf["native"], nf, threads=2)),
                    "two_j1": lambda: measure_together([spec("native", pf["native"], nf, threads=1)] * 2)}, a.reps)

    # 6: YADE's kr pass against its first version; skins on the collapse
    n0 = a.sizes[0]
    print(f"bench: faster, same physics at {n0} disks", flush=True)
    kr = measure(dict(engine="yade", path=states[n0]["yade_exact"], what="kr_pass", reps=a.reps,
                      options=dict(rolling_mode="exact")))
    skin_variants = {}
    for v in SKINS:
        skin_variants[f"yade_{-v:g}"] = lambda v=v: measure(spec("yade", collapse[f"yade_{-v:g}"],
                                                                 steps_for("yade", n0, a.scale), rolling_mode="exact"))
        skin_variants[f"native_{-v:g}"] = lambda v=v: measure(spec("native", collapse[f"native_{-v:g}"],
                                                                   steps_for("native", n0, a.scale), threads=1))
    skins = alternate(skin_variants, a.reps)

    versions = {"native": version, "YADE": next((r[0]["version"] for k, r in tp.get(full, {}).items()
                                                 if k.startswith("yade") and r), "2023.02a")}
    settings = next((r[0].get("settings") for t in tp.values() for k, r in t.items() if k == "native" and r), None)
    if settings:  # the native adapter's own choices (e.g. its rotation arithmetic)
        versions["native"] += " (" + ", ".join(f"{k} {v}" for k, v in settings.items()) + ")"
    if have_lammps and tp:
        versions["LAMMPS"] = next(iter(tp.values()))["lammps"][0]["version"]
    # 7: throughput and memory against N, on packings tiled from the smallest real run
    sc = {}
    for n in a.scaling_sizes:
        path = os.path.join(WORK, f"tiled-{a.sizes[0]}-n{n}.native.npz")
        source = convert.final_checkpoint(recs[a.sizes[0]]["folder"])
        if not os.path.exists(path) or os.path.getmtime(path) < os.path.getmtime(source):
            convert_cmd("tile", recs[a.sizes[0]]["folder"], str(n), path)
        steps = max(SCALING_MIN_STEPS, int(round(SCALING_BUDGET / n)))
        print(f"bench: throughput at {n} disks (tiled)", flush=True)
        sc[n] = alternate({t: lambda t=t: measure(dict(engine="native", path=path, steps=steps, warmup=SCALING_WARMUP,
                                                       options=dict(threads=int(t[1]))))
                           for t in ("j1", "j2")}, 1)
    md, rows = assemble(a, recs, tp, th, kr, skins, versions, load_start, have_lammps, sc)
    md.append(f"The benchmark took {(time.time() - t_start) / 60:.0f} min (real runs already in bench/work/ are "
              f"reused, new ones kept there).")
    write_report(a.out, md, rows)
    print("\n".join(md))
    return 0


def assemble(a, recs, tp, th, kr, skins, versions, load_start, have_lammps, sc=None) -> tuple:
    """Every section from the measurements: the report's lines and the csv's rows."""
    cmd = " ".join(["/usr/bin/python3 bench/bench.py", *a.argv])
    md = ["# rollpack benchmarks", "", f"Machine: {machine(versions, load_start)}.", "",
          f"Command: `{cmd}`; every ratio is the median of {a.reps} alternated repetitions on the same state; "
          f"every process one thread unless said.", ""]
    if load_start > QUIET_LOAD:
        md += [f"**The machine was not quiet** (load average {load_start:.2f} at the start): the numbers below are "
               f"not measurements to quote.", ""]
    if not have_lammps:
        md += ["LAMMPS was not measured: `lmp` is not installed (`apt-get install lammps`; `make bench` does it).", ""]
    if any(r.get("stale") for r in recs.values()):
        md += ["**Some real runs were made by another native build** (--keep-runs): section 5 is not of the "
               "current build.", ""]
    rows = []
    m, r = section_throughput(tp)
    md += m
    rows += r
    m, r = section_yade_law(tp)
    md += m
    rows += r
    m, r, slowdown = section_threads(th, a.full)
    md += m
    rows += r
    m, r = section_memory(tp, th, recs, a.full)
    md += m
    rows += r
    speedup2 = (median_of(th["j1"], lambda r: r["wall"]) / median_of(th["j2"], lambda r: r["wall"])
                if th and th.get("j1") and th.get("j2") else None)
    m, r = section_time(recs, a.full, slowdown, a.cores, paper_rows(), speedup2, getattr(a, "compare", None))
    md += m
    rows += r
    m, r = section_faster(kr, skins, a.sizes[0])
    md += m
    rows += r
    m, r = section_scaling(sc, a.sizes[0])
    md += m
    rows += r
    md += ["Dropped from the YADE-only bench: YADE with 2 threads (the reference runs one thread, whose summation "
           "order is reproducible), the kr pass share of real runs (they are native now: no kr pass; section 2 "
           "gives its share of YADE's stepping), the partial 19,186-disk YADE run and the study projected from "
           "its parts (the full-size run is measured whole, section 5).", ""]
    return md, rows


if __name__ == "__main__":
    sys.exit(main())
