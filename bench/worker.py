#!/usr/bin/python3
"""One timed measurement in its own process (bench/bench.py starts it, one at a time or two at once).

    /usr/bin/python3 bench/worker.py '{"engine": "native", "path": "...native.npz", "options": {"threads": 1},
                                       "warmup": 20, "steps": 1000}'
    /usr/bin/python3 bench/worker.py '{"engine": "yade", "path": "...-exact.yade.gz", "what": "kr_pass", "reps": 3}'

Loads the state through the engine seam (rollpack.engines.load with the benchmark's law and
dynamics and the spec's engine options), runs `warmup` steps (contacts re-form in the first),
then times `steps` steps of engine.run alone (YADE: in calls of 100 steps, see CHUNK). Prints one JSON line: steps, wall [s], n, the
particle contacts after the run, the engine's own timings over the timed steps (YADE: its
Python kr pass) and the engine's version. (Peak RSS is measured by the parent, through GNU time.)
"""
import json
import os
import sys
import time

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)
import convert


#: timed steps per engine.run call, by engine (the rest: all in one call)
CHUNK = {"yade": 100}


def kr_pass(eng, reps: int) -> dict:
    """YADE's kr pass: the current walk (rollpack_law.DiskLaw.assign_rolling_stiffness: a for
    loop over O.interactions) against a list comprehension over O.interactions.all(True), which
    the pass used for a while."""
    import statistics
    O = eng.O
    eng.run(10)
    it = O.iter - 5

    def loop():
        fresh = []
        for i in O.interactions:
            if i.iterMadeReal > it:
                fresh.append(i)
        return fresh

    def comprehension():
        return [i for i in O.interactions.all(True) if i.iterMadeReal > it]

    if len(loop()) != len(comprehension()):
        raise SystemExit("worker: the two kr passes found different contacts")
    out = {"loop": [], "comprehension": []}
    for _ in range(reps):
        for name, f in (("loop", loop), ("comprehension", comprehension)):
            t0 = time.perf_counter()
            for _ in range(50):
                f()
            out[name].append((time.perf_counter() - t0) / 50)
    return {k: statistics.median(v) for k, v in out.items()} | dict(contacts=int(O.interactions.countReal()))


def main(spec: dict) -> dict:
    from rollpack import engines
    from rollpack.snapshot import n_particle_contacts
    eng = engines.load(spec["engine"], spec["path"], convert.model(), convert.dynamics(), **spec.get("options", {}))
    if spec.get("what") == "kr_pass":
        return kr_pass(eng, int(spec.get("reps", 3)))
    eng.run(int(spec.get("warmup", 20)))
    steps = int(spec["steps"])
    # YADE's O.run(n, wait=True) returns only at its wait loop's next poll (tens of ms late), which
    # a timed run of a second would feel; the adapter steps runs of <= 100 steps with O.step instead
    chunk = CHUNK.get(spec["engine"], steps)
    before = eng.timings()
    t0 = time.perf_counter()
    for k in range(0, steps, chunk):
        eng.run(min(chunk, steps - k))
    wall = time.perf_counter() - t0
    after = eng.timings()
    snap = eng.snapshot(contacts=True)
    # the native engine's rotation arithmetic, where the adapter has the choice
    settings = {k: getattr(eng, k) for k in ("rotation",) if isinstance(getattr(eng, k, None), str)}
    return dict(engine=spec["engine"], version=eng.version, settings=settings, steps=steps, wall=wall,
                n=snap.n_disks,
                contacts=n_particle_contacts(snap), timings={k: after[k] - before.get(k, 0.0) for k in after})


if __name__ == "__main__":
    result = main(json.loads(sys.argv[1]))
    print(json.dumps(result), flush=True)
    os._exit(0)  # YADE's atexit handlers can hang after a run
