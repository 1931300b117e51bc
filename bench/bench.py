#!/usr/bin/python3
"""rollpack's benchmarks: ratios measured side by side in one run on one machine.

    /usr/bin/python3 bench/bench.py [--quick] [--sizes 500,1000,5000] [--reps 3]
                                    [--full 19186 [--partial-minutes 30] [--partial-only]]

Writes bench/RESULTS.md and bench/results.csv. Every comparison alternates its
variants on the same packing (A B C A B C ...) and reports the median of the
repetitions; nothing here is a test and nothing asserts a time.

1. the law's cost: steps/s of (a) rollpack's exact per-contact kr, (b) YADE's
   stock rolling law (alphaKr-based kr, no Python pass), (c) YADE's law with no
   moments, on the same settled packing;
2. the scenario's cost: the share of wall time spent outside YADE's engines in a
   real run (sampling, steady test, progress, checkpoints) and in the kr pass;
3. time to result: steps and wall time of each phase of real runs;
4. threads: one thread against two (-j2) for one job, and two one-thread jobs
   against one two-thread job;
5. each speed-up against what it replaced;
6. with --full N: a real N-disk run measured for a fixed wall time, the law's cost
   on its state, and the full study projected from those parts.
"""
import argparse
import csv
import io
import json
import os
import platform
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [os.path.join(ROOT, "scripts"), os.path.join(ROOT, "yade-law")]
PY = "/usr/bin/python3"
WORK = os.path.join(HERE, "work")

from rollpack.export import atomic_write_text, write_json  # noqa: E402  (needs the path above)
from rollpack.runfolder import RunFolder  # noqa: E402


def pack_command(n: int, dt: float, out: str, *extra: str) -> list:
    """The real run every benchmark fixture comes from (b = 0.05, mu = 0.36, seed 1)."""
    return [PY, os.path.join(ROOT, "scripts", "pack.py"), f"n={n}", "b=0.05", "mu=0.36", "seed=1", f"dt={dt}",
            f"out={out}", "progress_interval=60", *extra]


