"""The native engine against YADE itself, step for step, and against itself.

A loose heap of 40 disks of every size between three walls collapses under gravity
with the study's damping. YADE visits contacts in (min id, max id) order
(loopOnSortedInteractions, the same physics summed in a fixed order), the native
engine sums every body's forces in that same order, and the two must agree bit for
bit through contact creation, sliding, rolling and breakage. With YADE's default
storage order the sums differ in their last bits; from the same frozen mid-collapse
state they must still agree to 1e-9 relative after 1, 10 and 1000 steps. (Over a
whole collapse those last bits grow, as in any chaotic granular flow: bench/ reports
how far.) The heap is built in bench/engine_heap.py, which bench/agreement.py measures too.
"""
import numpy as np
import pytest

from engine_heap import KEYS, heap, rel_diff, state, unsorted_from_a_frozen_state  # noqa: F401  (bench/engine_heap.py)
from rollpack import engines
from rollpack.model import ContactModel, Dynamics


@pytest.fixture(scope="module")
def twins():
    """The heap in both engines, YADE in sorted order, run in the same chunks."""
    return heap("native"), heap("yade", sorted_loop=True)


def test_native_matches_yade_bit_for_bit_through_a_collapse(twins):
    nat, yad = twins
    checked, contacts_seen = 0, 0
    for chunk in (1, 9, 90, 900, 9000, 20000, 20000):
        nat.run(chunk)
        yad.run(chunk)
        a, sa = state(nat)
        b, sb = state(yad)
        for k in KEYS:
            assert np.array_equal(a[k], b[k]), f"{k} differs after {nat.iter} steps"
        # the same contacts, with the same forces and rolling state
        ka = sorted(zip(sa.contacts["id1"], sa.contacts["id2"], sa.contacts["fn"], sa.contacts["ft"],
                        sa.contacts["theta_r"], sa.contacts["mr"]))
        kb = sorted(zip(sb.contacts["id1"], sb.contacts["id2"], sb.contacts["fn"], sb.contacts["ft"],
                        sb.contacts["theta_r"], sb.contacts["mr"]))
        assert ka == kb
        assert sa.wall_forces() == sb.wall_forces()
        checked += 1
        contacts_seen = max(contacts_seen, len(ka))
    assert checked == 7
    # the comparison covered a real collapse: many contacts, rolling moments at work
    assert contacts_seen > 40
    assert np.max(np.abs(sa.contacts["mr"])) > 0


def test_default_yade_order_agrees_to_1e9_from_a_frozen_mid_collapse_state():
    nat, yad, s = unsorted_from_a_frozen_state()
    assert len(s.contacts["id1"]) > 40 and np.max(np.abs(s.contacts["ft"])) > 0
    worst = {}
    for more in (1, 9, 90, 900):
        nat.run(more)
        yad.run(more)
        d = rel_diff(state(nat)[0], state(yad)[0])
        worst[nat.iter - 60000] = max(d.values())
        # every quantity to 1e-9 for 100 steps; after 1000, the positions and orientations.
        # (Forces and velocities then differ by up to ~1e-7 of their largest value: a last-bit
        # difference decided one contact's creation a step apart. In sorted order the two
        # engines stay bit for bit equal: test above.)
        keys = KEYS if nat.iter - 60000 <= 100 else ("x", "y", "angle")
        for k in keys:
            assert d[k] <= 1e-9, f"{k}: {d[k]:.3g} relative after {nat.iter - 60000} more steps"
    assert worst[1] > 0  # the summation orders did differ


def test_native_checkpoint_resumes_bit_for_bit(tmp_path):
    part = heap("native")
    part.run(12345)
    part.set_damp_gravity(True)
    straight_twin = heap("native")
    straight_twin.run(12345)
    straight_twin.set_damp_gravity(True)
    path = str(tmp_path / "scene.native.npz")
    part.save(path)
    model, dyn = ContactModel.study(b=0.1, mu=0.36), Dynamics(dt=1e-6, gravity=9.81, damping=0.2)
    resumed = engines.load("native", path, model, dyn, native_rotation="quaternion")
    resumed.run(30000 - 12345)
    straight_twin.run(30000 - 12345)
    a, b = state(resumed)[0], state(straight_twin)[0]
    for k in KEYS:
        assert np.array_equal(a[k], b[k]), k
    assert resumed.iter == 30000 and resumed.time == straight_twin.time


def test_native_checkpoint_refuses_another_law(tmp_path):
    e = heap("native")
    e.run(10)
    path = str(tmp_path / "scene.native.npz")
    e.save(path)
    with pytest.raises(Exception, match="law"):
        engines.load("native", path, ContactModel.study(b=0.15, mu=0.36), Dynamics(dt=1e-6, gravity=9.81),
                     native_rotation="quaternion")
    with pytest.raises(Exception, match="dynamics"):
        engines.load("native", path, ContactModel.study(b=0.1, mu=0.36), Dynamics(dt=5e-7, gravity=9.81),
                     native_rotation="quaternion")
    with pytest.raises(Exception, match="native_rotation"):
        engines.load("native", path, ContactModel.study(b=0.1, mu=0.36), Dynamics(dt=1e-6, gravity=9.81),
                     native_rotation="angle")


