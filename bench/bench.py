#!/usr/bin/python3
"""rollpack's benchmarks: ratios measured side by side in one run on one machine.

    /usr/bin/python3 bench/bench.py [--sizes 1000,5000,19186] [--throughput-sizes 5000,19186]
                                    [--reps 3] [--cores 2] [--out bench] [--keep-runs] [--runs-only]
    /usr/bin/python3 bench/bench.py --quick        # small sizes, a few minutes, report in bench/work/quick/

Writes RESULTS.md and results.csv into --out (bench/ by default; bench/work/quick/ with --quick, so
a quick check never overwrites the measurement), rewritten as each section is measured: a bench
that is stopped keeps the sections it finished, and a section that fails is reported as failed,
with its error, while the others still run (the exit status is then 1). Every comparison
alternates its variants on the same state (A B C A B C ...) and reports the median of --reps
repetitions; nothing here is a test and nothing asserts a time. Every measurement runs in a process of its own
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
   (bench/convert.py tile: mirrored copies, contact histories kept); sizes whose tilings hold
   the same disks (whole copies: from a 5,000-disk run, 1,000 and 4,000 are the run itself) are
   measured once.

The parts: bench/plan.py (sizes, budgets, the command line), bench/fixtures.py (the real runs
and the states made from them), bench/timing.py (every timed process: bench/worker.py, `lmp`),
bench/sections.py (from measurements to tables), bench/report.py (the files, section by
section); this file only says what is measured in which order.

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

import os
import sys
import time

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)
import convert
import fixtures
import plan
import report
import sections
import timing
from plan import BenchError


def spec(engine: str, path, steps: int, **options) -> dict:
    """What bench/worker.py measures: `steps` timed steps of `engine` on the state at `path`."""
    return dict(engine=engine, path=path, steps=steps, warmup=plan.WARMUP, options=options)


def main(argv=None) -> int:
    a = plan.parse_args(sys.argv[1:] if argv is None else argv)
    if not os.access(timing.TIME, os.X_OK):
        raise BenchError(f"bench: {timing.TIME} (GNU time, for peak RSS) is missing: apt-get install time "
                         "(make bench does it)")
    load_start = timing.wait_for_quiet(a.quiet_wait)
    t_start = time.time()
    version = fixtures.native_version()
    # the real runs first (one at a time, nothing else of ours running): fixtures and section 5
    recs = {n: fixtures.run_record(n, a.keep_runs, version, a.full_threads if n == a.full else 1) for n in a.sizes}
    if a.compare_threads:
        a.compare = fixtures.run_record(a.full, a.keep_runs, version, a.compare_threads, f"-threads{a.compare_threads}")
    have_lammps = timing.lammps_available()
    states = {n: fixtures.make_states(n, recs[n], have_lammps, version)
              for n in sorted(set(a.throughput_sizes) | {a.sizes[0], a.full})}
    collapse = fixtures.make_collapse(a.sizes[0], version)
    if a.runs_only:
        print(f"bench: runs and states ready in {plan.WORK}", flush=True)
        return 0

    got = {}  # the measurements so far, by what measured them: a later section reads an earlier one's
    titles = {k: v for k, v in sections.TITLES.items() if k != "scaling" or a.scaling_sizes}
    rep = report.Report(a.out, lambda: report.header(a, report.versions(version, got.get("tp", {}), a.full, have_lammps),
                                                     load_start, have_lammps, recs), titles)
    full, n0 = a.full, a.sizes[0]

    def throughput():
        """1 (and 2): the variants alternated on each packing."""
        tp = {}
        for n in a.throughput_sizes:
            p = states[n]
            ny, nn = plan.steps_for("yade", n, a.scale), plan.steps_for("native", n, a.scale)
            variants = {"native": lambda p=p, nn=nn: timing.measure(spec("native", p["native"], nn, threads=1))}
            for m in convert.YADE_MODES:
                variants[f"yade_{m}"] = lambda p=p, m=m, ny=ny: timing.measure(spec("yade", p[f"yade_{m}"], ny,
                                                                                    rolling_mode=m))
            if have_lammps:
                nl = plan.steps_for("lammps", n, a.scale)
                variants["lammps"] = lambda p=p, nl=nl: timing.measure_lammps(p, nl)
            print(f"bench: throughput at {n} disks", flush=True)
            tp[n] = timing.alternate(variants, a.reps)
        got["tp"] = tp
        return sections.section_throughput(tp)

    def yade_law():
        if "tp" not in got:
            raise RuntimeError("its measurements are section 1's, which failed")
        return sections.section_yade_law(got["tp"])

    def threads():
        """3: at the largest size (its native state: made for section 1 or now)."""
        pf = states[full]
        nf = plan.steps_for("native", full, a.scale)
        print(f"bench: threads at {full} disks", flush=True)
        th = timing.alternate({"j1": lambda: timing.measure(spec("native", pf["native"], nf, threads=1)),
                               "j2": lambda: timing.measure(spec("native", pf["native"], nf, threads=2)),
                               "two_j1": lambda: timing.measure_together([spec("native", pf["native"], nf, threads=1)] * 2)},
                              a.reps)
        got["th"] = th
        md, rows, got["slowdown"] = sections.section_threads(th, full)
        return md, rows

    def memory():
        return sections.section_memory(got.get("tp", {}), got.get("th"), recs, full)

    def time_to_result():
        th = got.get("th")
        speedup2 = (sections.median_of(th["j1"], lambda r: r["wall"]) / sections.median_of(th["j2"], lambda r: r["wall"])
                    if th and th.get("j1") and th.get("j2") else None)
        return sections.section_time(recs, full, got.get("slowdown"), a.cores, fixtures.paper_rows(), speedup2,
                                     a.compare)

    def faster():
        """6: YADE's kr pass against its first version; skins on the collapse."""
        print(f"bench: faster, same physics at {n0} disks", flush=True)
        kr = timing.measure(dict(engine="yade", path=states[n0]["yade_exact"], what="kr_pass", reps=a.reps,
                                 options=dict(rolling_mode="exact")))
        skin_variants = {}
        for v in plan.SKINS:
            skin_variants[f"yade_{-v:g}"] = lambda v=v: timing.measure(spec(
                "yade", collapse[f"yade_{-v:g}"], plan.steps_for("yade", n0, a.scale), rolling_mode="exact"))
            skin_variants[f"native_{-v:g}"] = lambda v=v: timing.measure(spec(
                "native", collapse[f"native_{-v:g}"], plan.steps_for("native", n0, a.scale), threads=1))
        skins = timing.alternate(skin_variants, a.reps)
        return sections.section_faster(kr, skins, n0)

    def scaling():
        """7: throughput and memory against N, on packings tiled from the smallest real run."""
        sc = {}
        for n in fixtures.tiled_sizes(recs[n0], a.scaling_sizes):
            path = fixtures.make_tiled(recs[n0], n0, n)
            steps = plan.scaling_steps(n)
            print(f"bench: throughput at {n} disks (tiled)", flush=True)
            sc[n] = timing.alternate({t: lambda t=t: timing.measure(dict(engine="native", path=path, steps=steps,
                                                                         warmup=plan.SCALING_WARMUP,
                                                                         options=dict(threads=int(t[1]))))
                                      for t in ("j1", "j2")}, 1)
        return sections.section_scaling(sc, n0)

    makers = dict(throughput=throughput, yade_law=yade_law, threads=threads, memory=memory, time=time_to_result,
                  faster=faster, scaling=scaling)
    for key in titles:
        rep.section(key, makers[key])
    md = rep.close((time.time() - t_start) / 60)
    print("\n".join(md))
    if rep.failures:
        print(f"bench: sections failed: {', '.join(str(titles[k][0]) for k in rep.failures)} (see {a.out}/RESULTS.md)",
              file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
