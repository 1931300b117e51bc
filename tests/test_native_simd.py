"""The native engine's vector pass (AVX2, four pairs and four disks at a time) against its
scalar pass: the same bits, whatever the CPU runs.

Where the CPU has AVX2 the engine steps angle rotation four contacts at a time (the real ones,
merged in order with those forming in the step) and integrates four disks at a time; elsewhere it runs the one-pair, one-disk code. Each lane does
the scalar code's operations in its order, so a run's result must not depend on which pass ran:
otherwise a checkpoint written on one node would resume differently on another. This runs one
heap through what every scenario does to the engine (contacts forming, sliding, rolling and
breaking; a servo on the top wall; blocked disks; a tilted gravity; damping on the whole force
or sparing gravity) with the vector pass on and off, on one and two threads, and compares every
array of the engine's state after each phase.
"""
import numpy as np
import pytest

from rollpack import engines
from rollpack.engines.native import module
from rollpack.model import ContactModel, Dynamics
from rollpack.placement import place_disks

WIDTH, HEIGHT = 0.02, 0.03

pytestmark = pytest.mark.skipif(not module().Engine.cpu_has_avx2, reason="this CPU has no AVX2: no vector pass")


def heap(simd, threads):
    x, y, r = place_disks(300, WIDTH, HEIGHT, 0.474e-3, 1.423e-3, seed=11)
    e = engines.create("native", ContactModel.study(b=0.1, mu=0.36),
                       Dynamics(dt=1e-6, gravity=200.0, damping=0.2), threads=threads)
    e.add_disks(x, y, r)
    for wall, pos in (("bottom", 0.0), ("left", 0.0), ("right", WIDTH), ("top", HEIGHT)):
        e.add_wall(wall, pos)
    e.start()
    e._e.simd = simd
    assert e._e.simd == simd
    return e


def phases(e):
    """What the scenarios do to an engine, phase by phase; yields after each."""
    e.run(20000)  # a fall onto the floor under a strong gravity (a short test): contacts form
    yield "deposition"
    e.start_servo("top", force=50.0, speed=0.5)
    e.set_blocked(np.arange(0, 300, 37))  # blocked disks, scattered through the id ranges
    e.set_gravity(180.0, 60.0)  # a tilted box
    e.set_damp_gravity(True)  # damping on the whole force
    e.run(6000)
    yield "servo, blocked, tilted, damped gravity"
    e.stop_servo("top")
    e.set_wall_velocity("top", 0.2)  # the top wall leaves: contacts break
    e.set_blocked(np.arange(0, 300, 37), False)
    e.set_damp_gravity(False)
    e.run(1)
    e.run(5999)
    yield "free again"


def test_vector_pass_gives_the_scalar_pass_bits_on_one_and_two_threads():
    scalar = heap(simd=False, threads=1)
    vector = {t: heap(simd=True, threads=t) for t in (1, 2)}
    runs = [phases(scalar)] + [phases(v) for v in vector.values()]
    for steps in zip(*runs):
        ref = scalar._e.get_state()
        assert len(ref["contacts"]["i"]) > 300, steps[0]  # a packing, not a gas
        for t, eng in vector.items():
            st = eng._e.get_state()
            for part in ("bodies", "walls", "contacts"):
                assert ref[part].keys() == st[part].keys()
                for k in ref[part]:
                    assert np.array_equal(np.asarray(ref[part][k]), np.asarray(st[part][k])), (steps[0], t, part, k)

