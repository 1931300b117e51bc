"""What the engine seam offers besides the packing study's calls, on every engine it makes sense on.

Servos on any wall (the sign of each wall's outward normal, several at once), walls at a fixed
velocity, moved and removed, blocked disks and their place in the measures, gravity switched
off and on, native checkpoints that carry all of it, and the native engine against YADE (sorted)
bit for bit with all of it at work. The stand-in is a caricature: it runs the tests of what the
protocol reads (servo targets, wall motion, blocked disks, gravity), not those of mechanics.
"""
import math

import numpy as np
import pytest

from rollpack import engines
from rollpack import snapshot as snap
from rollpack.model import ContactModel, Dynamics

#: native in YADE's arithmetic, native in its default (angle) rotation, YADE
SETUPS = {"native": ("native", {"native_rotation": "quaternion"}), "native-angle": ("native", {}),
          "yade": ("yade", {})}
MECHANICS = list(SETUPS)
ALL = MECHANICS + ["standin"]
R = 0.5e-3  #: radius of the test disks [m]
OUTWARD = {"bottom": (0, -1), "left": (0, -1), "right": (0, 1), "top": (1, 1)}  # (axis 0: x / 1: y, sign)


def make(setup, gravity=0.0, damping=0.2, dt=1e-6, **opts):
    name, options = SETUPS.get(setup, (setup, {}))
    return engines.create(name, ContactModel.study(b=0.1, mu=0.36),
                          Dynamics(dt=dt, gravity=gravity, damping=damping), **{**options, **opts})


def pushed(s, wall):
    """How hard [N] the disks push `wall` along its outward normal."""
    axis, sign = {"bottom": (1, -1), "left": (0, -1), "right": (0, 1), "top": (1, 1)}[wall]
    w = s.walls[wall]
    return sign * (w["fx"] if axis == 0 else w["fy"])


def column(setup, wall, gap):
    """Three disks in a straight column along `wall`'s axis between it and the opposite wall,
    touching each other and the opposite wall, `gap` [m] from `wall`; no gravity."""
    axis = 0 if wall in ("left", "right") else 1
    along = np.array([R, 3 * R, 5 * R])
    xy = (along, np.zeros(3)) if axis == 0 else (np.zeros(3), along)
    e = make(setup)
    e.add_disks(*xy, np.full(3, R))
    low, high = ("left", "right") if axis == 0 else ("bottom", "top")
    e.add_wall(low, -gap if wall == low else 0.0)
    e.add_wall(high, 6 * R + (gap if wall == high else 0.0))
    e.start()
    return e, {low: high, high: low}[wall]


@pytest.mark.parametrize("wall", ["bottom", "left", "right", "top"])
@pytest.mark.parametrize("setup", ALL)
def test_a_servo_on_any_wall_holds_its_force_moving_in_or_out_as_it_must(setup, wall):
    force, speed, gap = 2.0, 0.002, 2e-6
    e, opposite = column(setup, wall, gap)
    axis, sign = OUTWARD[wall]
    p0 = e.snapshot(contacts=False).walls[wall]["position"]
    e.start_servo(wall, 3 * force, speed)  # pushed less than the target: the wall moves in
    e.run(200)
    s = e.snapshot(contacts=False)
    assert sign * s.walls[wall]["velocity"] < 0  # inward
    e.run(30000)
    s = e.snapshot(contacts=False)
    assert pushed(s, wall) == pytest.approx(3 * force, rel=1e-3)
    p1 = s.walls[wall]["position"]
    assert sign * (p1 - p0) < 0
    if setup != "standin":
        assert sign * e.snapshot(contacts=False).walls[wall]["velocity"] > -speed
        assert sign * (p1 - p0) < -gap  # it went in past the gap to press the column
        # the column carries the force to the opposite wall
        assert pushed(s, opposite) == pytest.approx(3 * force, rel=1e-3)
    e.start_servo(wall, force, speed)  # now pushed harder than the target: the wall backs off
    e.run(30)
    assert sign * e.snapshot(contacts=False).walls[wall]["velocity"] > 0
    e.run(30000)
    s = e.snapshot(contacts=False)
    assert pushed(s, wall) == pytest.approx(force, rel=1e-3)
    assert sign * (s.walls[wall]["position"] - p1) > 0
    if setup != "standin":
        assert pushed(s, opposite) == pytest.approx(force, rel=1e-3)
        # springs in series: backing off from 3F to F releases 2F/kn at each of the 4 contacts
        assert abs(s.walls[wall]["position"] - p1) == pytest.approx(4 * 2 * force / 4e7, rel=2e-2)


