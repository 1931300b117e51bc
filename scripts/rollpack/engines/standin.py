"""A pure-Python stand-in engine: for testing the protocol only, never for results.

It is not a physics engine. It offers exactly the engine seam (rollpack.engines) as a
cheap, deterministic caricature in which every phase of the protocol reaches its steady
criterion within a few tens of milliseconds of simulated time, and ``run(steps)`` costs
the same whatever `steps` is:

* ``add_disks`` (and ``start``, once the side walls are known) computes a target
  packing on the floor y = 0: disks taken lowest first are laid in rows from the left
  wall x = 0, each overlapping its row neighbour by ``EPS`` of the radii sum, and
  dropped straight down onto the floor or the disks already laid (overlap ``EPS``
  again), so particle and wall contacts exist;
* ``run(steps)`` moves every disk exponentially toward its target with time constant
  ``TAU`` (closed form), velocities dx/dt and net forces m*d2x/dt2 consistent with
  that motion, no rotation;
* contacts are the overlapping pairs (numpy, from the positions): fn = kn*overlap,
  ft = 0, theta_r = 0, kr = model.kr(r1, r2); wall contacts likewise, no kr;
* once a wall's servo runs, its force relaxes toward the servo's force and the wall
  toward the packing's extreme on its side, moved in by force/kn; a wall without servo
  reports the caricature's force: the bottom wall carries the weight of the disks plus
  the top wall's force, the side walls ``K0``*sigma*height with
  sigma = (top force + weight/2)/width;
* a wall at a fixed velocity moves by velocity*time; a moved wall jumps; a removed wall
  is gone (the caricature's disks do not fall out past it: they go to their targets);
* blocked disks stay where they are (their target is their position) and report no
  velocity or force; gravity only scales the forces reported.

Everything is O(n**2): meant for tens to hundreds of disks. Checkpoints are
``.standin.json`` files holding the whole state (floats round-trip exactly) and the
law's and dynamics' (dt, gravity, damping) records, which loading checks.
"""
from __future__ import annotations

import json
import math

import numpy as np

from ..export import atomic_write_bytes
from ..model import CheckpointMismatch, check_record
from ..snapshot import Snapshot, contact_columns

TAU = 3e-3  #: relaxation time [s] of every motion
EPS = 1e-3  #: target overlap as a fraction of the radii sum (or of the radius, at walls)
K0 = 0.5  #: side-wall stress over vertical stress
WALL_NORMALS = {"bottom": (0.0, 1.0), "left": (1.0, 0.0), "right": (-1.0, 0.0), "top": (0.0, -1.0)}
WALL_AXES = {"bottom": 1, "left": 0, "right": 0, "top": 1}
#: the sign of each wall's outward normal (the side away from the disks) along its axis
WALL_OUTWARD = {"bottom": -1, "left": -1, "right": 1, "top": 1}