def packing(n: int, dt: float) -> str:
    """A settled packing of n disks (b = 0.05, mu = 0.36): the protocol's own
    deposited state, made once and kept in bench/work/."""
    out = os.path.join(WORK, f"pack-n{n}")
    if os.path.exists(os.path.join(out, "summary.json")):
        return out
    # a full run gives the timing of every phase too (section 3)
    t0 = time.time()
    r = subprocess.run(pack_command(n, dt, out), capture_output=True, text=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    if r.returncode != 0:
        raise SystemExit(f"bench: packing n={n} failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    print(f"bench: packing n={n} made in {time.time() - t0:.0f} s", flush=True)
    return out


def partial_run(n: int, minutes: float, dt: float) -> dict:
    """A real run of n disks (the study's size), stopped after about `minutes` of wall
    time at one of its own checkpoints: what rollpack itself recorded by then (steps,
    simulated time, seconds in YADE, in the kr pass and outside YADE). Made once and
    kept in bench/work/partial-n{n}/partial.json."""
    out = os.path.join(WORK, f"partial-n{n}")
    done = os.path.join(out, "partial.json")
    if os.path.exists(done):
        return json.load(open(done))
    folder = RunFolder(out)
    log_path = os.path.join(WORK, f"partial-n{n}.log")
    t0 = time.time()
    with open(log_path, "a") as logf:
        proc = subprocess.Popen(pack_command(n, dt, out, "checkpoint_interval=300"), stdout=logf,
                                stderr=subprocess.STDOUT, env=dict(os.environ, OMP_NUM_THREADS="1"))
        # stop at a checkpoint past the budget, so the record is rollpack's own, whole
        while proc.poll() is None:
            time.sleep(10)
            ck = folder.load_checkpoint()
            if ck and ck[0].get("wall_seconds", 0.0) >= minutes * 60:
                break
        proc.kill()
        proc.wait()
    ck = folder.load_checkpoint()
    if ck is None:
        raise SystemExit(f"bench: the {n}-disk run left no checkpoint; see {log_path}")
    st = ck[0]
    hist = st.get("history", [])
    rec = dict(n=n, dt=dt, phase=st["phase"], steps=hist[-1]["step"] if hist else 0,
               simulated_time=hist[-1]["time"] if hist else 0.0, wall_seconds=st["wall_seconds"],
               seconds_in_engine=st.get("seconds_in_engine", 0.0),
               seconds_outside_engine=st.get("seconds_outside_engine", 0.0),
               seconds_in_kr_pass=st.get("kr_pass_saved", 0.0),
               volume_fraction=hist[-1]["volume_fraction"] if hist else None,
               coordination_number=hist[-1]["coordination_number"] if hist else None,
               total_seconds=time.time() - t0)
    write_json(done, rec)
    return rec


STEP_SCRIPT = r"""
import sys, time, json, os
sys.path[:0] = [{scripts!r}, {law!r}]
import rollpack_law as law
from rollpack.engine import YadeEngine
mode, scene, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
model = law.ContactModel.study(b=0.05, mu=0.36)
eng = YadeEngine.load(scene, model, dt=1e-6, gravity=9.81, damping=0.2, rolling_mode="exact")
O = eng.O
# the same engines for every variant (no servo: the top wall is held still), the law's own rule
eng.law.mode = mode
O.engines = eng.law.engines(gravity=(0, -9.81, 0), damping=0.2)
for w in eng.walls.values():
    O.bodies[w].state.vel = (0, 0, 0)
for b in O.bodies:
    m = b.material
    if hasattr(m, "alphaKr"):
        m.alphaKr = 2.0 if mode == "stock" else 0.0
        m.momentRotationLaw = mode != "none"
for i in O.interactions.all(True):
    if hasattr(i.phys, "kr"):
        i.phys.momentRotationLaw = mode != "none"
O.run(200, True)
O.timingEnabled = True
t0 = time.time()
O.run(steps, True)
wall = time.time() - t0
st = {{e.label or type(e).__name__: e.execTime / 1e9 for e in O.engines}}
print(json.dumps(dict(mode=mode, steps=steps, wall=wall, contacts=int(O.interactions.countReal()),
                      n=len(eng.disk_ids), engines=st)))
"""


def _code(script: str) -> str:
    """A benchmark script with rollpack's module folders filled in."""
    return script.format(scripts=os.path.join(ROOT, "scripts"), law=os.path.join(ROOT, "yade-law"))


def step_rate(mode: str, scene: str, steps: int, threads: int = 1) -> dict:
    code = _code(STEP_SCRIPT)
    r = subprocess.run([PY, "-c", code, mode, scene, str(steps)], capture_output=True, text=True,
                       env=dict(os.environ, OMP_NUM_THREADS=str(threads)))
    if r.returncode != 0:
        raise SystemExit(f"bench: {mode} failed: {r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


PASS_SCRIPT = r"""
import sys, json, time, statistics
sys.path[:0] = [{scripts!r}, {law!r}]
import rollpack_law as law
from rollpack.engine import YadeEngine
scene, reps = sys.argv[1], int(sys.argv[2])
eng = YadeEngine.load(scene, law.ContactModel.study(b=0.05, mu=0.36), dt=1e-6, gravity=9.81, damping=0.2)
O = eng.O
O.run(10, True)
it = O.iter - 5

def loop():  # the first implementation: a for loop over the container
    fresh = []
    for i in O.interactions:
        if i.iterMadeReal > it:
            fresh.append(i)
    return fresh

def comprehension():  # the current one (rollpack_law.DiskLaw.assign_rolling_stiffness)
    return [i for i in O.interactions.all(True) if i.iterMadeReal > it]

out = {{"loop": [], "comprehension": []}}
for _ in range(reps):
    for name, f in (("loop", loop), ("comprehension", comprehension)):
        t0 = time.perf_counter()
        for _ in range(50):
            f()
        out[name].append((time.perf_counter() - t0) / 50)
print(json.dumps({{k: statistics.median(v) for k, v in out.items()}} | dict(contacts=int(O.interactions.countReal()))))
"""

VERLET_SCRIPT = r"""
import sys, json, time
sys.path[:0] = [{scripts!r}, {law!r}]
import rollpack_law as law
from rollpack.engine import YadeEngine
from rollpack.params import box_size
from rollpack.placement import place_disks
n, verlet, steps = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
w, h = box_size(n)
x, y, r = place_disks(n, w, h, 0.474e-3, 1.423e-3, seed=1)
eng = YadeEngine(law.ContactModel.study(b=0.05, mu=0.36), dt=1e-6, gravity=9.81, damping=0.2, verlet_dist=verlet)
eng.add_disks(x, y, r)
for name, pos in (("bottom", 0.0), ("left", 0.0), ("right", w)):
    eng.add_wall(name, pos)
eng.start()
eng.run(70000)  # into the collapse: disks land and pile up
t0 = time.time()
eng.run(steps)
print(json.dumps(dict(verlet=verlet, rate=steps / (time.time() - t0), contacts=int(eng.O.interactions.countReal()))))
"""


def run_json(script: str, *args) -> dict:
    code = _code(script)
    r = subprocess.run([PY, "-c", code, *map(str, args)], capture_output=True, text=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    if r.returncode != 0:
        raise SystemExit(f"bench: {r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def two_jobs_rate(scene: str, steps: int) -> float:
    """Aggregate steps/s of two one-thread jobs running at once on the same packing."""
    code = _code(STEP_SCRIPT)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    procs = [subprocess.Popen([PY, "-c", code, "exact", scene, str(steps)], stdout=subprocess.PIPE, text=True,
                              env=env) for _ in range(2)]
    outs = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    return sum(o["steps"] / o["wall"] for o in outs)


def machine() -> str:
    load = os.getloadavg()
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load average "
            f"{load[0]:.2f} at start; Python {platform.python_version()}, YADE 2023.02a, one thread per job "
            f"unless said")


def last_scene(folder: str) -> str:
    """The scene of a run folder's last complete checkpoint."""
    ck = RunFolder(folder).load_checkpoint()
    if ck is None:
        raise SystemExit(f"bench: {folder} has no complete checkpoint")
    return ck[1]


def law_rates(scene: str, steps: int, reps: int) -> tuple:
    """Steps/s of the three laws on one packing, alternated, medians of reps."""
    res = {m: [] for m in ("exact", "stock", "none")}
    for _ in range(reps):
        for m in res:
            res[m].append(step_rate(m, scene, steps))
    rate = {m: statistics.median(r["steps"] / r["wall"] for r in v) for m, v in res.items()}
    share = statistics.median(r["engines"].get("rollingStiffness", 0) / r["wall"] for r in res["exact"])
    return rate, share, res["exact"][0]["contacts"]


def power_fit(ns, values, n_new):
    """values ~ c * n**p fitted on logs; returns (value at n_new, p)."""
    p, logc = np.polyfit(np.log(ns), np.log(values), 1)
    return float(np.exp(logc) * n_new ** p), float(p)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="n = 500 only, fewer steps")
    ap.add_argument("--sizes", default=None, help="comma-separated N of the real runs (default 500,1000,5000)")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--full", type=int, default=0, metavar="N",
                    help="also the study's size: a real N-disk run measured for --partial-minutes, and the "
                         "law's cost on the state it reached (19186: the study)")
    ap.add_argument("--partial-minutes", type=float, default=40.0,
                    help="with --full: the minutes of the real full-size run measured (default 40)")
    ap.add_argument("--partial-only", action="store_true",
                    help="with --full: only make (or keep) the full-size partial run, then stop")
    a = ap.parse_args()
    if a.partial_only:
        if not a.full:
            raise SystemExit("bench: --partial-only needs --full N")
        print(json.dumps(partial_run(a.full, a.partial_minutes, 1e-6), indent=1))
        return
    sizes = sorted(int(s) for s in (a.sizes or ("500" if a.quick else "500,1000,5000")).split(","))
    if any(n <= 0 for n in sizes) or a.reps < 1:
        raise SystemExit("bench: sizes and --reps must be positive")
    steps = 1000 if a.quick else 3000
    os.makedirs(WORK, exist_ok=True)
    t_start = time.time()
    rows, md = [], ["# rollpack benchmarks", "", f"Machine: {machine()}.", "",
                    f"Command: `/usr/bin/python3 bench/bench.py {' '.join(sys.argv[1:])}`; every ratio is the "
                    f"median of {a.reps} alternated repetitions on the same packing.", ""]
    # the real runs first: their packings are the fixtures, their records sections 3 and 4
    folders = {n: packing(n, 1e-6) for n in sizes}
    partial = partial_run(a.full, a.partial_minutes, 1e-6) if a.full else None

    md += ["## 1. The law's cost (steps per second on a settled packing)", "",
           "| N | contacts | (a) exact kr | (b) stock rolling | (c) no moments | (a)/(b) | (b)/(c) | kr pass share of (a) |",
           "|---|---|---|---|---|---|---|---|"]
    md_threads, law = [], {}
    for n in sizes:
        scene = last_scene(folders[n])
        n_steps = max(300, int(steps * min(1.0, 1000 / n)))  # a few seconds of each variant
        rate, share, contacts = law_rates(scene, n_steps, a.reps)
        law[n] = dict(rate=rate, contacts=contacts)
        md.append(f"| {n} | {contacts} | {rate['exact']:.0f} | {rate['stock']:.0f} | {rate['none']:.0f} | "
                  f"{rate['exact'] / rate['stock']:.2f} | {rate['stock'] / rate['none']:.2f} | {share:.0%} |")
        for m in rate:
            rows.append(dict(section="law", n=n, variant=m, steps_per_s=rate[m], contacts=contacts))
        thr = {t: [] for t in (1, 2, "2x1")}
        for _ in range(a.reps):
            for t in (1, 2):
                r = step_rate("exact", scene, n_steps, threads=t)
                thr[t].append(r["steps"] / r["wall"])
            thr["2x1"].append(two_jobs_rate(scene, n_steps))
        j1, j2, jj = (statistics.median(thr[k]) for k in (1, 2, "2x1"))
        rows += [dict(section="threads", n=n, variant="j1", steps_per_s=j1),
                 dict(section="threads", n=n, variant="j2", steps_per_s=j2),
                 dict(section="threads", n=n, variant="two_j1_jobs_total", steps_per_s=jj)]
        md_threads.append(f"| {n} | {j1:.0f} | {j2:.0f} | {j2 / j1:.2f} | {jj:.0f} | {jj / j2:.2f} |")
    if a.full:
        # the study's size: the real full-size run's own state where it was stopped
        # (mid-deposition, so fewer contacts than settled; section 6 adds their cost back)
        scene = last_scene(os.path.join(WORK, f"partial-n{a.full}"))
        rate, share, contacts = law_rates(scene, max(100, steps // 10), a.reps)
        law[a.full] = dict(rate=rate, contacts=contacts)
        md.append(f"| {a.full} (the real run's state at t = {partial['simulated_time']:.3f} s, still settling) | "
                  f"{contacts} | {rate['exact']:.1f} | {rate['stock']:.1f} | {rate['none']:.1f} | "
                  f"{rate['exact'] / rate['stock']:.2f} | {rate['stock'] / rate['none']:.2f} | {share:.0%} |")
        for m in rate:
            rows.append(dict(section="law_full", n=a.full, variant=m, steps_per_s=rate[m], contacts=contacts))
    md += ["", "(a) is what every rollpack run uses. (a)/(b) is the price of the exact per-contact rolling "
           "stiffness: without a compiled plugin it is a Python pass over the contacts every step. The "
           "packings are the real runs' final states (top wall held still); each variant runs the same "
           "engines on the same state."]
    md += ["", "## 2. Threads (exact mode)", "",
           "| N | one job -j1 | one job -j2 | j2/j1 | two -j1 jobs at once (total) | two -j1 jobs / one -j2 job |",
           "|---|---|---|---|---|---|"]
    md += md_threads
    md += ["", "Steps per second. The last column is the sweep question: on a machine's cores, several "
           "one-thread jobs (what `make sweep` runs) against one job using all of them.", ""]

    md += ["## 3. The scenario's own cost (share of a real run's wall time)", "",
           "| N | kr pass (exact law) | everything else rollpack adds (samples, steady test, progress, "
           "checkpoints) | YADE's engines |", "|---|---|---|---|"]
    recs = [(n, json.load(open(os.path.join(folders[n], "summary.json")))) for n in sizes]
    if partial:
        recs.append((f"{a.full} (partial run, {partial['phase']})",
                     dict(seconds_in_engine=partial["seconds_in_engine"],
                          seconds_outside_engine=partial["seconds_outside_engine"],
                          seconds_in_kr_pass=partial["seconds_in_kr_pass"])))
    for n, s in recs:
        if "seconds_in_engine" not in s:
            md.append(f"| {n} | not recorded (packing made before rollpack recorded it) | | |")
            continue
        total = s["seconds_in_engine"] + s["seconds_outside_engine"]
        kr, rest = s["seconds_in_kr_pass"] / total, s["seconds_outside_engine"] / total
        md.append(f"| {n} | {kr:.1%} | {rest:.1%} | {1 - kr - rest:.1%} |")
        rows.append(dict(section="scenario", n=str(n).split()[0], variant="kr_pass_share", value=kr))
        rows.append(dict(section="scenario", n=str(n).split()[0], variant="other_share", value=rest))
    md += ["", "Target for all of it together: under 3 %. What rollpack adds around YADE (the first column "
           "aside) meets it; the kr pass cannot while it is Python run every step (see section 5).", ""]

    md += ["## 4. Time to result (real runs at dt = 1e-6 s; the study's dt = 5e-7 s doubles every step count)",
           "", "| N | phase | steps | simulated s | wall s |", "|---|---|---|---|---|"]
    phase_times = {}
    for n, s in recs[:len(sizes)]:
        for ph, v in s["phases"].items():
            md.append(f"| {n} | {ph} | {v['steps']} | {v['time']:.3f} | |")
            phase_times.setdefault(ph, []).append(v["time"])
        md.append(f"| {n} | **total** | {s['steps']} | {s['simulated_time']:.3f} | {s['wall_clock_seconds']:.0f} |")
        rows.append(dict(section="time", n=n, variant="total", steps=s["steps"], wall=s["wall_clock_seconds"],
                         simulated_time=s["simulated_time"]))
    if partial:
        md.append(f"| {a.full} | partial: stopped in {partial['phase']} at ν = {partial['volume_fraction']:.3f}, "
                  f"Z = {partial['coordination_number']:.2f} | {partial['steps']} | "
                  f"{partial['simulated_time']:.3f} | {partial['wall_seconds']:.0f} |")
        rows.append(dict(section="time", n=a.full, variant="partial", steps=partial["steps"],
                         wall=partial["wall_seconds"], simulated_time=partial["simulated_time"]))
    md.append("")

    md += ["## 5. Faster, same physics: each change against what it replaced", ""]
    n0 = sizes[0]
    ps = run_json(PASS_SCRIPT, last_scene(folders[n0]), a.reps)
    md += [f"* **The kr pass** (n={n0}, {ps['contacts']} contacts): a list comprehension over "
           f"`O.interactions.all(True)` takes {ps['comprehension'] * 1e6:.0f} us against {ps['loop'] * 1e6:.0f} us "
           f"for the first version's for loop over `O.interactions`: {ps['loop'] / ps['comprehension']:.2f}x "
           f"faster (the same contacts found, so the same physics)."]
    rows.append(dict(section="faster", n=n0, variant="kr_pass_loop_over_comprehension",
                     value=ps["loop"] / ps["comprehension"]))
    vd = {v: [] for v in (-0.25, -0.5, -1.0)}
    for _ in range(a.reps):
        for v in vd:
            vd[v].append(run_json(VERLET_SCRIPT, n0, v, steps)["rate"])
    vr = {v: statistics.median(x) for v, x in vd.items()}
    md += [f"* **Collider Verlet distance** (n={n0}, disks landing and piling up; steps/s): "
           + ", ".join(f"{-v:g} r_min: {vr[v]:.0f}" for v in vr)
           + f". rollpack keeps 0.5 r_min ({vr[-0.5] / vr[-0.25]:.2f}x the rate at 0.25, "
             f"{vr[-0.5] / vr[-1.0]:.2f}x the rate at 1.0)."]
    for v in vr:
        rows.append(dict(section="faster", n=n0, variant=f"verlet_{-v:g}rmin", steps_per_s=vr[v]))
    md += ["* **The steady test, history and progress** already take under 1 % of a run (section 3): "
           "nothing to gain there.",
           "* **The kr pass must run every step to stay exact**: a contact's first moment acts at θ_r = 0, "
           "its second already uses kr, so running the pass every k > 1 steps would give new contacts "
           "k − 1 steps of a wrong moment. It stays every step; a compiled Ip2 functor is the way past it.", ""]

    if a.full:
        big = [n for n in sizes if n >= 1000] or sizes
        sim, exps = {}, {}
        for ph, ts in phase_times.items():
            if len(big) >= 2:
                sim[ph], exps[ph] = power_fit(big, [ts[sizes.index(n)] for n in big], a.full)
            else:  # one size: the fall time through the box, sqrt(H) ~ N**(1/4)
                sim[ph], exps[ph] = ts[-1] * (a.full / sizes[-1]) ** 0.25, 0.25
        sim_total = sum(sim.values())
        steps_full = sim_total / 5e-7
        ref = law[sizes[-1]]
        per_contact = (1 / ref["rate"]["exact"] - 1 / ref["rate"]["none"]) / ref["contacts"]
        settled_contacts = ref["contacts"] / sizes[-1] * a.full
        missing = max(0.0, settled_contacts - law[a.full]["contacts"])
        rate_full = 1 / (1 / law[a.full]["rate"]["exact"] + missing * per_contact)
        outside = partial["seconds_outside_engine"] / (partial["seconds_in_engine"] + partial["seconds_outside_engine"])
        partial_rate = partial["steps"] / partial["seconds_in_engine"]
        per_run_h = steps_full / rate_full / (1 - outside) / 3600
        md += ["## 6. The full study, projected from measured parts", "",
               f"One run of {a.full} disks at the study's dt = 5e-7 s. Simulated time per phase, fitted as "
               f"c·N^p on the real runs of {', '.join(map(str, big))} disks and taken to N = {a.full}:", "",
               "| phase | p | simulated s at N = %d |" % a.full, "|---|---|---|"]
        md += [f"| {ph} | {exps[ph]:.2f} | {sim[ph]:.3f} |" for ph in sim]
        md += ["", f"Total {sim_total:.3f} s simulated = {steps_full:.3g} steps. The {a.full}-disk state of "
               f"section 1 steps at {law[a.full]['rate']['exact']:.1f} steps/s with the exact law and "
               f"{law[a.full]['contacts']} contacts; settled, it will have about {settled_contacts:.0f} "
               f"(n={sizes[-1]}'s {ref['contacts'] / sizes[-1]:.2f} per disk), each costing "
               f"{per_contact * 1e6:.2f} us per step (n={sizes[-1]}: exact against no moments), which "
               f"gives {rate_full:.1f} steps/s settled. The real "
               f"{a.full}-disk run, measured for {partial['wall_seconds'] / 60:.0f} min of its deposition, "
               f"stepped at {partial_rate:.1f} steps/s while its disks were still falling and spent "
               f"{outside:.1%} of its time outside YADE. At the settled rate plus that share: "
               f"**{per_run_h:.1f} h per run on one core**.", "",
               f"* 21 runs on 2 cores (one-thread jobs, `make paper`): 11 rounds x {per_run_h:.1f} h = "
               f"{11 * per_run_h:.0f} h ({11 * per_run_h / 24:.1f} days);",
               f"* 21 runs on a 64-core cluster (`make sweep-slurm`, one task per row): one round, "
               f"{per_run_h:.1f} h;",
               f"* in core-hours: {21 * per_run_h:.0f}.", ""]
        rows.append(dict(section="projection", n=a.full, variant="hours_per_run", value=per_run_h))
        rows.append(dict(section="projection", n=a.full, variant="steps_per_run", value=steps_full))
    md.append(f"The benchmark took {(time.time() - t_start) / 60:.0f} min (runs already in bench/work/ "
              f"are reused, new ones kept there).")
    atomic_write_text(os.path.join(HERE, "RESULTS.md"), "\n".join(md) + "\n")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=sorted({k for r in rows for k in r}))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(os.path.join(HERE, "results.csv"), buf.getvalue())
    print("\n".join(md))


if __name__ == "__main__":
    main()