@pytest.mark.parametrize("setup", ALL)
def test_two_servos_at_once_hold_two_forces(setup):
    """One disk in a box of four walls touching it; servos on the left and bottom walls with
    different targets; the right and top walls stay put and take the same forces."""
    e = make(setup)
    e.add_disks([R], [R], [R])
    for wall, pos in (("bottom", -1e-6), ("left", -1e-6), ("right", 2 * R), ("top", 2 * R)):
        e.add_wall(wall, pos)
    e.start()
    e.start_servo("left", 1.0, 0.002)
    e.start_servo("bottom", 3.0, 0.002)
    e.run(30000)
    s = e.snapshot(contacts=False)
    assert pushed(s, "left") == pytest.approx(1.0, rel=1e-3)
    assert pushed(s, "bottom") == pytest.approx(3.0, rel=1e-3)
    assert s.walls["right"]["position"] == 2 * R and s.walls["top"]["position"] == 2 * R
    if setup != "standin":
        assert pushed(s, "right") == pytest.approx(1.0, rel=1e-3)
        assert pushed(s, "top") == pytest.approx(3.0, rel=1e-3)
        assert s.bodies["x"][0] == pytest.approx(2 * R - R + 1.0 / 4e7, rel=1e-3)
    # stopping one servo stops its wall and leaves the other at work
    e.stop_servo("left")
    x_left = e.snapshot(contacts=False).walls["left"]["position"]
    e.run(1000)
    s = e.snapshot(contacts=False)
    assert s.walls["left"]["position"] == x_left and s.walls["left"]["velocity"] == 0.0
    assert pushed(s, "bottom") == pytest.approx(3.0, rel=1e-3)


@pytest.mark.parametrize("wall", ["bottom", "left", "right", "top"])
@pytest.mark.parametrize("setup", MECHANICS)
def test_the_servo_sets_the_documented_velocity_every_period_steps_bit_for_bit(setup, wall):
    """velocity = outward * speed * clip((P - force)/force, -1, 1), P the outward push of the
    step just done, set in the step the servo starts and every `period` steps after; the top
    wall through start_top_servo (the packing study's call) too."""
    force, speed, period = 2.0, 0.002, 7
    e, _ = column(setup, wall, -1e-7)  # pressed in at the start: the servo first backs off
    _, sign = OUTWARD[wall]
    if wall == "top":
        e.start_top_servo(force, speed, period)
    else:
        e.start_servo(wall, force, speed, period)
    updates, v_prev = 0, 0.0
    for k in range(3 * period + 1):
        e.run(1)
        s = e.snapshot(contacts=False)
        v = s.walls[wall]["velocity"]
        if k % period == 0:
            p = pushed(s, wall)
            assert v == sign * (speed * max(-1.0, min(1.0, (p - force) / force))), k
            updates += 1
            if k == 0:  # pressed harder than the target: outward at full speed
                assert sign * v == pytest.approx(speed, rel=1e-6)
        else:
            assert v == v_prev, k
        v_prev = v
    assert updates == 4


@pytest.mark.parametrize("setup", ALL)
def test_a_wall_at_a_fixed_velocity_moves_by_v_t_and_stays_when_stopped(setup):
    e = make(setup)
    e.add_disks([5 * R], [R], [R])
    e.add_wall("bottom", 0.0)
    e.add_wall("right", 20 * R)
    e.start()
    v, steps, dt = -0.01, 4000, 1e-6
    e.set_wall_velocity("right", v)
    e.run(steps)
    s = e.snapshot(contacts=False)
    assert s.walls["right"]["velocity"] == v
    assert s.walls["right"]["position"] == pytest.approx(20 * R + v * steps * dt, rel=1e-12)
    e.set_wall_velocity("right", 0.0)
    e.run(100)
    assert e.snapshot(contacts=False).walls["right"]["position"] == s.walls["right"]["position"]


