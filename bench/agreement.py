#!/usr/bin/python3
"""How closely the engines agree: the numbers behind the manual's validation page (docs/manual/engines/validation.md).

    /usr/bin/python3 bench/agreement.py [--protocol results/validation/engines] [--out results/validation/agreement.md]

1. Step by step, on the 40-disk collapsing heap of bench/engine_heap.py (the heap of
   tests/test_engines_agree.py): the native
   engine (quaternion rotation) against YADE in sorted order over 200,000 steps (the largest
   difference of any body quantity, expected 0: bit for bit); then, from one frozen
   mid-collapse state reached bit for bit, YADE in its own storage order and the native engine
   with angle rotation, each against the native quaternion reference, 1 to 1e5 steps on.
2. The whole protocol: `python3 -m postproc compare-engines` on a folder of runs of both
   engines over seeds (params/validation.table: `make validation-engines` runs it and publishes
   results/validation/engines/, the default).
About 5 minutes for part 1 on one core.
"""
import argparse
import os
import subprocess
import sys

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import engine_heap as t  # noqa: E402  (the heap and the comparisons the tests hold)
from rollpack.engines.native import module, read_checkpoint  # noqa: E402
from rollpack.export import atomic_write_text  # noqa: E402
from rollpack.model import ContactModel, Dynamics  # noqa: E402

FREEZE = 60000


def bitwise(steps=200_000, chunk=20_000):
    nat, yad = t.heap("native"), t.heap("yade", sorted_loop=True)
    worst, contacts = 0.0, 0
    for _ in range(steps // chunk):
        nat.run(chunk)
        yad.run(chunk)
        a, s = t.state(nat)
        b, _ = t.state(yad)
        worst = max(worst, max(float(np.max(np.abs(a[k] - b[k]))) for k in t.KEYS))
        contacts = max(contacts, len(s.contacts["id1"]))
    return worst, contacts


def angle_twin(ref, tmp):
    """A native engine with angle rotation at the reference's state."""
    path = os.path.join(tmp, "frozen.native.npz")
    ref.save(path)
    meta, st = read_checkpoint(path)
    b, c = st["bodies"], st["contacts"]
    b["theta"] = 2 * np.arctan2(b["qz"], b["qw"])
    c["q10z"], c["q20z"] = 2 * np.arctan2(c["q10z"], c["q10w"]), 2 * np.arctan2(c["q20z"], c["q20w"])
    from rollpack import engines
    m = ContactModel.study(b=0.1, mu=0.36)
    fast = engines.create("native", m, Dynamics(dt=1e-6, gravity=9.81, damping=0.2), native_rotation="angle")
    fast._e = module().Engine(kn=m.normal.kn, ks=m.tangential.ks, mu=m.tangential.mu, b=m.rolling.b, dt=1e-6,
                              gravity=9.81, damping=0.2, damp_gravity=False, skin=meta["skin"], rotation="angle")
    fast._e.set_state(st)
    fast.walls = dict(ref.walls)
    return fast


def growth(tmp):
    """Largest relative difference (of positions; of forces) against the quaternion reference."""
    nat, yad, _ = t.unsorted_from_a_frozen_state(FREEZE)
    fast = angle_twin(nat, tmp)
    rows, done = [], 0
    for more in (1, 9, 90, 900, 9000, 90000):
        for e in (nat, yad, fast):
            e.run(more)
        done += more
        a = t.state(nat)[0]
        dy, df = t.rel_diff(a, t.state(yad)[0]), t.rel_diff(a, t.state(fast)[0])
        rows.append((done, max(dy[k] for k in ("x", "y")), max(dy[k] for k in ("fx", "fy", "torque")),
                     max(df[k] for k in ("x", "y")), max(df[k] for k in ("fx", "fy", "torque"))))
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--protocol", default=os.path.join(ROOT, "results", "validation", "engines"))
    ap.add_argument("--out", default=os.path.join(ROOT, "results", "validation", "agreement.md"))
    a = ap.parse_args(argv)
    import tempfile
    worst, contacts = bitwise()
    with tempfile.TemporaryDirectory() as tmp:
        rows = growth(tmp)
    lines = ["# How closely the engines agree", "",
             "Written by `bench/agreement.py`; the tests that hold these bounds are in",
             "`tests/test_engines_agree.py` and `tests/test_engines.py`.", "",
             "## Step by step", "",
             "A loose heap of 40 disks of every size (d = 0.474–1.423 mm) between three walls collapses "
             "under gravity with the study's damping (b = 0.1, μ = 0.36, dt = 1e-6 s).", "",
             f"* native (quaternion rotation) against YADE visiting contacts in (min id, max id) order, "
             f"200,000 steps, up to {contacts} contacts: largest difference of any position, velocity, spin, "
             f"orientation, force or torque **{worst:.1e}** (bit for bit).",
             f"* from one frozen state at step {FREEZE:,} (reached bit for bit), the largest relative "
             "difference against native (quaternion) of the positions and of the forces and torques "
             "(relative to the largest of each):", "",
             "| steps on | YADE, own order: positions | YADE: forces | native angle: positions | native angle: forces |",
             "|---|---|---|---|---|"]
    lines += [f"| {n:,} | {p1:.1e} | {f1:.1e} | {p2:.1e} | {f2:.1e} |" for n, p1, f1, p2, f2 in rows]
    lines += ["", "Either way the difference starts in the last bits; in a collapsing heap it grows as any "
              "roundoff does, until after about 1e4 steps the trajectories have parted: the same physics, "
              "another realisation of it, which is what the protocol comparison below measures.", ""]
    if os.path.isdir(a.protocol):
        r = subprocess.run([sys.executable, "-m", "postproc", "compare-engines", a.protocol], cwd=ROOT,
                           capture_output=True, text=True)
        lines += ["## The whole protocol", "",
                  f"Runs below `{os.path.relpath(a.protocol, ROOT)}` (500 disks, dt = 1e-6 s, seeds 1–5), "
                  "by `python3 -m postproc compare-engines`: each engine's mean and standard error over "
                  "seeds, and their difference in units of its standard error.", "", r.stdout]
    atomic_write_text(a.out, "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
