"""The engine seam: what the protocol needs of a DEM engine, and the engines behind it.

An engine is built from the run's :class:`~rollpack.model.ContactModel` and
:class:`~rollpack.model.Dynamics` plus engine-only options, and offers only:

* ``add_disks(x, y, r)`` (once), ``add_wall(name, position)`` (bottom, left, right, top;
  after the disks; position [m] on its axis: y for bottom and top, x for left and right;
  one wall of a name at a time), ``start()``;
* ``start_servo(wall, force, speed, period=10)``: every `period` steps (from the first step
  after the call) the wall gets the velocity [m/s] outward*speed*clip((P - force)/force, -1, 1)
  along its axis, P [N] the force the disks push it with along its outward normal (the
  side away from the disks: bottom -y, left -x, right +x, top +y) and outward that normal's
  sign: it moves in while pushed less than `force` [N], out while pushed more, never faster
  than `speed` [m/s]. The caller passes force = stress [N/m] times the wall's current span
  [m] (the box's width for bottom and top, its height for left and right: a force per unit
  depth). Any number of walls at once, one servo each (a new call replaces it);
  ``start_top_servo(force, speed, period=10)`` is ``start_servo("top", ...)``;
* ``stop_servo(wall)``: the servo ends and the wall stops;
* ``set_wall_velocity(wall, velocity)``: the wall moves at `velocity` [m/s] along its axis
  (+x or +y, whichever side it bounds) until told otherwise; ends its servo; 0 stops it;
* ``move_wall(wall, position)``: the wall jumps to `position` [m] (contacts follow at once);
* ``remove_wall(wall)``: the wall and its contacts are gone (disks may leave through it);
* ``set_blocked(ids, blocked=True)``: the disks `ids` (indices in add_disks order) never
  move (every degree of freedom blocked, velocities zero: a rough base, a parked
  reservoir) until released (``blocked=False``, at rest); snapshots say which
  (Snapshot.bodies["blocked"]) and the measures leave them out (rollpack.snapshot);
* ``set_gravity(g, gx=0)``: gravity [m/s^2] from the next step, g along -y (0: off) and gx
  along +x (a box tilted by t: g*cos t and g*sin t; rollpack.scenarios.avalanche);
* ``set_damp_gravity(on)``: local damping acts on the whole force (True) or spares gravity;

Every one of these is state the checkpoint carries (native bit for bit, YADE in its scene
and O.tags), so a phase (rollpack.scenarios) may use any of them as entry actions: an
isotropic packing is gravity off and a servo on each wall; pluviation is a blocked
reservoir released a layer at a time.
* ``run(steps)``, ``iter``, ``time``;
* ``snapshot(contacts=True)`` -> :class:`~rollpack.snapshot.Snapshot` (each wall's position,
  velocity and force; each disk's state and whether it is blocked);
* ``save(path)`` and the class method ``load(path, model, dynamics, **options)``, in the
  engine's own format (file suffix ``checkpoint_suffix``), storing the law's record and
  refusing a checkpoint written for another law or dynamics;
* ``name``, ``version`` and ``timings()`` (named seconds the engine spends on its own
  bookkeeping, e.g. YADE's Python kr pass).

Engines: ``native`` (rollpack's C++ engine, the default), ``yade`` (Debian's YADE
2023.02a, the reference), ``standin`` (pure Python, tiny and approximate: for testing
the protocol in milliseconds, never for results).
"""
from __future__ import annotations

from .unavailable import EngineUnavailable  # noqa: F401  (raised by the engines, caught by callers)

import os

# Both engines share one OpenMP runtime in a process, and YADE must find it set to one
# thread (its per-thread force buffers make the summation order vary otherwise; with a
# runtime already started at the machine's core count it can crash). The native engine
# sets its own count per run, so one thread as the process default costs it nothing.
os.environ.setdefault("OMP_NUM_THREADS", "1")

ENGINES = ("native", "yade", "standin")

#: the engine-only options each engine accepts (run parameters of the same names)
OPTIONS = {"native": ("neighbour_skin", "threads", "native_rotation"), "yade": ("verlet_dist",), "standin": ()}


def engine_class(name: str):
    if name == "native":
        from .native import NativeEngine
        return NativeEngine
    if name == "yade":
        from .yade import YadeEngine
        return YadeEngine
    if name == "standin":
        from .standin import StandInEngine
        return StandInEngine
    raise ValueError(f"unknown engine {name!r}; choose one of {', '.join(ENGINES)}")


def check_available(name: str) -> None:
    """Raise EngineUnavailable (saying how to fix it) if engine `name` cannot run here."""
    if name == "native":
        from .native import module
        module()
    elif name == "yade":
        from .yade import law
        try:
            law.import_yade()
        except ImportError as e:
            raise EngineUnavailable(f"YADE cannot be imported ({e}); run `make setup-yade` (Debian's "
                                    f"yade, python3-yade) or use engine=native") from None


def engine_options(name: str, params: dict) -> dict:
    """The engine-only options of `name`, taken from the run's parameters."""
    return {k: params[k] for k in OPTIONS[name] if k in params}


def create(name: str, model, dynamics, **options):
    return engine_class(name)(model, dynamics, **options)


def load(name: str, path: str, model, dynamics, **options):
    return engine_class(name).load(path, model, dynamics, **options)