@pytest.mark.parametrize("setup", MECHANICS)
def test_a_moved_wall_presses_at_once_and_a_removed_wall_lets_the_disk_fall_through(setup):
    e = make(setup, gravity=9.81)
    e.add_disks([0.0], [R], [R])
    e.add_wall("bottom", 0.0)
    e.add_wall("top", 3 * R)
    e.start()
    e.set_blocked([0])
    e.move_wall("top", 2 * R - 1e-7)  # 0.1 um into the disk
    e.run(1)
    s = e.snapshot()
    assert s.walls["top"]["position"] == 2 * R - 1e-7
    assert pushed(s, "top") == pytest.approx(4e7 * 1e-7, rel=1e-6)
    e.remove_wall("top")
    e.set_blocked([0], False)
    e.run(1)
    s = e.snapshot()
    assert "top" not in s.walls and set(s.contacts["wall"][s.contacts["kind"] == "wall"]) <= {"bottom"}
    e.remove_wall("bottom")
    e.run(20000)  # 20 ms: it falls g t^2 / 2 = 2 mm, four radii
    s = e.snapshot()
    assert s.walls == {} and len(s.contacts["id1"]) == 0
    assert s.bodies["y"][0] + R < 0
    assert s.bodies["vy"][0] == pytest.approx(-9.81 * 0.02, rel=1e-3)


def base_and_two_disks(setup):
    """Four blocked disks in a row (a rough base, slightly overlapping), two free disks
    resting in two of its grooves under gravity."""
    s = 2 * R * (1 - 1e-3)
    h = math.sqrt((2 * R) ** 2 - (s / 2) ** 2)
    x = [0.0, s, 2 * s, 3 * s, s / 2, 5 * s / 2]
    y = [R, R, R, R, R + h, R + h]
    e = make(setup, gravity=9.81)
    e.add_disks(x, y, np.full(6, R))
    e.add_wall("bottom", -1.0)
    e.start()
    e.set_damp_gravity(True)  # damping on the whole force: rest is static equilibrium
    e.set_blocked([0, 1, 2, 3])
    return e


@pytest.mark.parametrize("setup", MECHANICS)
def test_blocked_disks_stay_put_bit_for_bit_under_load_and_are_left_out_of_the_measures(setup):
    e = base_and_two_disks(setup)
    s0 = e.snapshot()
    e.run(20000)
    s = e.snapshot()
    base = slice(0, 4)
    for k in ("x", "y", "angle", "vx", "vy", "omega"):
        assert np.array_equal(s.bodies[k][base], s0.bodies[k][base]), k
    assert list(s.bodies["blocked"]) == [True] * 4 + [False] * 2
    assert np.all(s.bodies["vy"][base] == 0.0)
    # the free disks rest on the base: each carries its weight through two contacts
    c = s.contacts
    part = c["kind"] == "particle"
    weight = float(s.bodies["mass"][4]) * 9.81
    on_base = part & np.isin(c["id2"], s.bodies["id"][4:])
    lift = c["fn"][on_base] * c["ny"][on_base] + c["ft"][on_base] * c["nx"][on_base]  # t = (-ny, nx)
    assert np.sum(lift) == pytest.approx(2 * weight, rel=1e-9)
    assert np.all(c["fn"][on_base] > 0)
    # Z: each free disk has two contacts (the base's own three touchings do not count)
    assert np.count_nonzero(part) == 7
    assert snap.coordination_number(s) == 2.0
    assert snap.volume_fraction(s, 1e-5) == pytest.approx(2 * math.pi * R * R / 1e-5, rel=1e-15)
    assert snap.kinetic_energy(s) < 1e-6 * weight * R
    assert snap.unbalanced_force(s, 9.81) < 1e-2
    # released, the base falls toward the floor far below (the disks on it are thrown up a
    # little as the base's overlaps relax), and the whole with it
    e.set_blocked([0, 1, 2, 3], False)
    e.run(1000)
    s = e.snapshot()
    assert not s.bodies["blocked"].any() and np.all(s.bodies["vy"][base] < 0)
    assert np.sum(s.bodies["mass"] * s.bodies["vy"]) < 0


