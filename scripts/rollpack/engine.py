"""The narrow seam between the protocol and YADE.

The protocol only calls what is here: add disks and walls, run steps, read the
particles, contacts and wall forces, load the top wall, switch how damping
treats gravity, save and load. Another engine could stand behind the same
methods. SI units; walls are named bottom, left, right, top.
"""
from __future__ import annotations

import math
import os

import numpy as np

import rollpack_law as law

from .faults import maybe_die

WALL_AXES = {"bottom": 1, "left": 0, "right": 0, "top": 1}

#: the engine whose top-wall servo is running (PyRunner commands are strings)
SERVO = None


class YadeEngine:
    """A 2-D disk assembly in YADE with the study's contact law."""

    def __init__(self, model: "law.ContactModel", dt: float, gravity: float, damping: float,
                 rolling_mode: str = "exact", verlet_dist: float = -0.5, _loading=False):
        self.yade = law.import_yade()
        from yade import Omega
        self.O = Omega()
        if not _loading:
            self.O.reset()
        self.law = law.DiskLaw(model, mode=rolling_mode, O=self.O)
        self.dt, self.gravity, self.damping, self.verlet_dist = dt, gravity, damping, verlet_dist
        self.walls: dict[str, int] = {}
        self.disk_ids: np.ndarray = np.empty(0, dtype=int)

    # -- building ---------------------------------------------------------------

    def add_disks(self, x, y, r) -> None:
        ids = [self.law.add_disk(float(a), float(b), float(c)) for a, b, c in zip(x, y, r)]
        self.disk_ids = np.asarray(ids)

    def add_wall(self, name: str, position: float) -> None:
        self.walls[name] = self.law.add_wall(position, WALL_AXES[name])
        self._tag_walls()

    def start(self) -> None:
        """Build the engine list; called once, after the bodies exist."""
        self.O.engines = self.law.engines(gravity=(0.0, -self.gravity, 0.0), damping=self.damping,
                                          verlet_dist=self.verlet_dist)
        self.O.dt = self.dt

    def _tag_walls(self):
        self.O.tags["rollpack_walls"] = ",".join(f"{k}:{v}" for k, v in self.walls.items())

    # -- top wall ---------------------------------------------------------------

    def start_top_servo(self, force: float, speed: float, period: int = 10) -> None:
        """Hold the top wall's load at `force` [N]: every `period` steps the wall
        (kinematic: no mass, no gravity, no damping) gets the velocity
        speed*clip((F - force)/force, -1, 1) [m/s], F the force the particles push it
        up with; the loop's time constant force/(k*speed) (k the packing's stiffness)
        is hundreds of steps, so it holds F on target without ringing."""
        global SERVO
        self.O.tags["rollpack_servo"] = f"{force!r},{speed!r},{int(period)}"
        SERVO = self
        self.O.engines = self.O.engines + [self.yade.PyRunner(
            command="__import__('rollpack.engine').engine.SERVO.servo_step()", iterPeriod=int(period),
            initRun=True, label="topServo")]

    def servo_step(self) -> None:
        force, speed, _ = (float(v) for v in self.O.tags["rollpack_servo"].split(","))
        wid = self.walls["top"]
        f = float(self.O.forces.f(wid)[1])  # particles push the top wall up: f > 0
        err = max(-1.0, min(1.0, (f - force) / force))
        self.O.bodies[wid].state.vel = (0.0, speed * err, 0.0)

    def set_damp_gravity(self, on: bool) -> None:
        """True: local damping acts on the whole force, so rest means true static
        equilibrium; False: the study's damping, which spares gravity."""
        self.newton.dampGravity = bool(on)

    @property
    def newton(self):
        return next(e for e in self.O.engines if isinstance(e, self.yade.NewtonIntegrator))

    # -- running ----------------------------------------------------------------

    def run(self, steps: int) -> None:
        self.O.run(int(steps), True)

    @property
    def iter(self) -> int:
        return int(self.O.iter)

    @property
    def time(self) -> float:
        return float(self.O.time)

    # -- reading ----------------------------------------------------------------

    def particles(self) -> dict:
        """id, x, y, radius, mass, angle (orientation about z, rad, in (-pi, pi]), vx, vy, omega."""
        cols = {k: [] for k in ("id", "x", "y", "radius", "mass", "angle", "vx", "vy", "omega")}
        for bid in self.disk_ids.tolist():
            s = self.O.bodies[bid].state
            p, v, q = s.pos, s.vel, s.ori
            cols["id"].append(bid)
            cols["x"].append(float(p[0]))
            cols["y"].append(float(p[1]))
            cols["radius"].append(self.law.radius[bid])
            cols["mass"].append(float(s.mass))
            # for a rotation about z the quaternion is (0, 0, sin(a/2), cos(a/2))
            a = 2.0 * math.atan2(float(q[2]), float(q[3]))
            cols["angle"].append(math.remainder(a, 2 * math.pi))
            cols["vx"].append(float(v[0]))
            cols["vy"].append(float(v[1]))
            cols["omega"].append(float(s.angVel[2]))
        return {k: np.asarray(v) for k, v in cols.items()}

    def positions(self):
        """x, y, radius arrays [m] (cheap: for history samples)."""
        xs, ys = [], []
        for bid in self.disk_ids.tolist():
            p = self.O.bodies[bid].state.pos
            xs.append(float(p[0]))
            ys.append(float(p[1]))
        r = np.fromiter((self.law.radius[b] for b in self.disk_ids.tolist()), float, len(self.disk_ids))
        return np.asarray(xs), np.asarray(ys), r

    def contacts(self) -> list[dict]:
        """Every real contact, read from YADE's interaction state (see DiskLaw.contacts);
        wall contacts carry the wall's name."""
        names = {v: k for k, v in self.walls.items()}
        rows = self.law.contacts()
        for c in rows:
            c["wall"] = names.get(c["id1"], names.get(c["id2"], ""))
        return rows

    def n_particle_contacts(self) -> int:
        """Number of real particle-particle contacts."""
        n_wall = sum(len(self.O.interactions.withBody(w)) for w in self.walls.values())
        return int(self.O.interactions.countReal()) - n_wall

    def wall_forces(self) -> dict:
        """Force [N] that the particles exert on each wall, as name -> (fx, fy)."""
        out = {}
        for name, wid in self.walls.items():
            f = self.O.forces.f(wid)
            out[name] = (float(f[0]), float(f[1]))
        return out

    def wall_positions(self) -> dict:
        return {name: float(self.O.bodies[wid].state.pos[WALL_AXES[name]]) for name, wid in self.walls.items()}

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy of the disks [J]."""
        return float(self.yade.utils.kineticEnergy())

    def motion_energy(self) -> float:
        """Kinetic energy [J] that says whether the packing still moves: translation
        of every dynamic body plus rotation of the disks that touch another disk.
        A disk with no particle contact spins freely (no torque, so local damping
        never stops it); its spin says nothing about the packing and is left out."""
        touching = set()
        walls = set(self.walls.values())
        for i in self.O.interactions:
            if i.id1 not in walls and i.id2 not in walls:
                touching.add(i.id1)
                touching.add(i.id2)
        e = 0.0
        for b in self.O.bodies:
            if not b.dynamic:
                continue
            s = b.state
            e += 0.5 * float(s.mass) * float(s.vel.squaredNorm())
            if b.id in touching:
                e += 0.5 * float(s.inertia[2]) * float(s.angVel[2]) ** 2
        return e

    def unbalanced_force(self) -> float:
        return float(self.yade.utils.unbalancedForce())

    # -- saving -----------------------------------------------------------------

    def save(self, path: str) -> None:
        """Save the whole scene to `path` atomically (temporary file, then rename)."""
        tmp = path + ".tmp" + os.path.splitext(path)[1]
        self.O.save(tmp)
        maybe_die("scene")
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str, model: "law.ContactModel", dt, gravity, damping, rolling_mode="exact",
             verlet_dist=-0.5) -> "YadeEngine":
        eng = cls(model, dt, gravity, damping, rolling_mode, verlet_dist, _loading=True)
        eng.O.load(path)
        eng.law.rebind()
        eng.walls = {k: int(v) for k, v in (kv.split(":") for kv in eng.O.tags["rollpack_walls"].split(","))}
        eng.disk_ids = np.asarray(sorted(eng.law.radius))
        if "rollpack_servo" in eng.O.tags.keys():
            global SERVO
            SERVO = eng
        return eng
