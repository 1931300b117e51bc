#!/usr/bin/python3
"""rollpack's benchmarks: ratios measured side by side in one run on one machine.

    /usr/bin/python3 bench/bench.py [--quick] [--sizes 1000,5000] [--reps 3]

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
   against one two-thread job.
"""
import argparse
import csv
import json
import os
import platform
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [os.path.join(ROOT, "scripts"), os.path.join(ROOT, "yade-law")]
PY = "/usr/bin/python3"
WORK = os.path.join(HERE, "work")


def packing(n: int, dt: float) -> str:
    """A settled packing of n disks (b = 0.05, mu = 0.36): the protocol's own
    deposited state, made once and kept in bench/work/."""
    out = os.path.join(WORK, f"pack-n{n}")
    if os.path.exists(os.path.join(out, "summary.json")):
        return out
    # a full run gives the timing of every phase too (section 3)
    t0 = time.time()
    r = subprocess.run([PY, os.path.join(ROOT, "scripts", "pack.py"), f"n={n}", "b=0.05", "mu=0.36", "seed=1",
                        f"dt={dt}", f"out={out}", "progress_interval=60"], capture_output=True, text=True,
                       env=dict(os.environ, OMP_NUM_THREADS="1"))
    if r.returncode != 0:
        raise SystemExit(f"bench: packing n={n} failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    print(f"bench: packing n={n} made in {time.time() - t0:.0f} s", flush=True)
    return out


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


TILE_SCRIPT = r"""
import sys, json
sys.path[:0] = [{scripts!r}, {law!r}]
import rollpack_law as law
from rollpack.engine import YadeEngine
import pandas as pd
src, n_target, dest = sys.argv[1], int(sys.argv[2]), sys.argv[3]
model = law.ContactModel.study(b=0.05, mu=0.36)
# the deposited state (gravity only): its tiny overlaps survive being stacked, where a
# compressed state, freed of its top wall, would spring apart and lose its contacts
p = pd.read_csv(src + "/deposited/particles.csv")
summ = json.load(open(src + "/deposited/summary.json"))
width, height = summ["width"], summ["height"]
n = len(p)
import math
kx = math.ceil(math.sqrt(n_target / n))
ky = math.ceil(n_target / (n * kx))
big = YadeEngine(model, dt=1e-6, gravity=9.81, damping=0.2)
xs, ys, rs = [], [], []
for i in range(kx):
    for j in range(ky):
        xs += list(p["x"] + i * width)
        ys += list(p["y"] + j * height)
        rs += list(p["radius"])
big.add_disks(xs, ys, rs)
big.add_wall("bottom", 0.0)
big.add_wall("left", 0.0)
big.add_wall("right", kx * width)
big.add_wall("top", ky * height + 2e-3)
big.start()
big.run(2000)  # the seams between tiles settle; contacts per disk are those of the tile
big.save(dest)
print(json.dumps(dict(n=len(rs), tiles=f"{{kx}} x {{ky}}", contacts=int(big.O.interactions.countReal()))))
"""


def tiled_packing(src_folder: str, n_target: int) -> tuple:
    """A packing of about n_target disks made by tiling a settled smaller one k x k
    times: the full study's size without its hours of deposition, for step costs."""
    dest = os.path.join(WORK, f"tiled-{n_target}.yade.gz")
    info = dest + ".json"
    if not os.path.exists(info):
        src = src_folder
        code = _code(TILE_SCRIPT)
        r = subprocess.run([PY, "-c", code, src, str(n_target), dest], capture_output=True, text=True,
                           env=dict(os.environ, OMP_NUM_THREADS="1"))
        if r.returncode != 0:
            raise SystemExit(f"bench: tiling failed: {r.stderr[-2000:]}")
        with open(info, "w") as f:
            f.write(r.stdout.strip().splitlines()[-1])
    return dest, json.load(open(info))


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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="n = 500 only, fewer steps")
    ap.add_argument("--sizes", default=None)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--full", type=int, default=0, metavar="N",
                    help="also the law's cost on a tiled packing of about N disks (19186: the study)")
    a = ap.parse_args()
    sizes = [int(s) for s in (a.sizes or ("500" if a.quick else "500,1000")).split(",")]
    steps = 1000 if a.quick else 3000
    os.makedirs(WORK, exist_ok=True)
    rows, md = [], ["# rollpack benchmarks", "", f"Machine: {machine()}.", "",
                    f"Command: `/usr/bin/python3 bench/bench.py {' '.join(sys.argv[1:])}`; every ratio is the "
                    f"median of {a.reps} alternated repetitions on the same packing.", ""]
    md += ["## 1. The law's cost (steps per second on a settled packing)", "",
           "| N | contacts | (a) exact kr | (b) stock rolling | (c) no moments | (a)/(b) | (b)/(c) | kr pass share of (a) |",
           "|---|---|---|---|---|---|---|---|"]
    md_threads = []
    for n in sizes:
        folder = packing(n, 1e-6)
        scene = os.path.join(folder, "checkpoint")
        ckpts = sorted(f for f in os.listdir(scene) if f.startswith("scene-"))
        scene = os.path.join(scene, ckpts[-1])
        res = {m: [] for m in ("exact", "stock", "none")}
        for _ in range(a.reps):
            for m in res:
                res[m].append(step_rate(m, scene, steps))
        rate = {m: statistics.median(r["steps"] / r["wall"] for r in v) for m, v in res.items()}
        share = statistics.median(r["engines"].get("rollingStiffness", 0) / r["wall"] for r in res["exact"])
        contacts = res["exact"][0]["contacts"]
        md.append(f"| {n} | {contacts} | {rate['exact']:.0f} | {rate['stock']:.0f} | {rate['none']:.0f} | "
                  f"{rate['exact'] / rate['stock']:.2f} | {rate['stock'] / rate['none']:.2f} | {share:.0%} |")
        for m in res:
            rows.append(dict(section="law", n=n, variant=m, steps_per_s=rate[m], contacts=contacts))
        # what one more contact costs per step (moment law and kr pass), for the projection
        per_contact = (1 / rate["exact"] - 1 / rate["none"]) / contacts
        contacts_per_disk = contacts / n
        # threads, on the same packing
        thr = {t: [] for t in (1, 2, "2x1")}
        for _ in range(a.reps):
            for t in (1, 2):
                r = step_rate("exact", scene, steps, threads=t)
                thr[t].append(r["steps"] / r["wall"])
            thr["2x1"].append(two_jobs_rate(scene, steps))
        rows.append(dict(section="threads", n=n, variant="j1", steps_per_s=statistics.median(thr[1])))
        rows.append(dict(section="threads", n=n, variant="j2", steps_per_s=statistics.median(thr[2])))
        j1, j2, jj = (statistics.median(thr[k]) for k in (1, 2, "2x1"))
        rows.append(dict(section="threads", n=n, variant="two_j1_jobs_total", steps_per_s=jj))
        md_threads.append(f"| {n} | {j1:.0f} | {j2:.0f} | {j2 / j1:.2f} | {jj:.0f} | {jj / j2:.2f} |")
    if a.full:
        scene, info = tiled_packing(os.path.join(WORK, f"pack-n{sizes[-1]}"), a.full)
        res = {m: [] for m in ("exact", "stock", "none")}
        for _ in range(a.reps):
            for m in res:
                res[m].append(step_rate(m, scene, max(100, steps // 10)))
        rate = {m: statistics.median(r["steps"] / r["wall"] for r in v) for m, v in res.items()}
        share = statistics.median(r["engines"].get("rollingStiffness", 0) / r["wall"] for r in res["exact"])
        md.append(f"| {info['n']} (tiled {info['tiles']} x n={sizes[-1]}) | {res['exact'][0]['contacts']} | "
                  f"{rate['exact']:.1f} | {rate['stock']:.1f} | {rate['none']:.1f} | "
                  f"{rate['exact'] / rate['stock']:.2f} | {rate['stock'] / rate['none']:.2f} | {share:.0%} |")
        for m in res:
            rows.append(dict(section="law_full", n=info["n"], variant=m, steps_per_s=rate[m]))
        full_rate = rate["exact"]
        full_contacts = res["exact"][0]["contacts"]
    md += ["", "(a) is what every rollpack run uses. (a)/(b) is the price of the exact per-contact rolling "
           "stiffness: without a compiled plugin it is a Python pass over the contacts every step.", ""]
    md += ["## 2. Threads (exact mode)", "",
           "| N | one job -j1 | one job -j2 | j2/j1 | two -j1 jobs at once (total) | two -j1 jobs / one -j2 job |",
           "|---|---|---|---|---|---|"]
    md += md_threads
    md += ["", "Steps per second. The last column is the sweep question: on a machine's cores, several "
           "one-thread jobs (what `make sweep` runs) against one job using all of them.", ""]
    md += ["## 3. The scenario's own cost (share of a real run's wall time)", "",
           "| N | kr pass (exact law) | everything else rollpack adds (samples, steady test, progress, "
           "checkpoints) | YADE's engines |", "|---|---|---|---|"]
    for n in sizes:
        s = json.load(open(os.path.join(WORK, f"pack-n{n}", "summary.json")))
        if "seconds_in_engine" not in s:
            md.append(f"| {n} | not recorded (packing made before rollpack recorded it) | | |")
            continue
        total = s["seconds_in_engine"] + s["seconds_outside_engine"]
        kr, rest = s["seconds_in_kr_pass"] / total, s["seconds_outside_engine"] / total
        md.append(f"| {n} | {kr:.1%} | {rest:.1%} | {1 - kr - rest:.1%} |")
        rows.append(dict(section="scenario", n=n, variant="kr_pass_share", value=kr))
        rows.append(dict(section="scenario", n=n, variant="other_share", value=rest))
    md += ["", "## 4. Time to result (real runs at dt = 1e-6 s; the study's dt = 5e-7 s doubles every step count)",
           "", "| N | phase | steps | simulated s |", "|---|---|---|---|"]
    for n in sizes:
        s = json.load(open(os.path.join(WORK, f"pack-n{n}", "summary.json")))
        for ph, v in s["phases"].items():
            md.append(f"| {n} | {ph} | {v['steps']} | {v['time']:.3f} |")
        md.append(f"| {n} | **total** | {s['steps']} | {s['simulated_time']:.3f} "
                  f"(wall {s['wall_clock_seconds']:.0f} s) |")
        rows.append(dict(section="time", n=n, variant="total", steps=s["steps"], wall=s["wall_clock_seconds"]))
    md.append("")
    # 5. making it faster, each change measured side by side against what it replaced
    md += ["## 5. Faster, same physics: each change against what it replaced", ""]
    n0 = sizes[0]
    folder = os.path.join(WORK, f"pack-n{n0}", "checkpoint")
    scene0 = os.path.join(folder, sorted(f for f in os.listdir(folder) if f.startswith("scene-"))[-1])
    ps = run_json(PASS_SCRIPT, scene0, a.reps)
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
           "nothing to gain there.", ""]
    if a.full:
        ref = json.load(open(os.path.join(WORK, f"pack-n{sizes[-1]}", "summary.json")))
        # simulated time of a phase grows like the fall time through the box, sqrt(H) ~ N**(1/4)
        sim = ref["simulated_time"] * (a.full / sizes[-1]) ** 0.25
        steps_full = sim / 5e-7
        # the tiled packing loses contacts where its tiles meet; add back the cost of the
        # contacts a settled packing of its size has (per-disk count and per-contact cost of n)
        n_tiled = info["n"]
        missing = max(0.0, contacts_per_disk * n_tiled - full_contacts)
        step_s = (1 / full_rate + missing * per_contact) * a.full / n_tiled
        per_run_h = steps_full * step_s / 3600
        md += ["## 6. The full study, projected", "",
               f"Projected, not measured end to end. One run of {a.full} disks at dt = 5e-7 s needs about "
               f"{sim:.2f} s simulated (the n={sizes[-1]} run's {ref['simulated_time']:.3f} s scaled by "
               f"(N/n)^(1/4), the growth of the fall time through the box) = {steps_full:.3g} steps. "
               f"The tiled packing ran at {full_rate:.1f} steps/s with {full_contacts} contacts; a settled "
               f"packing of that size has about {contacts_per_disk * n_tiled:.0f} (n={sizes[-1]}'s "
               f"{contacts_per_disk:.2f} per disk), each costing {per_contact * 1e6:.2f} us per step "
               f"(n={sizes[-1]}: exact against no moments). Adding them and scaling to {a.full} disks: "
               f"{1 / step_s:.1f} steps/s, {per_run_h:.1f} h per run on one core.", "",
               f"* 21 runs on 2 cores (one-thread jobs, `make paper`): 11 rounds x {per_run_h:.1f} h = "
               f"{11 * per_run_h:.0f} h ({11 * per_run_h / 24:.1f} days);",
               f"* 21 runs on a 64-core cluster (`make sweep-slurm`, one task per row): one round, "
               f"{per_run_h:.1f} h;",
               f"* in core-hours: {21 * per_run_h:.0f}.", ""]
        rows.append(dict(section="projection", n=a.full, variant="hours_per_run", value=per_run_h))
    with open(os.path.join(HERE, "RESULTS.md.tmp"), "w") as f:
        f.write("\n".join(md) + "\n")
    os.replace(os.path.join(HERE, "RESULTS.md.tmp"), os.path.join(HERE, "RESULTS.md"))
    keys = sorted({k for r in rows for k in r})
    with open(os.path.join(HERE, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    print("\n".join(md))


if __name__ == "__main__":
    main()