def test_the_measures_count_blocked_disks_as_boundary():
    """A hand-made snapshot: disks 0 and 1 free, 2 and 3 blocked (one of them moving, as only a
    snapshot could say): contacts 0-1, 0-2, 2-3 and the wall with 3."""
    b = dict(id=np.arange(4), radius=np.array([1.0, 1.0, 2.0, 2.0]), mass=np.ones(4), inertia=np.ones(4),
             vx=np.array([1.0, 0.0, 5.0, 0.0]), vy=np.zeros(4), omega=np.zeros(4),
             fx=np.array([3.0, 0.0, 7.0, 0.0]), fy=np.zeros(4), blocked=np.array([False, False, True, True]))
    c = snap.contact_columns([0, 0, 2, 9], [1, 2, 3, 3], [False, False, False, True], {9: "bottom"},
                             np.zeros(4), np.zeros(4), np.ones(4), np.zeros(4), np.zeros(4),
                             (np.array([1.0, 1.0, 100.0, 100.0]), np.zeros(4)), (np.zeros(4), np.zeros(4)),
                             np.zeros(4), np.zeros(4), np.zeros(4))
    s = snap.Snapshot(0, 0.0, b, {}, c)
    assert snap.coordination_number(s) == 3 / 2  # disk 0: two contacts, disk 1: one
    assert snap.volume_fraction(s, 2 * math.pi) == 1.0
    assert snap.kinetic_energy(s) == 0.5
    assert snap.unbalanced_force(s, 0.0) == (3.0 / 2) / 1.0  # contacts 2-3 and wall-3 left out
    assert snap.motion_energy(s) == 0.5
    free = dict(b, blocked=np.zeros(4, dtype=bool))
    s = snap.Snapshot(0, 0.0, free, {}, c)
    assert snap.coordination_number(s) == 2 * 3 / 4 and snap.kinetic_energy(s) == 13.0


@pytest.mark.parametrize("setup", MECHANICS)
def test_without_gravity_a_disk_floats_at_constant_velocity_and_falls_again_with_it(setup):
    e = make(setup, gravity=9.81)
    e.add_disks([0.0], [0.0], [R])
    e.add_wall("bottom", -1.0)
    e.start()
    e.run(10)
    e.set_gravity(0.0)
    e.set_disk(0, vx=0.01, vy=0.02)
    e.run(1)
    s0 = e.snapshot(contacts=False)
    assert s0.gravity == 0.0  # what the measures use (unbalanced force)
    e.run(5000)
    s = e.snapshot(contacts=False)
    assert s.bodies["vx"][0] == s0.bodies["vx"][0] == 0.01 and s.bodies["vy"][0] == s0.bodies["vy"][0] == 0.02
    assert s.bodies["y"][0] - s0.bodies["y"][0] == pytest.approx(0.02 * 5000e-6, rel=1e-9)
    e.set_gravity(9.81)
    e.run(5000)
    s = e.snapshot(contacts=False)
    assert s.bodies["vy"][0] == pytest.approx(0.02 - 9.81 * 5000e-6, rel=1e-9)
    assert s.bodies["vx"][0] == 0.01


