"""rollpack's native engine (native/, C++17 through pybind11) behind the engine seam.

It does the arithmetic of YADE 2023.02a's step for this setup (docs/manual/engines/yade-step.md),
sums each body's forces in (min id, max id) order, and so matches YADE run with
``loopOnSortedInteractions=True`` bit for bit (tests/test_engines_agree.py); a fixed thread
count gives the same result whatever it is. Options: ``neighbour_skin`` [m] of the Verlet
list (negative: that fraction of the smallest radius), ``threads`` (OpenMP threads),
``native_rotation``: ``quaternion`` (YADE's arithmetic for orientations and theta_r, bit for
bit) or ``angle`` (the same leapfrog on the angle itself, theta += omega*dt, and theta_r as a
difference of angles: the same discretisation with other roundoff, cheaper).
Checkpoints are ``.native.npz`` files: every body (blocked or not), wall (removed ones
too, so ids stay put) and contact history, the servos, gravity, and the law's and the
dynamics' records, which loading checks.
"""
from __future__ import annotations

import importlib.machinery
import importlib.util
import io
import json
import os
import sys

import numpy as np

from ..export import atomic_write_bytes
from ..model import CheckpointMismatch, check_record
from ..snapshot import Snapshot, angle_from_quaternion, contact_columns
from .unavailable import EngineUnavailable

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
BUILD = os.path.join(ROOT, "native", "build")
WALL_AXES = {"bottom": 1, "left": 0, "right": 0, "top": 1}
#: the sign of each wall's outward normal (the side away from the disks) along its axis
WALL_OUTWARD = {"bottom": -1, "left": -1, "right": 1, "top": 1}
#: the native engine's blocked-degrees-of-freedom bits of a disk that never moves (x, y, rotation)
ALL_BLOCKED = 7


def module():
    """The compiled module, or EngineUnavailable saying how to build it.

    It is loaded from its file in BUILD, not looked up on the import path: the build used is
    always this checkout's (a tool comparing builds sets BUILD before the first call), and
    nothing needs native/build/ on the path. Loaded once per process, as an import would be."""
    if "rollpack_native" in sys.modules:
        return sys.modules["rollpack_native"]
    built = [p for p in (os.path.join(BUILD, "rollpack_native" + s) for s in importlib.machinery.EXTENSION_SUFFIXES)
             if os.path.exists(p)]
    try:
        if not built:
            raise ImportError(f"no build in {BUILD}")
        spec = importlib.util.spec_from_file_location("rollpack_native", built[0])
        rn = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(rn)
    except ImportError as e:
        raise EngineUnavailable(f"the native engine is not built ({e}); run `make setup` "
                                f"(or use engine=yade)") from None
    sys.modules["rollpack_native"] = rn
    return rn


def read_checkpoint(path: str) -> tuple[dict, dict]:
    """(meta, state) of a native checkpoint: meta the records (engine, law, dynamics, skin,
    rotation, walls), state the engine's arrays as set_state takes them."""
    try:
        z = np.load(path, allow_pickle=False)
        meta = json.loads(bytes(z["meta"]).decode())
    except (OSError, ValueError, KeyError) as e:
        raise CheckpointMismatch(f"{path} is not a native checkpoint: {e}") from None
    state = {part: {} for part in ("bodies", "walls", "contacts")}
    for key in z.files:
        if "/" in key:
            part, k = key.split("/", 1)
            state[part][k] = z[key]
    state["scalars"] = meta["scalars"]
    return meta, state


