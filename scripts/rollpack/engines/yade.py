"""Debian's YADE 2023.02a behind the engine seam: the reference engine.

The law is realised from YADE's own classes (yade-law/rollpack_law.py, which this module
alone loads, from its file, as ``rollpack.engines.yade.law``: per-disk
CohFrictMat, a frictionless wall FrictMat, the total-form rolling moment and a Python pass
that writes the exact kr into every new contact). Options: ``verlet_dist`` of the collider
(negative: that fraction of the smallest radius), ``rolling_mode`` (``exact``; ``stock`` and
``none`` are not the study's law, only the benchmarks' references) and ``sorted_loop``
(visit contacts in (min id, max id) order: the same physics, summed in the native engine's
order, for bit-for-bit comparisons). Checkpoints are YADE's own ``.yade.gz`` scenes, with the
law's record, the wall names and the servos in ``O.tags``; everything else the seam controls
lives in YADE's own state, which the scene carries: wall velocities (``state.vel`` of the
kinematic wall bodies), blocked disks (``blockedDOFs``), gravity (NewtonIntegrator.gravity),
removed walls (erased bodies). Each servo is a PyRunner labelled ``<wall>Servo``.
"""
from __future__ import annotations

import importlib.util
import json
import os
import sys

import numpy as np

from ..faults import maybe_die
from ..model import check_record
from ..snapshot import Snapshot, angle_from_quaternion, contact_columns

#: the YADE realisation of the law (YADE-side code, kept beside the package, not in it); this is
#: the one place the package locates it
LAW_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))),
                       "yade-law")


