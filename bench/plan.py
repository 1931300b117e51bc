"""What the benchmark measures and how much: its sizes, its step budgets, its command line.

Every other bench module reads its settings here (and its folders: WORK, looked up at each
call, so tests can point it elsewhere); this module imports none of them.
"""
from __future__ import annotations

import argparse
import os

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PY = "/usr/bin/python3"
#: the real runs, their states and the tiled packings (kept between sittings)
WORK = os.path.join(HERE, "work")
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
#: the one-minute load average above which the report says the machine was not quiet
QUIET_LOAD = 0.5


class BenchError(SystemExit):
    pass


def positive_ints(text: str, what: str) -> list:
    try:
        vals = sorted({int(s) for s in text.split(",") if s.strip()})
    except ValueError:
        raise BenchError(f"bench: {what} must be comma-separated positive integers, got {text!r}") from None
    if not vals or any(v <= 0 for v in vals):
        raise BenchError(f"bench: {what} must be positive, got {text!r}")
    return vals


def parse_args(argv) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="rollpack's benchmarks (see bench/bench.py's docstring)")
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
                         + ",".join(map(str, DEFAULT_SCALING)) + "; 'none' to skip; sizes whose tilings "
                         "hold the same disks are measured once)")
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
    a.compare = None  # the largest run again on --compare-threads, made in bench.main()
    a.scale = QUICK_SCALE if a.quick else 1.0
    a.out = a.out or (os.path.join(WORK, "quick") if a.quick else HERE)
    return a


def steps_for(engine: str, n: int, scale: float) -> int:
    """Timed steps of one measurement: the engine's particle-step budget over n."""
    return max(MIN_STEPS, int(round(BUDGET[engine] * scale / n)))


def scaling_steps(n: int) -> int:
    """Timed steps of one measurement of section 7 on n disks."""
    return max(SCALING_MIN_STEPS, int(round(SCALING_BUDGET / n)))