@pytest.mark.parametrize("damp_gravity", [False, True])
@pytest.mark.parametrize("setup", MECHANICS)
def test_tilted_gravity_accelerates_a_free_disk_along_it_and_is_damped_as_vertical_gravity_is(setup, damp_gravity):
    """A box tilted by t feels g*cos(t) along -y and g*sin(t) along +x (rollpack.scenarios.avalanche): a free
    disk falls along that direction, exactly, when damping spares gravity, and at (1 - 0.2) of it
    in each component when damping acts on the whole force (the disk moves with its acceleration)."""
    g, t, dt, steps = 9.81, math.radians(23.0), 1e-6, 2000
    e = make(setup, gravity=g, dt=dt)
    e.add_disks([0.0], [0.0], [R])
    e.add_wall("bottom", -1.0)
    e.start()
    e.set_damp_gravity(damp_gravity)
    e.set_gravity(g * math.cos(t), g * math.sin(t))
    e.run(steps)
    s = e.snapshot(contacts=False)
    f = 0.8 if damp_gravity else 1.0
    assert s.bodies["vx"][0] == pytest.approx(f * g * math.sin(t) * dt * steps, rel=1e-12)
    assert s.bodies["vy"][0] == pytest.approx(-f * g * math.cos(t) * dt * steps, rel=1e-12)
    assert s.bodies["x"][0] == pytest.approx(0.5 * f * g * math.sin(t) * (dt * steps) ** 2, rel=2e-3)
    assert s.gravity == pytest.approx(g * math.cos(t), rel=1e-15) and s.gravity_x == pytest.approx(g * math.sin(t))
    # the measures see the tilted weight: a disk whose contacts carry it exactly is balanced
    b = dict(s.bodies, fx=np.array([-float(s.bodies["mass"][0]) * s.gravity_x]),
             fy=np.array([float(s.bodies["mass"][0]) * s.gravity]))
    c = dict(fn=np.array([float(s.bodies["mass"][0]) * g]), ft=np.array([0.0]), id1=np.array([0]), id2=np.array([1]),
             kind=np.array(["wall"]))
    held = snap.Snapshot(0, 0.0, b, {}, c, s.gravity, s.gravity_x)
    assert snap.unbalanced_force(held, s.gravity, s.gravity_x) == pytest.approx(0.0, abs=1e-18)
    assert snap.unbalanced_force(held, s.gravity) == pytest.approx(math.sin(t), rel=1e-12)  # its weight's x part


def test_the_standin_reports_gravity_and_blocked_disks():
    e = make("standin", gravity=9.81)
    e.add_disks([R, 3 * R], [R, R], [R, R])
    e.add_wall("bottom", 0.0)
    e.start()
    e.set_blocked([0])
    e.run(1000)
    s = e.snapshot(contacts=False)
    assert list(s.bodies["blocked"]) == [True, False] and s.bodies["vx"][0] == 0.0
    w = float(s.bodies["mass"][1]) * 9.81
    assert -s.walls["bottom"]["fy"] == pytest.approx(w)  # the free disk's weight only
    e.set_gravity(0.0)
    s = e.snapshot(contacts=False)
    assert s.walls["bottom"]["fy"] == 0.0 and s.gravity == 0.0


# -- checkpoints -----------------------------------------------------------------------------


def busy_heap(remove: bool):
    """The 40-disk heap of test_engines_agree with everything at once: servos on the left and
    top walls, the right wall receding at a fixed velocity (or removed), five blocked disks,
    gravity changed."""
    from test_engines_agree import heap
    e = heap("native")
    e.run(3000)
    e.add_wall("top", 0.0085)
    e.start_servo("left", 0.02, 0.05)
    e.start_servo("top", 0.05, 0.05)
    if remove:
        e.remove_wall("right")
    else:
        e.set_wall_velocity("right", 0.02)
    e.set_blocked([0, 7, 13, 21, 33])
    e.set_gravity(5.0, 1.5)  # tilted, as a tilted box's (rollpack.scenarios.avalanche)
    return e


@pytest.mark.parametrize("remove", [False, True])
def test_native_checkpoint_resumes_bit_for_bit_with_servos_velocities_blocked_disks_gravity(tmp_path, remove):
    part, straight = busy_heap(remove), busy_heap(remove)
    part.run(7000)
    path = str(tmp_path / "scene.native.npz")
    part.save(path)
    model, dyn = ContactModel.study(b=0.1, mu=0.36), Dynamics(dt=1e-6, gravity=9.81, damping=0.2)
    resumed = engines.load("native", path, model, dyn, native_rotation="quaternion")
    resumed.run(8000)
    straight.run(15000)
    a, b = resumed._e.get_state(), straight._e.get_state()
    for part_ in ("bodies", "walls", "contacts"):
        for k in b[part_]:
            assert np.array_equal(np.asarray(a[part_][k]), np.asarray(b[part_][k])), (part_, k)
    assert a["scalars"] == b["scalars"] and len(a["scalars"]["servos"]) == 2
    assert a["scalars"]["gravity_x"] == 1.5 and resumed._e.gravity_x == 1.5
    sa, sb = resumed.snapshot(), straight.snapshot()
    assert sa.walls == sb.walls and set(sa.walls) == ({"bottom", "left", "top"} | (set() if remove else {"right"}))
    assert list(np.nonzero(sa.bodies["blocked"])[0]) == [0, 7, 13, 21, 33]
    # and all of it was at work: the servo walls moved, blocked disks did not
    assert sa.walls["left"]["position"] != 0.0 and sa.walls["top"]["position"] != 0.0085
    assert np.all(sa.bodies["vx"][[0, 7, 13, 21, 33]] == 0.0)