class NativeEngine:
    name = "native"
    checkpoint_suffix = ".native.npz"

    def __init__(self, model, dynamics, neighbour_skin: float = -0.5, threads: int = 1,
                 native_rotation: str = "angle"):
        self._rn = module()
        self.version = self._rn.__version__
        self.model, self.dynamics = model, dynamics
        self.skin_option, self.threads = float(neighbour_skin), int(threads)
        if self.skin_option == 0:
            raise ValueError("neighbour_skin must be nonzero")
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        if native_rotation not in ("quaternion", "angle"):
            raise ValueError(f"native_rotation must be 'quaternion' or 'angle', got {native_rotation!r}")
        self.rotation = native_rotation
        self.walls: dict[str, int] = {}
        self._e = None

    def _engine(self, skin: float):
        m, d = self.model, self.dynamics
        e = self._rn.Engine(kn=m.normal.kn, ks=m.tangential.ks, mu=m.tangential.mu, b=m.rolling.b, dt=d.dt,
                            gravity=d.gravity, damping=d.damping, damp_gravity=d.damp_gravity, skin=skin,
                            rotation=self.rotation)
        e.set_threads(self.threads)
        return e

    # -- building ---------------------------------------------------------------

    def add_disks(self, x, y, r) -> None:
        r = np.asarray(r, float)
        # the very same operations as rollpack.model.disk_mass/disk_inertia, element by element
        mass = self.model.areal_density * np.pi * r * r
        inertia = 0.5 * mass * r * r
        skin = self.skin_option if self.skin_option > 0 else -self.skin_option * float(np.min(r))
        self._e = self._engine(skin)
        self._e.add_disks(np.asarray(x, float), np.asarray(y, float), r, mass, inertia)

    def add_wall(self, name: str, position: float) -> None:
        if name in self.walls:
            raise ValueError(f"there is a {name} wall already")
        self.walls[name] = self._e.add_wall(WALL_AXES[name], float(position))

    def start(self) -> None:
        pass

    # -- walls, gravity, blocked disks (the seam's controls, rollpack.engines) --------

    def start_servo(self, wall: str, force: float, speed: float, period: int = 10) -> None:
        self._e.start_servo(self.walls[wall], float(force), float(speed), int(period), WALL_OUTWARD[wall])

    def start_top_servo(self, force: float, speed: float, period: int = 10) -> None:
        self.start_servo("top", force, speed, period)

    def stop_servo(self, wall: str) -> None:
        self._e.stop_servo(self.walls[wall])
        self._e.set_wall_velocity(self.walls[wall], 0.0, 0.0)

    def set_wall_velocity(self, wall: str, velocity: float) -> None:
        wid = self.walls[wall]
        self._e.stop_servo(wid)
        v = float(velocity)
        self._e.set_wall_velocity(wid, *((v, 0.0) if WALL_AXES[wall] == 0 else (0.0, v)))

    def move_wall(self, wall: str, position: float) -> None:
        self._e.set_wall_position(self.walls[wall], float(position))

    def remove_wall(self, wall: str) -> None:
        self._e.remove_wall(self.walls.pop(wall))

    def set_blocked(self, ids, blocked: bool = True) -> None:
        for i in np.atleast_1d(np.asarray(ids, dtype=int)).tolist():
            self._e.set_blocked(int(i), bool(blocked))

    def set_gravity(self, gravity: float, gravity_x: float = 0.0) -> None:
        self._e.set_gravity(float(gravity), float(gravity_x))

    def set_damp_gravity(self, on: bool) -> None:
        self._e.set_damp_gravity(bool(on))

    # -- for law tests: direct access to one disk --------------------------------

    def set_disk(self, i: int, x=None, y=None, angle=None, vx=None, vy=None, omega=None) -> None:
        b = self._e.bodies()
        qw, qz = float(b["qw"][i]), float(b["qz"][i])
        if angle is not None:
            qw, qz = float(np.cos(0.5 * angle)), float(np.sin(0.5 * angle))
        cur = dict(x=b["x"][i], y=b["y"][i], vx=b["vx"][i], vy=b["vy"][i], omega=b["omega"][i])
        new = {k: float(cur[k] if v is None else v) for k, v in dict(x=x, y=y, vx=vx, vy=vy, omega=omega).items()}
        self._e.set_disk(i, new["x"], new["y"], qw, qz, new["vx"], new["vy"], new["omega"])

    def fix_disk(self, i: int, translation: bool = True, rotation: bool = True) -> None:
        self._e.fix_disk(i, translation, translation, rotation)

    def elastic_energy(self) -> float:
        return float(self._e.elastic_energy())

    # -- running ----------------------------------------------------------------

    def run(self, steps: int) -> None:
        self._e.run(int(steps))

    @property
    def iter(self) -> int:
        return int(self._e.iter)

    @property
    def time(self) -> float:
        return float(self._e.time)

    def timings(self) -> dict:
        return {}

    # -- reading ----------------------------------------------------------------

    def snapshot(self, contacts: bool = True) -> Snapshot:
        b = self._e.bodies()
        n = len(b["x"])
        bodies = dict(id=np.arange(n), x=b["x"], y=b["y"], radius=b["radius"], mass=b["mass"],
                      inertia=b["inertia"], angle=angle_from_quaternion(b["qw"], b["qz"]),
                      vx=b["vx"], vy=b["vy"], omega=b["omega"], fx=b["fx"], fy=b["fy"], torque=b["torque"],
                      blocked=np.asarray(b["blocked"]) == ALL_BLOCKED)
        w = self._e.walls()
        walls = {name: dict(position=float(w["position"][wid - n]),
                            velocity=float(w["vx" if WALL_AXES[name] == 0 else "vy"][wid - n]),
                            fx=float(w["fx"][wid - n]), fy=float(w["fy"][wid - n]))
                 for name, wid in self.walls.items()}
        cols = None
        if contacts:
            c = self._e.contacts()
            cols = contact_columns(c["id1"], c["id2"], c["is_wall"], {v: k for k, v in self.walls.items()},
                                   c["cx"], c["cy"], c["nx"], c["ny"], c["overlap"],
                                   (c["normal_force_x"], c["normal_force_y"]),
                                   (c["shear_force_x"], c["shear_force_y"]), c["theta_r"], c["moment"], c["kr"])
        return Snapshot(self.iter, self.time, bodies, walls, cols, float(self._e.gravity), float(self._e.gravity_x))

    # -- saving -----------------------------------------------------------------

    def save(self, path: str) -> None:
        st = self._e.get_state()
        arrays = {f"{part}/{k}": np.asarray(v) for part in ("bodies", "walls", "contacts") for k, v in st[part].items()}
        meta = dict(engine=self.name, version=self.version, law=self.model.record(),
                    dynamics={k: v for k, v in self.dynamics.record().items() if k != "damp_gravity"},
                    skin=self._skin_used(), rotation=self.rotation, walls=self.walls,
                    scalars=dict(st["scalars"]))
        buf = io.BytesIO()
        np.savez(buf, meta=np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8), **arrays)
        atomic_write_bytes(path, buf.getvalue(), fault_point="scene")

    def _skin_used(self) -> float:
        r = self._e.bodies()["radius"]
        return self.skin_option if self.skin_option > 0 else -self.skin_option * float(np.min(r))

    @classmethod
    def load(cls, path: str, model, dynamics, neighbour_skin: float = -0.5, threads: int = 1,
             native_rotation: str = "angle") -> "NativeEngine":
        meta, state = read_checkpoint(path)
        if meta.get("engine") != cls.name:
            raise CheckpointMismatch(f"checkpoint {path} was written by engine {meta.get('engine')!r}, not native")
        check_record("law", meta["law"], model.record(), path)
        check_record("dynamics", meta["dynamics"],
                     {k: v for k, v in dynamics.record().items() if k != "damp_gravity"}, path)
        if meta.get("rotation", "quaternion") != native_rotation:
            raise CheckpointMismatch(f"checkpoint {path} was written with native_rotation="
                                     f"{meta.get('rotation')!r}, this run asks for {native_rotation!r}")
        eng = cls(model, dynamics, neighbour_skin, threads, native_rotation)
        eng._e = eng._engine(float(meta["skin"]))
        eng._e.set_state(state)
        eng.walls = {k: int(v) for k, v in meta["walls"].items()}
        return eng
