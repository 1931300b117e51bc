"""The fixtures: what the benchmark measures on, made once and kept in bench/work/.

Real runs of scripts/pack.py on the native engine (the study's law, one per size), their final
state as each engine's input (bench/convert.py), disks landing and piling up (section 6), and
packings tiled from the smallest run (section 7). Each is made again only when what made it
has changed (the native build, bench/convert.py).
"""
from __future__ import annotations

import glob
import json
import os
import shutil
import subprocess
import time

import convert
import plan
import timing
from plan import BenchError
from rollpack.export import write_json


def native_version() -> str:
    from rollpack.engines.native import module
    return module().__version__


def pack_command(n: int, out: str, threads: int = 1) -> list:
    return [plan.PY, os.path.join(plan.ROOT, "scripts", "pack.py"), "engine=native", f"threads={threads}", f"n={n}",
            f"b={convert.B}", f"mu={convert.MU}", f"seed={convert.SEED}", f"dt={convert.DT!r}", f"out={out}",
            "progress_interval=60"]


def run_matches(summary: dict, n: int) -> list:
    """The parameters in which a finished run differs from the bench's (empty: it is one of ours)."""
    want = dict(engine="native", n=n, b=convert.B, mu=convert.MU, seed=convert.SEED, dt=convert.DT)
    return [k for k, v in want.items() if summary.get(k) != v]


def run_record(n: int, keep: bool, current_version: str, threads: int = 1, tag: str = "") -> dict:
    """The real n-disk run: its summary and the bench's record of how it ran (load averages,
    peak RSS); made when missing, re-made when another native build made it (unless `keep`).
    `tag` names a second run of the same size (pack-n<N><tag>/), e.g. on another thread count."""
    work = plan.WORK
    name = f"pack-n{n}{tag}"
    out = os.path.join(work, name)
    rec_path = os.path.join(work, f"{name}.run.json")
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
        for stale in (rec_path, os.path.join(work, f"{name}.log")):
            if os.path.exists(stale):
                os.remove(stale)
    os.makedirs(work, exist_ok=True)
    print(f"bench: the real run of {n} disks (native, {threads} thread(s)) -> {out}", flush=True)
    cmd = pack_command(n, out, threads)
    load0, t0 = os.getloadavg(), time.time()
    rss_file = os.path.join(work, f"{name}.rss")
    with open(os.path.join(work, f"{name}.log"), "a") as log:
        code = subprocess.call(timing.timed(cmd, rss_file), stdout=log, stderr=subprocess.STDOUT,
                               env=dict(os.environ, OMP_NUM_THREADS=str(threads)))
    rss = timing.read_rss(rss_file)
    rec = dict(n=n, threads=threads, returncode=code, command=" ".join(cmd), load_start=" ".join(f"{v:.2f}" for v in load0),
               load_end=" ".join(f"{v:.2f}" for v in os.getloadavg()), started=t0, ended=time.time(), maxrss_kb=rss)
    write_json(rec_path, rec)
    if code != 0 or not os.path.exists(summary_path):
        raise BenchError(f"bench: the {n}-disk run failed (exit {code}); see {work}/{name}.log")
    print(f"bench: {n} disks done in {time.time() - t0:.0f} s", flush=True)
    s = json.load(open(summary_path))
    return dict(summary=s, run=rec, folder=out, stale=s.get("engine_version") != current_version)


def convert_cmd(*args) -> None:
    r = subprocess.run([plan.PY, os.path.join(plan.HERE, "convert.py"), *map(str, args)], capture_output=True,
                       text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    if r.returncode != 0:
        raise BenchError(f"bench: convert.py {' '.join(map(str, args))} failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")


def converter_hash() -> str:
    """What the states are made by: bench/convert.py's text (a change to it makes them again)."""
    import hashlib
    return hashlib.sha1(open(os.path.join(plan.HERE, "convert.py"), "rb").read()).hexdigest()[:12]


def make_states(n: int, rec: dict, lammps: bool, version: str) -> dict:
    """The run's final state as each engine's input, in bench/work/states-n<N>/ (made again
    when the run is not the one they were made from; the native checkpoint per native build,
    whose checkpoint format may change)."""
    folder = os.path.join(plan.WORK, f"states-n{n}")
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
    folder = os.path.join(plan.WORK, f"collapse-n{n}")
    state = os.path.join(folder, "state")
    src = os.path.join(folder, "source.json")
    if not (os.path.exists(src) and json.load(open(src)) == dict(converter=converter_hash())):
        shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder, exist_ok=True)
    write_json(src, dict(converter=converter_hash()))
    if not os.path.exists(os.path.join(state, "walls.csv")):
        convert_cmd("collapse", n, state, plan.COLLAPSE_TIME)
    paths = {}
    for old in glob.glob(os.path.join(folder, "native-*.native.npz")):
        os.remove(old)
    for v in plan.SKINS:
        paths[f"native_{-v:g}"] = os.path.join(folder, f"native-{version}-skin{-v:g}.native.npz")
        convert_cmd("native", state, paths[f"native_{-v:g}"], v)  # anew every time, as in make_states
        prefix = os.path.join(folder, f"yade-verlet{-v:g}")
        paths[f"yade_{-v:g}"] = convert.yade_paths(prefix)["exact"]
        if not os.path.exists(paths[f"yade_{-v:g}"]):
            convert_cmd("yade", state, prefix, v, "exact")
    return paths


def tiled_sizes(source: dict, sizes: list) -> dict:
    """{size asked: disks} of section 7's packings tiled from the real run `source` (a run
    record), one size per distinct packing. Tiling lays whole copies, so several sizes can give
    the same disks (from a 5,000-disk run, 1,000 and 4,000 both give the run itself); each
    packing is measured once, under the smallest size that makes it."""
    checkpoint = convert.final_checkpoint(source["folder"])
    kept, first = {}, {}
    for n in sorted(set(sizes)):
        disks = convert.tiled_count(checkpoint, n)
        if disks in first:
            print(f"bench: {n} disks tile to the same {disks} disks as {first[disks]}: measured once", flush=True)
            continue
        first[disks] = n
        kept[n] = disks
    return kept


def make_tiled(source: dict, source_n: int, n: int) -> str:
    """The native checkpoint of the packing tiled from the real run `source` (source_n disks)
    to at least n disks (bench/work/tiled-<source_n>-n<n>.native.npz), made again when the run's
    final checkpoint is newer."""
    path = os.path.join(plan.WORK, f"tiled-{source_n}-n{n}.native.npz")
    checkpoint = convert.final_checkpoint(source["folder"])
    if not os.path.exists(path) or os.path.getmtime(path) < os.path.getmtime(checkpoint):
        convert_cmd("tile", source["folder"], str(n), path)
    return path


def paper_rows(path: str | None = None) -> list:
    """The rows (parameter dicts) of the paper's table, params/paper.table (section 5's projection)."""
    from rollpack import table
    return [r.values() for r in table.read(path or plan.PAPER_TABLE).rows]