def test_yade_checkpoint_carries_servos_velocities_blocked_disks_gravity(tmp_path):
    e = make("yade", gravity=9.81)
    e.add_disks([R, 4 * R], [R, 5 * R], [R, R])
    for wall, pos in (("bottom", -1e-6), ("left", 0.0), ("right", 10 * R), ("top", 2 * R)):
        e.add_wall(wall, pos)
    e.start()
    e.start_servo("bottom", 1.0, 0.002)
    e.set_wall_velocity("right", 0.01)
    e.set_blocked([0])
    e.set_gravity(2.0, 0.7)
    e.remove_wall("left")
    e.run(500)
    path = str(tmp_path / "scene.yade.gz")
    e.save(path)
    e.run(300)
    want = e.snapshot(contacts=False)
    model, dyn = ContactModel.study(b=0.1, mu=0.36), Dynamics(dt=1e-6, gravity=9.81, damping=0.2)
    back = engines.load("yade", path, model, dyn)
    assert back.newton.gravity[1] == -2.0 and back.newton.gravity[0] == 0.7
    back.run(300)
    got = back.snapshot(contacts=False)
    assert got.walls == want.walls and got.walls["right"]["velocity"] == 0.01 and "left" not in got.walls
    for k in ("x", "y", "vx", "vy", "blocked"):
        assert np.array_equal(got.bodies[k], want.bodies[k]), k
    assert pushed(got, "bottom") > 0 and got.bodies["vy"][1] < 0


# -- the native engine against YADE -----------------------------------------------------------


def test_native_matches_yade_bit_for_bit_with_a_side_wall_servo_and_the_rest():
    """The heap of test_engines_agree, YADE in sorted order, with a servo on the right wall
    from the start, a left wall receding at a fixed velocity, three blocked disks, gravity
    halved midway, then the left wall moved and the servo moved to the left wall, and gravity
    tilted by 20 degrees (a tilted box's, rollpack.scenarios.avalanche) for the last 10,000 steps."""
    from test_engines_agree import KEYS, heap, state
    twins = heap("native"), heap("yade", sorted_loop=True)
    for e in twins:
        e.start_servo("right", 0.05, 0.05)
        e.set_wall_velocity("left", -0.01)
        e.set_blocked([3, 17, 30])
    servo_moved = False
    for chunk in (1, 99, 900, 9000, 10000, 10000):
        for e in twins:
            e.run(chunk)
        if twins[0].iter == 10000:
            for e in twins:
                e.set_gravity(4.905)
        if twins[0].iter == 20000:
            for e in twins:
                e.move_wall("left", -1e-4)
                e.start_servo("left", 0.03, 0.05)
                e.set_gravity(4.905 * math.cos(math.radians(20)), 4.905 * math.sin(math.radians(20)))
            servo_moved = True
        (a, sa), (b, sb) = state(twins[0]), state(twins[1])
        for k in KEYS:
            assert np.array_equal(a[k], b[k]), f"{k} differs after {twins[0].iter} steps"
        assert sa.walls == sb.walls, f"walls differ after {twins[0].iter} steps"
        assert np.array_equal(sa.bodies["blocked"], sb.bodies["blocked"])
    assert servo_moved and twins[0].iter == 30000
    # the servo did work: the right wall was pushed and moved
    assert sa.walls["right"]["position"] != 0.009 and pushed(sa, "right") > 0
    assert pushed(sa, "left") > 0