class StandInEngine:
    name = "standin"
    version = "standin/1"
    checkpoint_suffix = ".standin.json"

    def __init__(self, model, dynamics):
        self.model, self.dynamics = model, dynamics
        self.damp_gravity = dynamics.damp_gravity
        self.gravity = dynamics.gravity  #: [m/s^2], along -y
        self.gravity_x = 0.0  #: [m/s^2], along +x (a tilted box)
        self.walls: dict[str, int] = {}  #: name -> body id (after the disks)
        self.wall_pos: dict[str, float] = {}
        self.wall_vel: dict[str, float] = {}  #: name -> fixed velocity [m/s] along its axis
        self.servos: dict[str, dict] = {}  #: name -> dict(force [N], speed [m/s], period, current [N])
        self._next_wall = 0  #: walls added so far (ids never reused)
        self._iter, self._time = 0, 0.0
        self.x = self.y = self.r = self.tx = self.ty = np.zeros(0)
        self.blocked = np.zeros(0, dtype=bool)

    @property
    def top_force(self) -> float:
        """The force [N] on the top wall: its servo's, or zero."""
        return self.servos["top"]["current"] if "top" in self.servos else 0.0

    # -- building ---------------------------------------------------------------

    def add_disks(self, x, y, r) -> None:
        self.x, self.y, self.r = (np.array(a, dtype=float) for a in (x, y, r))
        self.blocked = np.zeros(len(self.r), dtype=bool)
        self._lay(float(np.max(self.x + self.r)))

    def add_wall(self, name: str, position: float) -> None:
        if name in self.walls:
            raise ValueError(f"there is a {name} wall already")
        self.walls[name] = len(self.r) + self._next_wall
        self._next_wall += 1
        self.wall_pos[name] = float(position)

    def start(self) -> None:
        if "right" in self.wall_pos:  # lay the target again between the actual side walls
            self._lay(self.wall_pos["right"])

    def _lay(self, width: float) -> None:
        """The target packing: rows from x = 0 up to `width`, each disk dropped onto the pile."""
        self.tx, self.ty = np.zeros(len(self.r)), np.zeros(len(self.r))
        laid: list[int] = []
        cursor = None  # x of the last disk of the current row
        for j in np.argsort(self.y, kind="stable"):
            rj = self.r[j]
            if cursor is None:
                xj = rj * (1 - EPS)
            else:
                xj = cursor + (self.r[laid[-1]] + rj) * (1 - EPS)
                if xj + rj > width:
                    xj = rj * (1 - EPS)
            yj = rj * (1 - EPS)
            for i in laid:
                s = (self.r[i] + rj) * (1 - EPS)
                dx = xj - self.tx[i]
                if abs(dx) < s:
                    yj = max(yj, self.ty[i] + math.sqrt(s * s - dx * dx))
            self.tx[j], self.ty[j] = xj, yj
            cursor = xj
            laid.append(j)
        # a blocked disk's target is where it is
        self.tx[self.blocked], self.ty[self.blocked] = self.x[self.blocked], self.y[self.blocked]

    # -- walls, gravity, blocked disks (the seam's controls, rollpack.engines) --------

    def start_servo(self, wall: str, force: float, speed: float, period: int = 10) -> None:
        if wall not in self.walls:
            raise KeyError(f"no {wall} wall")
        self.wall_vel.pop(wall, None)
        current = self.servos[wall]["current"] if wall in self.servos else 0.0
        self.servos[wall] = dict(force=float(force), speed=float(speed), period=int(period), current=current)

    def start_top_servo(self, force: float, speed: float, period: int = 10) -> None:
        self.start_servo("top", force, speed, period)

    def stop_servo(self, wall: str) -> None:
        self.servos.pop(wall, None)
        self.wall_vel.pop(wall, None)

    def set_wall_velocity(self, wall: str, velocity: float) -> None:
        self.servos.pop(wall, None)
        self.wall_vel[wall] = float(velocity)

    def move_wall(self, wall: str, position: float) -> None:
        self.wall_pos[wall] = float(position)

    def remove_wall(self, wall: str) -> None:
        for d in (self.walls, self.wall_pos, self.wall_vel, self.servos):
            d.pop(wall, None)

    def set_blocked(self, ids, blocked: bool = True) -> None:
        ids = np.atleast_1d(np.asarray(ids, dtype=int))
        self.blocked[ids] = bool(blocked)
        if blocked:
            self.tx[ids], self.ty[ids] = self.x[ids], self.y[ids]
        else:
            self._lay(self.wall_pos.get("right", float(np.max(self.x + self.r))))

    def set_gravity(self, gravity: float, gravity_x: float = 0.0) -> None:
        self.gravity, self.gravity_x = float(gravity), float(gravity_x)

    def set_damp_gravity(self, on: bool) -> None:
        self.damp_gravity = bool(on)

    def _wall_velocity(self, wall: str) -> float:
        """[m/s] along the wall's axis: its fixed velocity, or its servo's relaxation rate."""
        if wall in self.servos:
            return (self._servo_goal(wall, self.servos[wall]["force"]) - self.wall_pos[wall]) / TAU
        return self.wall_vel.get(wall, 0.0)

    def _servo_goal(self, wall: str, force: float) -> float:
        """Where the servo's wall settles: the packing's extreme on its side, moved in by force/kn."""
        kn = self.model.normal.kn
        if wall == "top":
            return float(np.max(self.ty + self.r)) - force / kn
        if wall == "bottom":
            return float(np.min(self.ty - self.r)) + force / kn
        if wall == "left":
            return float(np.min(self.tx - self.r)) + force / kn
        return float(np.max(self.tx + self.r)) - force / kn

    # -- running ----------------------------------------------------------------

    def run(self, steps: int) -> None:
        dt = int(steps) * self.dynamics.dt
        decay = math.exp(-dt / TAU)
        self.x = self.tx + (self.x - self.tx) * decay
        self.y = self.ty + (self.y - self.ty) * decay
        for wall, sv in self.servos.items():
            f = sv["force"]
            sv["current"] = f + (sv["current"] - f) * decay
            goal = self._servo_goal(wall, f)
            self.wall_pos[wall] = goal + (self.wall_pos[wall] - goal) * decay
        for wall, v in self.wall_vel.items():
            self.wall_pos[wall] = self.wall_pos[wall] + v * dt
        self._iter += int(steps)
        self._time += dt

    @property
    def iter(self) -> int:
        return self._iter

    @property
    def time(self) -> float:
        return self._time

    def timings(self) -> dict:
        return {}

    # -- reading ----------------------------------------------------------------

    def _wall_forces(self, mass) -> dict:
        weight = float(np.sum(mass[~self.blocked])) * self.gravity
        top = self.wall_pos.get("top", float(np.max(self.y + self.r)))
        height = top - self.wall_pos.get("bottom", 0.0)
        width = self.wall_pos.get("right", 1.0) - self.wall_pos.get("left", 0.0)
        side = K0 * (self.top_force + 0.5 * weight) / width * height
        f = dict(bottom=(0.0, -(weight + self.top_force)), left=(-side, 0.0), right=(side, 0.0),
                 top=(0.0, self.top_force))
        for wall, sv in self.servos.items():
            if wall != "top":  # the top wall's is in f already
                along = sv["current"] if WALL_OUTWARD[wall] > 0 else -sv["current"]
                f[wall] = (along, 0.0) if WALL_AXES[wall] == 0 else (0.0, along)
        return {k: f[k] for k in self.walls}

    def _contacts(self) -> dict:
        """Every overlapping disk pair (id1 < id2) and disk-wall pair (id1 the wall, n into the disk)."""
        x, y, r = self.x, self.y, self.r
        i, j = np.triu_indices(len(r), 1)
        dist = np.hypot(x[j] - x[i], y[j] - y[i])
        k = r[i] + r[j] - dist > 0
        i, j, dist = i[k], j[k], dist[k]
        parts = [(i, j, (x[j] - x[i]) / dist, (y[j] - y[i]) / dist, r[i] + r[j] - dist,
                  np.array([self.model.kr(r[a], r[b]) for a, b in zip(i, j)], dtype=float))]
        for name, wid in self.walls.items():
            wnx, wny = WALL_NORMALS[name]
            p = self.wall_pos[name]
            d = np.nonzero(r - ((x - p) * wnx + (y - p) * wny) > 0)[0]
            ov = r[d] - ((x[d] - p) * wnx + (y[d] - p) * wny)
            parts.append((np.full(len(d), wid), d, np.full(len(d), wnx), np.full(len(d), wny), ov, np.zeros(len(d))))
        id1, id2, nx, ny, ov, kr = (np.concatenate([part[c] for part in parts]) for c in range(6))
        # body 2 is always a disk; the contact point lies midway through the overlap
        cx, cy = x[id2] - nx * (r[id2] - 0.5 * ov), y[id2] - ny * (r[id2] - 0.5 * ov)
        fn, zero = self.model.normal.kn * ov, np.zeros(len(ov))
        return contact_columns(id1, id2, id1 >= len(r), {v: k for k, v in self.walls.items()}, cx, cy, nx, ny,
                               ov, (fn * nx, fn * ny), (zero, zero), zero, zero, kr)

    def snapshot(self, contacts: bool = True) -> Snapshot:
        r = self.r
        mass = self.model.areal_density * np.pi * r * r
        rate = -1.0 / TAU
        bodies = dict(id=np.arange(len(r)), x=self.x.copy(), y=self.y.copy(), radius=r.copy(), mass=mass,
                      inertia=0.5 * mass * r * r, angle=np.zeros(len(r)),
                      vx=rate * (self.x - self.tx), vy=rate * (self.y - self.ty), omega=np.zeros(len(r)),
                      fx=mass * rate * rate * (self.x - self.tx),
                      fy=mass * rate * rate * (self.y - self.ty) + mass * self.gravity,
                      torque=np.zeros(len(r)), blocked=self.blocked.copy())
        if self.blocked.any():  # held in place: no motion, no force to report
            for k in ("fx", "fy"):
                bodies[k] = np.where(self.blocked, 0.0, bodies[k])
        forces = self._wall_forces(mass)
        walls = {k: dict(position=self.wall_pos[k], velocity=self._wall_velocity(k), fx=forces[k][0],
                         fy=forces[k][1]) for k in self.walls}
        return Snapshot(self._iter, self._time, bodies, walls, self._contacts() if contacts else None,
                        self.gravity, self.gravity_x)

    # -- saving -----------------------------------------------------------------

    @staticmethod
    def _dynamics_record(dynamics) -> dict:
        return {k: v for k, v in dynamics.record().items() if k != "damp_gravity"}

    def save(self, path: str) -> None:
        state = dict(engine=self.name, version=self.version, law=self.model.record(),
                     dynamics=self._dynamics_record(self.dynamics), iter=self._iter, time=self._time,
                     damp_gravity=self.damp_gravity, gravity=self.gravity, gravity_x=self.gravity_x, walls=self.walls,
                     wall_pos=self.wall_pos, wall_vel=self.wall_vel, servos=self.servos, next_wall=self._next_wall,
                     blocked=self.blocked.tolist(),
                     **{k: getattr(self, k).tolist() for k in ("x", "y", "r", "tx", "ty")})
        atomic_write_bytes(path, json.dumps(state, sort_keys=True).encode(), fault_point="scene")

    @classmethod
    def load(cls, path: str, model, dynamics) -> "StandInEngine":
        try:
            with open(path) as f:
                st = json.load(f)
        except (OSError, ValueError) as e:
            raise CheckpointMismatch(f"{path} is not a standin checkpoint: {e}") from None
        if not isinstance(st, dict) or st.get("engine") != cls.name:
            got = st.get("engine") if isinstance(st, dict) else None
            raise CheckpointMismatch(f"checkpoint {path} was written by engine {got!r}, not standin")
        check_record("law", st["law"], model.record(), path)
        check_record("dynamics", st["dynamics"], cls._dynamics_record(dynamics), path)
        eng = cls(model, dynamics)
        for k in ("x", "y", "r", "tx", "ty"):
            setattr(eng, k, np.array(st[k], dtype=float))
        eng._iter, eng._time, eng.damp_gravity = int(st["iter"]), float(st["time"]), bool(st["damp_gravity"])
        eng.walls = {k: int(v) for k, v in st["walls"].items()}
        eng.wall_pos = {k: float(v) for k, v in st["wall_pos"].items()}
        if "servos" in st:
            eng.servos = st["servos"]
        elif st.get("servo") is not None:  # a checkpoint from when only the top wall had a servo
            eng.servos = {"top": dict(st["servo"], current=float(st["top_force"]))}
        eng.wall_vel = {k: float(v) for k, v in st.get("wall_vel", {}).items()}
        eng.gravity = float(st.get("gravity", dynamics.gravity))
        eng.gravity_x = float(st.get("gravity_x", 0.0))
        eng._next_wall = int(st.get("next_wall", len(eng.walls)))
        eng.blocked = np.array(st.get("blocked", [False] * len(eng.r)), dtype=bool)
        return eng
