"""Do two builds of the native engine compute the same thing? Bit for bit, from one checkpoint.

A change to native/ that is meant to be faster and nothing else (memory layout, fused loops)
must leave every number unchanged. This loads one native checkpoint into each build, runs
both for the same steps in the same chunks, and compares every array of the engines' full
state (bodies, walls, contact histories, forces, geometry) after each chunk.

    /usr/bin/python3 bench/compare_builds.py OLD_BUILD_DIR NEW_BUILD_DIR CHECKPOINT \\
        [--steps 20000] [--chunk 5000] [--threads 1] [--rotation angle]

--rotation names the native_rotation to run in (default: the checkpoint's); a checkpoint
written in the other mode is refused, so each mode needs a checkpoint of its own.

Each build runs in its own process (both modules are called rollpack_native). Prints, per
chunk, the largest absolute difference over all arrays and the number of contacts, and exits
1 if any is nonzero. It also times each build's run() calls (not the state copies), so on a
quiet machine the last line's ratio is the speed-up of NEW over OLD on this state; --reps runs
old, new, old, new, ... and keeps each build's fastest rep.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)


def load_engine(build: str, checkpoint: str, threads: int, rotation: str | None = None):
    """The compiled engine of `build` with `checkpoint` loaded, under the law and dynamics the
    checkpoint records (rotation: the checkpoint's unless given). One build per process: the
    module is loaded once (bench/lockstep.py uses this too)."""
    from rollpack import engines
    from rollpack.engines import native
    from rollpack.engines.native import read_checkpoint
    from rollpack.model import ContactModel, Dynamics
    native.BUILD = os.path.abspath(build)  # before the first load: the adapter then runs this build
    meta, _ = read_checkpoint(checkpoint)
    law, dyn = meta["law"], meta["dynamics"]
    model = ContactModel.study(b=law["b"], mu=law["mu"], kn=law["kn"], ks=law["ks"],
                               areal_density=law["areal_density"])
    eng = engines.load("native", checkpoint, model, Dynamics(**dyn), threads=threads,
                       native_rotation=rotation or meta.get("rotation", "quaternion"))
    return eng._e


def worker(build: str, checkpoint: str, steps: int, chunk: int, threads: int, out: str,
           rotation: str | None = None) -> None:
    from rollpack.engines import native
    e = load_engine(build, checkpoint, threads, rotation)
    rn = native.module()
    arrays = {}
    done, k, seconds = 0, 0, 0.0
    while done < steps:
        n = min(chunk, steps - done)
        t0 = time.perf_counter()
        e.run(n)
        seconds += time.perf_counter() - t0
        done += n
        st = e.get_state()
        for part in ("bodies", "walls", "contacts"):
            for name, v in st[part].items():
                arrays[f"{k}/{part}/{name}"] = np.asarray(v)
        k += 1
    arrays["seconds"] = np.array(seconds)
    arrays["n_disks"] = np.array(e.n_disks)
    arrays["version"] = np.frombuffer(rn.__version__.encode(), dtype=np.uint8)
    np.savez(out, **arrays)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("checkpoint")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--chunk", type=int, default=5000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reps", type=int, default=1)
    ap.add_argument("--rotation", choices=("angle", "quaternion"), default=None)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(a.old if a.worker == "old" else a.new, a.checkpoint, a.steps, a.chunk, a.threads,
               os.environ["ROLLPACK_COMPARE_OUT"], a.rotation)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        res, best = {}, {"old": float("inf"), "new": float("inf")}
        for rep in range(a.reps):
            for which in ("old", "new"):
                out = os.path.join(tmp, which + ".npz")
                subprocess.run([sys.executable, __file__, a.old, a.new, a.checkpoint, "--steps", str(a.steps),
                                "--chunk", str(a.chunk), "--threads", str(a.threads), "--worker", which,
                                *(["--rotation", a.rotation] if a.rotation else [])],
                               check=True, env=dict(os.environ, ROLLPACK_COMPARE_OUT=out))
                res[which] = dict(np.load(out))
                best[which] = min(best[which], float(res[which].pop("seconds")))
    old, new = res["old"], res["new"]
    n_disks = int(old.pop("n_disks")); new.pop("n_disks")
    print(f"old {bytes(old.pop('version')).decode()}  new {bytes(new.pop('version')).decode()}")
    worst = 0.0
    chunks = sorted({int(k.split('/')[0]) for k in old})
    for c in chunks:
        keys = [k for k in old if k.startswith(f"{c}/")]
        d = 0.0
        for k in keys:
            if k not in new or old[k].shape != new[k].shape:
                print(f"chunk {c}: {k} differs in shape")
                return 1
            if old[k].dtype.kind in "fc":
                same = np.array_equal(old[k], new[k], equal_nan=True)
                if not same:
                    d = max(d, float(np.nanmax(np.abs(old[k] - new[k]))))
                    d = d if d > 0 else float("inf")  # NaN placed differently
            elif not np.array_equal(old[k], new[k]):
                d = float("inf")
        worst = max(worst, d)
        print(f"after {min((c + 1) * a.chunk, a.steps):>9,} steps: contacts {len(old[f'{c}/contacts/i']):>7,}  "
              f"largest difference {d:.3g}")
    rate = {w: a.steps * n_disks / best[w] / 1e6 for w in best}
    print(f"{n_disks:,} disks, {a.threads} thread(s), fastest of {a.reps}: old {rate['old']:.2f}, "
          f"new {rate['new']:.2f} M particle-steps/s; new/old {rate['new'] / rate['old']:.3f}")
    print(json.dumps(dict(identical=worst == 0.0, largest_difference=worst, n_disks=n_disks, steps=a.steps,
                          threads=a.threads, old_mps=rate["old"], new_mps=rate["new"],
                          speedup=rate["new"] / rate["old"])))
    return 0 if worst == 0.0 else 1


if __name__ == "__main__":
    sys.exit(main())
