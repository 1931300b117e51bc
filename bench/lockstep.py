"""Two native builds timed in lockstep: the speed ratio on a machine whose own speed drifts.

`bench/compare_builds.py` proves two builds compute the same bits and times each build's whole
run, fastest of a few alternated repetitions. On a shared virtual machine the speed of the
machine itself can move by 2x within minutes (it did on 2026-12-21, a 2-core AMD EPYC VM), and
then the fastest of a few long repetitions says little. This keeps one process per build alive
on the same checkpoint and alternates short run() calls between them (A B, B A, A B, ...), so
that each round's two timings see the same machine; the ratio of each round is kept, and the
median over the rounds, with its quartiles, is the speed-up of B over A.

    /usr/bin/python3 bench/lockstep.py BUILD_A BUILD_B CHECKPOINT [--threads 1] [--rounds 30] [--steps 150]

A cross-check, not a benchmark: on that VM, alternating the two processes also halved both
processes' rates, and a 1-thread against 2-thread comparison in lockstep gave 1.70 where
standalone runs gave 1.87-2.0 (bench/BUILDS.md). Compare builds at one thread count with it,
and trust standalone runs in a steady phase of the machine over it.

Prints one line (and, with --json, a JSON line): each build's rate [M particle-steps/s], fastest
and median round, and the median ratio B/A with its quartiles. Run it with nothing else on the
machine; it does not check the results (compare_builds.py does).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)


def summary(times_a: list, times_b: list, n_disks: int, steps: int) -> dict:
    """Rates and the per-round ratio B/A (A's time over B's: > 1 when B is faster)."""
    if len(times_a) != len(times_b) or len(times_a) < 2:
        raise ValueError("need the same number (at least 2) of rounds for A and B")
    ratios = [a / b for a, b in zip(times_a, times_b)]
    q1, _, q3 = statistics.quantiles(ratios, n=4, method="inclusive")
    ps = n_disks * steps / 1e6
    return {"n_disks": n_disks, "steps_per_round": steps, "rounds": len(ratios),
            "a_fastest_mps": ps / min(times_a), "a_median_mps": ps / statistics.median(times_a),
            "b_fastest_mps": ps / min(times_b), "b_median_mps": ps / statistics.median(times_b),
            "ratio_median": statistics.median(ratios), "ratio_q1": q1, "ratio_q3": q3}


def worker(build: str, checkpoint: str, threads: int) -> None:
    """Loads the checkpoint into `build`, then runs the steps read from stdin, one number per
    line, and answers each with the run() call's seconds."""
    from compare_builds import load_engine  # bench/, this script's own folder
    e = load_engine(build, checkpoint, threads)
    e.run(20)  # the first steps rebuild the neighbour list: not what is compared
    print(e.n_disks, flush=True)
    for line in sys.stdin:
        t0 = time.perf_counter()
        e.run(int(line))
        print(time.perf_counter() - t0, flush=True)


def main(argv) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("build_a")
    ap.add_argument("build_b")
    ap.add_argument("checkpoint")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--steps", type=int, default=150, help="steps per run() call")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    for b in (a.build_a, a.build_b):
        if not os.path.isdir(b):
            ap.error(f"no build folder {b}")
    if not os.path.exists(a.checkpoint):
        ap.error(f"no checkpoint {a.checkpoint}")
    if a.rounds < 2 or a.steps < 1 or a.threads < 1:
        ap.error("--rounds must be >= 2, --steps and --threads >= 1")
    ps = [subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", b, a.checkpoint, str(a.threads)],
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True) for b in (a.build_a, a.build_b)]
    sizes = [p.stdout.readline().strip() for p in ps]
    if not all(s.isdigit() for s in sizes):
        for p in ps:
            p.kill()
        print("lockstep: a build could not load the checkpoint", file=sys.stderr)
        return 1

    def one(p) -> float:
        p.stdin.write(f"{a.steps}\n")
        p.stdin.flush()
        return float(p.stdout.readline())

    ta, tb = [], []
    for r in range(a.rounds):  # A B, then B A: neither build always goes first
        if r % 2 == 0:
            ta.append(one(ps[0])); tb.append(one(ps[1]))
        else:
            tb.append(one(ps[1])); ta.append(one(ps[0]))
    for p in ps:
        p.stdin.close()
        p.wait()
    s = summary(ta, tb, int(sizes[0]), a.steps)
    s["threads"] = a.threads
    print(f"{os.path.basename(a.checkpoint)}: {s['n_disks']:,} disks, {a.threads} thread(s), {s['rounds']} rounds of "
          f"{a.steps} steps: A {s['a_fastest_mps']:.2f} (median {s['a_median_mps']:.2f}), B {s['b_fastest_mps']:.2f} "
          f"(median {s['b_median_mps']:.2f}) M particle-steps/s; B/A {s['ratio_median']:.3f} "
          f"(quartiles {s['ratio_q1']:.3f}-{s['ratio_q3']:.3f})")
    if a.json:
        print(json.dumps(s))
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        worker(sys.argv[2], sys.argv[3], int(sys.argv[4]))
        sys.exit(0)
    sys.exit(main(sys.argv[1:]))