def _load_law():
    """yade-law/rollpack_law.py, loaded from its file (as engines.native loads its build), not looked
    up on the import path; registered as ``rollpack_law``, the name its per-step PyRunner imports."""
    if "rollpack_law" in sys.modules:
        return sys.modules["rollpack_law"]
    spec = importlib.util.spec_from_file_location("rollpack_law", os.path.join(LAW_DIR, "rollpack_law.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules["rollpack_law"] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules["rollpack_law"]
        raise
    return module


law = _load_law()

WALL_AXES = {"bottom": 1, "left": 0, "right": 0, "top": 1}
#: the sign of each wall's outward normal (the side away from the disks) along its axis
WALL_OUTWARD = {"bottom": -1, "left": -1, "right": 1, "top": 1}
#: a disk that never moves: every degree of freedom blocked (free disks: "zXY", the plane's)
ALL_BLOCKED, FREE = "xyzXYZ", "zXY"

#: the engine whose wall servos are running (PyRunner commands are strings)
SERVO = None


class YadeEngine:
    name = "yade"
    checkpoint_suffix = ".yade.gz"

    def __init__(self, model, dynamics, verlet_dist: float = -0.5, rolling_mode: str = "exact",
                 sorted_loop: bool = False, _loading: bool = False):
        self.yade = law.import_yade()
        import yade.config
        from yade import Omega
        self.version = str(yade.config.version)
        self.O = Omega()
        if not _loading:
            self.O.reset()
        self.model, self.dynamics = model, dynamics
        self.law = law.DiskLaw(model, mode=rolling_mode, O=self.O)
        self.verlet_dist, self.sorted_loop = verlet_dist, bool(sorted_loop)
        self.walls: dict[str, int] = {}
        self.disk_ids: np.ndarray = np.empty(0, dtype=int)

    # -- building ---------------------------------------------------------------

    def add_disks(self, x, y, r) -> None:
        ids = [self.law.add_disk(float(a), float(b), float(c)) for a, b, c in zip(x, y, r)]
        self.disk_ids = np.asarray(ids)

    def add_wall(self, name: str, position: float) -> None:
        if name in self.walls:
            raise ValueError(f"there is a {name} wall already")
        self.walls[name] = self.law.add_wall(position, WALL_AXES[name])
        self._tag_walls()

    def _tag_walls(self) -> None:
        self.O.tags["rollpack_walls"] = ",".join(f"{k}:{v}" for k, v in self.walls.items())

    def start(self) -> None:
        """Build the engine list; called once, after the bodies exist."""
        d = self.dynamics
        self.O.engines = self.law.engines(gravity=(0.0, -d.gravity, 0.0), damping=d.damping,
                                          verlet_dist=self.verlet_dist, sorted_loop=self.sorted_loop)
        self.O.dt = d.dt
        self.newton.dampGravity = bool(d.damp_gravity)
        self.O.tags["rollpack_law"] = json.dumps(self.model.record(), sort_keys=True)

    # -- walls, gravity, blocked disks (the seam's controls, rollpack.engines) --------

    def _servos(self) -> dict:
        """wall name -> [force N, speed m/s, period], from O.tags (so the scene carries them)."""
        return json.loads(self.O.tags["rollpack_servos"]) if "rollpack_servos" in self.O.tags.keys() else {}

    @staticmethod
    def _servo_label(wall: str) -> str:
        return f"{wall}Servo"

    def start_servo(self, wall: str, force: float, speed: float, period: int = 10) -> None:
        global SERVO
        if wall not in self.walls:
            raise KeyError(f"no {wall} wall")
        self._drop_servo(wall)
        servos = self._servos()
        servos[wall] = [float(force), float(speed), int(period)]
        self.O.tags["rollpack_servos"] = json.dumps(servos)
        SERVO = self
        self.O.engines = self.O.engines + [self.yade.PyRunner(
            command=f"__import__('rollpack.engines.yade').engines.yade.SERVO.servo_step({wall!r})",
            iterPeriod=int(period), initRun=True, label=self._servo_label(wall))]

    def start_top_servo(self, force: float, speed: float, period: int = 10) -> None:
        self.start_servo("top", force, speed, period)

    def servo_step(self, wall: str = "top") -> None:
        force, speed, _ = self._servos()[wall]
        wid, axis, out = self.walls[wall], WALL_AXES[wall], WALL_OUTWARD[wall]
        comp = float(self.O.forces.f(wid)[axis])
        f = comp if out > 0 else -comp  # how hard the disks push the wall outward
        err = max(-1.0, min(1.0, (f - force) / force))
        v_out = speed * err
        v = v_out if out > 0 else -v_out
        self.O.bodies[wid].state.vel = (v, 0.0, 0.0) if axis == 0 else (0.0, v, 0.0)

    def _drop_servo(self, wall: str) -> None:
        servos = self._servos()
        if wall in servos:
            del servos[wall]
            self.O.tags["rollpack_servos"] = json.dumps(servos)
            label = self._servo_label(wall)
            self.O.engines = [e for e in self.O.engines if getattr(e, "label", "") != label]

    def stop_servo(self, wall: str) -> None:
        self._drop_servo(wall)
        self.O.bodies[self.walls[wall]].state.vel = (0.0, 0.0, 0.0)

    def set_wall_velocity(self, wall: str, velocity: float) -> None:
        self._drop_servo(wall)
        v = float(velocity)
        self.O.bodies[self.walls[wall]].state.vel = (v, 0.0, 0.0) if WALL_AXES[wall] == 0 else (0.0, v, 0.0)

    def move_wall(self, wall: str, position: float) -> None:
        s = self.O.bodies[self.walls[wall]].state
        pos = [float(s.pos[0]), float(s.pos[1]), float(s.pos[2])]
        pos[WALL_AXES[wall]] = float(position)
        s.pos = tuple(pos)
        # a jump, which the collider's motion-based schedule does not see: refresh the bounds
        # now, and make the next step's collider run (it runs when the fastest body has
        # swept its bound, which NewtonIntegrator.maxVelocitySq >= 1 says; Newton resets it
        # in that step)
        self.collider.boundDispatcher()
        self.newton.maxVelocitySq = 1.0

    def remove_wall(self, wall: str) -> None:
        self._drop_servo(wall)
        wid = self.walls.pop(wall)
        self.O.bodies.erase(wid)  # and every interaction with it
        self.law.wall_ids.discard(wid)
        self._tag_walls()

    def set_blocked(self, ids, blocked: bool = True) -> None:
        for i in np.atleast_1d(np.asarray(ids, dtype=int)).tolist():
            s = self.O.bodies[int(self.disk_ids[i])].state
            s.blockedDOFs = ALL_BLOCKED if blocked else FREE
            if blocked:
                s.vel = (0.0, 0.0, 0.0)
                s.angVel = (0.0, 0.0, 0.0)

    def set_gravity(self, gravity: float, gravity_x: float = 0.0) -> None:
        self.newton.gravity = (float(gravity_x), -float(gravity), 0.0)

    @property
    def collider(self):
        return next(e for e in self.O.engines if isinstance(e, self.yade.InsertionSortCollider))

    def set_damp_gravity(self, on: bool) -> None:
        self.newton.dampGravity = bool(on)

    @property
    def newton(self):
        return next(e for e in self.O.engines if isinstance(e, self.yade.NewtonIntegrator))

    # -- for law tests: direct access to one disk --------------------------------

    def set_disk(self, i: int, x=None, y=None, angle=None, vx=None, vy=None, omega=None) -> None:
        from yade.minieigenHP import Quaternion, Vector3
        s = self.O.bodies[int(self.disk_ids[i])].state
        if x is not None or y is not None:
            s.pos = (float(s.pos[0] if x is None else x), float(s.pos[1] if y is None else y), 0.0)
        if vx is not None or vy is not None:
            s.vel = (float(s.vel[0] if vx is None else vx), float(s.vel[1] if vy is None else vy), 0.0)
        if omega is not None:
            s.angVel = (0.0, 0.0, float(omega))
        if angle is not None:
            s.ori = Quaternion(Vector3(0, 0, 1), float(angle))

    def fix_disk(self, i: int, translation: bool = True, rotation: bool = True) -> None:
        self.O.bodies[int(self.disk_ids[i])].state.blockedDOFs = \
            ("xy" if translation else "") + "zXY" + ("Z" if rotation else "")

    def elastic_energy(self) -> float:
        """Elastic energy [J] in the contacts' springs (normal, tangential, rolling)."""
        e = 0.0
        for i in self.O.interactions:
            g, p = i.geom, i.phys
            e += 0.5 * float(p.kn) * float(g.penetrationDepth) ** 2 + 0.5 * float(p.shearForce.squaredNorm()) / float(p.ks)
            if hasattr(p, "kr"):
                e += 0.5 * float(p.kr) * float(g.bending[2]) ** 2
        return e

    # -- running ----------------------------------------------------------------

    def run(self, steps: int) -> None:
        if steps <= 100:
            # O.run starts and joins YADE's worker thread, tens of ms each time; O.step does not
            for _ in range(int(steps)):
                self.O.step()
        else:
            self.O.run(int(steps), True)

    @property
    def iter(self) -> int:
        return int(self.O.iter)

    @property
    def time(self) -> float:
        return float(self.O.time)

    def timings(self) -> dict:
        return {"kr_pass": self.law.pass_seconds}

    # -- reading ----------------------------------------------------------------

    def snapshot(self, contacts: bool = True) -> Snapshot:
        O = self.O
        rows, blocked = [], []
        for bid in self.disk_ids.tolist():
            s = O.bodies[bid].state
            dofs = s.blockedDOFs
            blocked.append("x" in dofs and "y" in dofs and "Z" in dofs)
            p, v, q = s.pos, s.vel, s.ori
            f, t = O.forces.f(bid), O.forces.t(bid)
            rows.append((bid, float(p[0]), float(p[1]), self.law.radius[bid], float(s.mass), float(s.inertia[2]),
                         float(q[3]), float(q[2]), float(v[0]), float(v[1]), float(s.angVel[2]),
                         float(f[0]), float(f[1]), float(t[2])))
        a = np.array(rows, dtype=float).reshape(-1, 14)
        bodies = dict(id=a[:, 0].astype(int), x=a[:, 1], y=a[:, 2], radius=a[:, 3], mass=a[:, 4], inertia=a[:, 5],
                      angle=angle_from_quaternion(a[:, 6], a[:, 7]), vx=a[:, 8], vy=a[:, 9], omega=a[:, 10],
                      fx=a[:, 11], fy=a[:, 12], torque=a[:, 13], blocked=np.array(blocked, dtype=bool))
        walls = {}
        for name, wid in self.walls.items():
            f, st, ax = O.forces.f(wid), O.bodies[wid].state, WALL_AXES[name]
            walls[name] = dict(position=float(st.pos[ax]), velocity=float(st.vel[ax]), fx=float(f[0]),
                               fy=float(f[1]))
        cols = None
        if contacts:
            wall_ids = self.law.wall_ids
            c = []
            for i in O.interactions:
                g, ph = i.geom, i.phys
                n, cp, nf, sf = g.normal, g.contactPoint, ph.normalForce, ph.shearForce
                is_wall = i.id1 in wall_ids or i.id2 in wall_ids
                c.append((i.id1, i.id2, is_wall, float(cp[0]), float(cp[1]), float(n[0]), float(n[1]),
                          float(g.penetrationDepth), float(nf[0]), float(nf[1]), float(sf[0]), float(sf[1]),
                          0.0 if is_wall else float(g.bending[2]), 0.0 if is_wall else float(ph.moment_bending[2]),
                          0.0 if is_wall else float(ph.kr)))
            c = list(zip(*c)) if c else [[] for _ in range(15)]
            cols = contact_columns(c[0], c[1], c[2], {v: k for k, v in self.walls.items()}, c[3], c[4], c[5], c[6],
                                   c[7], (c[8], c[9]), (c[10], c[11]), c[12], c[13], c[14])
        return Snapshot(self.iter, self.time, bodies, walls, cols, -float(self.newton.gravity[1]),
                        float(self.newton.gravity[0]))

    # -- saving -----------------------------------------------------------------

    def save(self, path: str) -> None:
        """Save the whole scene to `path` atomically (temporary file, then rename)."""
        tmp = path + ".tmp" + os.path.splitext(path)[1]
        self.O.save(tmp)
        maybe_die("scene")
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str, model, dynamics, verlet_dist=-0.5, rolling_mode="exact",
             sorted_loop=False) -> "YadeEngine":
        eng = cls(model, dynamics, verlet_dist, rolling_mode, sorted_loop, _loading=True)
        eng.O.load(path)
        check_record("law", json.loads(eng.O.tags["rollpack_law"]), model.record(), path)
        check_record("dynamics", dict(dt=float(eng.O.dt)), dict(dt=dynamics.dt), path)
        eng.law.rebind()
        tag = eng.O.tags["rollpack_walls"]  # empty once every wall is removed
        eng.walls = {k: int(v) for k, v in (kv.split(":") for kv in tag.split(",") if kv)}
        eng.disk_ids = np.asarray(sorted(eng.law.radius))
        tags = eng.O.tags.keys()
        if "rollpack_servo" in tags and "rollpack_servos" not in tags:
            # a scene from when only the top wall had a servo (its PyRunner calls servo_step())
            force, speed, period = eng.O.tags["rollpack_servo"].split(",")
            eng.O.tags["rollpack_servos"] = json.dumps({"top": [float(force), float(speed), int(period)]})
        if eng._servos():
            global SERVO
            SERVO = eng
        return eng