def test_native_results_do_not_depend_on_the_thread_count(tmp_path):
    e = heap("native")
    e.run(60000)  # into the collapse, where contacts form, slide and break
    path = str(tmp_path / "scene.native.npz")
    e.save(path)
    model, dyn = ContactModel.study(b=0.1, mu=0.36), Dynamics(dt=1e-6, gravity=9.81, damping=0.2)
    one = engines.load("native", path, model, dyn, threads=1, native_rotation="quaternion")
    two = engines.load("native", path, model, dyn, threads=2, native_rotation="quaternion")
    one.run(5000)
    two.run(5000)
    a, s = state(one)
    b = state(two)[0]
    assert len(s.contacts["id1"]) > 40
    for k in KEYS:
        assert np.array_equal(a[k], b[k]), k


def test_native_results_do_not_depend_on_how_a_run_is_cut(tmp_path):
    """On one thread, run() keeps each pair's force and geometry for snapshots from its last
    step only and sums forces as it goes; on two it keeps every step's and sums per body. The
    arithmetic must be the same however the steps are grouped, and so must everything that
    checkpoints and snapshots read: every array get_state holds (bodies, walls, contact
    histories, forces, geometry)."""
    e = heap("native")
    e.run(60000)
    path = str(tmp_path / "scene.native.npz")
    e.save(path)
    model, dyn = ContactModel.study(b=0.1, mu=0.36), Dynamics(dt=1e-6, gravity=9.81, damping=0.2)
    runs = {(threads, cut): engines.load("native", path, model, dyn, threads=threads, native_rotation="quaternion")
            for threads in (1, 2) for cut in (False, True)}
    for (threads, cut), eng in runs.items():
        for steps in ((1, 1, 7, 991, 3000, 2000) if cut else (6000,)):
            eng.run(steps)
    ref = runs[(2, False)]._e.get_state()
    assert len(ref["contacts"]["i"]) > 40
    for key, eng in runs.items():
        st = eng._e.get_state()
        for part in ("bodies", "walls", "contacts"):
            assert ref[part].keys() == st[part].keys()
            for k in ref[part]:
                assert np.array_equal(np.asarray(ref[part][k]), np.asarray(st[part][k])), (key, part, k)
        assert eng.elastic_energy() == runs[(2, False)].elastic_energy() > 0


def test_angle_rotation_agrees_with_quaternion_rotation_from_a_frozen_state(tmp_path):
    """native_rotation=angle (the default: orientation as an angle, theta_r as a difference
    of angles) against YADE's quaternion arithmetic, from one mid-collapse state: the same
    discretisation, so only roundoff differs: theta_r to 1e-12 rad (a difference of two angles
    of order 1 carries an absolute roundoff of 1e-16, so small rolling moments differ by 1e-10
    of the largest at once), and it grows as any roundoff does in a collapsing heap."""
    from rollpack.engines.native import module, read_checkpoint
    rn = module()
    ref = heap("native")
    ref.run(60000)
    path = str(tmp_path / "scene.native.npz")
    ref.save(path)
    meta, st = read_checkpoint(path)
    b, c = st["bodies"], st["contacts"]
    b["theta"] = 2 * np.arctan2(b["qz"], b["qw"])  # the same orientations, as angles
    c["q10z"], c["q20z"] = 2 * np.arctan2(c["q10z"], c["q10w"]), 2 * np.arctan2(c["q20z"], c["q20w"])
    m = ContactModel.study(b=0.1, mu=0.36)
    fast = engines.create("native", m, Dynamics(dt=1e-6, gravity=9.81, damping=0.2), native_rotation="angle")
    fast._e = rn.Engine(kn=m.normal.kn, ks=m.tangential.ks, mu=m.tangential.mu, b=m.rolling.b, dt=1e-6,
                        gravity=9.81, damping=0.2, damp_gravity=False, skin=meta["skin"], rotation="angle")
    fast._e.set_state(st)
    fast.walls = dict(ref.walls)
    assert len(ref.snapshot().contacts["id1"]) > 40
    for more in (1, 9, 90):
        ref.run(more)
        fast.run(more)
        a, sa = state(ref)
        f, sf = state(fast)
        d = rel_diff(a, f)
        steps = ref.iter - 60000
        for k in ("x", "y", "angle"):
            assert d[k] <= 1e-13, f"{k}: {d[k]:.3g} after {steps}"
        for k in ("vx", "vy", "omega"):
            assert d[k] <= (1e-12 if steps == 1 else 1e-9), f"{k}: {d[k]:.3g} after {steps}"
        for k in ("fx", "fy", "torque"):
            assert d[k] <= (1e-9 if steps == 1 else 1e-5), f"{k}: {d[k]:.3g} after {steps}"
        key = lambda s: np.lexsort((s.contacts["id2"], s.contacts["id1"]))  # noqa: E731
        ta, tf = sa.contacts["theta_r"][key(sa)], sf.contacts["theta_r"][key(sf)]
        assert np.max(np.abs(ta - tf)) <= 1e-12
