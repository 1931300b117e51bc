"""Scenarios made of phases: what a run does, declared, not programmed in the driver.

A **phase** (:class:`Phase`) declares

* ``on_entry``: the actions applied once when it begins (add the top wall, start the
  servo, choose the damping rule), in order;
* ``control``: what acts while it runs, called after every history sample (the isotropic
  servos re-targeted from the walls' spans; control inside a sample belongs to the engine,
  like the servo itself);
* ``until``: its own end conditions, on top of the steady test every phase passes
  (rollpack.steady); a phase also ends, unconverged, after max_phase_time;
* ``export``: the folder (below the run's) its end state is exported to, or None;
* ``lasts_at_least``: a lower bound [s] of its simulated duration, for the progress line;
* ``steady_energy``: the steady test's kinetic-energy bound per disk [J] (default the
  gravity one, lifting_energy; the gravity-free isotropic phase's is ContactEnergy).
* ``needs_steady``: whether the phase must also be steady to end (default True; a shear
  driven at a strain rate never is, and ends on its strain alone).

A **scenario** (:class:`Scenario`) is a build step (the disks and the walls), its phases
(a function of the run's parameters) and what it measures (rollpack.measures). The
final state is exported when the last phase ends. The driver, rollpack.protocol, runs
any scenario: enter (entry actions, checkpoint), loop (steps, sample, steady test, end
conditions, progress, periodic checkpoint), end (record, declared export, checkpoint).

Scenarios are found by name in :data:`SCENARIOS` (the run parameter ``scenario``):
``packing``, the study's, below, ``repose`` (rollpack.repose: a column collapsed into a heap
on a rough base, for its angle of repose), ``avalanche`` (rollpack.avalanche: a flat layer in a
box tilted until it avalanches) and ``biaxial`` (rollpack.biaxial). The study's:

    placement -> deposition -> deposition_equilibrium -> [export deposited/]
              -> compression -> compression_equilibrium -> [export final state]

* deposition: gravity on, the study's local damping (sparing gravity), until steady.
* *_equilibrium: the same damping made to act on the whole force (dampGravity = True),
  until steady again. Damping that spares gravity lets a disk rest with its contact
  forces anywhere in a +-20 % band around its weight (YADE settles near 1.25 m*g), so
  the floor can carry up to 25 % more than the packing weighs; with the whole force
  damped, rest means static equilibrium. The exported states are those equilibria.
  With equilibrium=none (the paper as written) there are no such phases: each state is
  exported as soon as its phase is steady, damping sparing gravity to the end.
* method=isotropic replaces the deposition phases: ``isotropic`` (gravity off, a top wall at
  the placement box's top, servos on all four walls to sigma_iso times each wall's current
  span, re-targeted after every sample; exported to prepared/ when steady and every wall's
  stress is on target), then ``settle`` (servos off, walls at rest where they are, top wall
  removed, gravity on, whole force damped, until steady), then the compression below.
* method=pluviation replaces the deposition phase by ``pluviation``: every disk blocked where
  placement put it (a parked reservoir, ids unchanged), then released lowest first, at
  pluviation_rate [kg/(m*s)] of mass per metre of box width (RainReservoir, after every sample),
  under the deposition's damping, until the reservoir is empty and the packing steady; then
  deposition_equilibrium and the compression as for deposition. A rate so high that every disk
  goes at once is deposition itself.
* compression: the top wall starts where the highest disk just touches it and is moved
  by a servo (engine.start_top_servo) that holds the force on it at F = sigma_v*width
  [N per m of depth], approaching at most servo_speed [m/s]; gravity stays on; until
  steady and sigma_v within sigma_tol of the target (so too its equilibrium phase).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from . import engines
from .measures import box_sample, box_summary, wall_spans, wall_stress
from .params import mean_disk_area, rain_time as rain_time_of
from .placement import number_by_column, place_disks

# -- entry actions: each applied once, as its phase begins, to the run (rollpack.protocol.Protocol)


@dataclass(frozen=True)
class AddTopWall:
    """A top wall where the highest disk's top just touches it."""

    def apply(self, run) -> None:
        b = run.engine.snapshot(contacts=False).bodies
        run.engine.add_wall("top", float(np.max(b["y"] + b["radius"])))


@dataclass(frozen=True)
class StartTopServo:
    """The top-wall servo holding the force sigma_v*width [N/m * m] (width: between the side
    walls where they are), at most servo_speed [m/s]."""

    def apply(self, run) -> None:
        run.engine.start_top_servo(run.p["sigma_v"] * wall_spans(_now(run))["top"], run.p["servo_speed"])


#: the four walls of the box
WALLS = ("bottom", "left", "right", "top")


def _now(run):
    """The run's state after its last step, walls and disks without contacts."""
    return run.engine.snapshot(contacts=False)


@dataclass(frozen=True)
class AddBoxTop:
    """A top wall at the top of the placement box (params.box_size): every disk starts below it."""

    def apply(self, run) -> None:
        run.engine.add_wall("top", run.box_height)


@dataclass(frozen=True)
class ServoWalls:
    """Servos on `walls`, each holding the force p[stress] [N/m] times its current span, at most
    servo_speed [m/s]. As an entry action it starts them; as a control (after every sample) it
    re-targets them, since the spans change as the walls move in. With `rate_speed` > 0 the
    servos may move at up to rate_speed*strain_rate*span instead when that is faster: a servo
    whose speed is proportional to its force error lags by (the speed it must keep)/(its top
    speed), so walls that must follow a strain rate get a top speed that scales with it."""
    stress: str
    walls: tuple = WALLS
    rate_speed: float = 0.0

    def apply(self, run, m: dict | None = None) -> None:
        spans = wall_spans(_now(run))
        for w in self.walls:
            speed = run.p["servo_speed"]
            if self.rate_speed > 0:
                speed = max(speed, self.rate_speed * run.p["strain_rate"] * spans[w])
            run.engine.start_servo(w, run.p[self.stress] * spans[w], speed)


@dataclass(frozen=True)
class StopServos:
    """The servos of `walls` (those the box has) end; the walls stay where they are, at rest."""
    walls: tuple = WALLS

    def apply(self, run) -> None:
        present = _now(run).walls
        for w in self.walls:
            if w in present:
                run.engine.stop_servo(w)


@dataclass(frozen=True)
class RemoveWall:
    """The wall `wall` and its contacts are gone."""
    wall: str

    def apply(self, run) -> None:
        run.engine.remove_wall(self.wall)


@dataclass(frozen=True)
class SetGravity:
    """Gravity [m/s**2] along -y from the next step: `g`, or the run's parameter gravity when None."""
    g: float | None = None

    def apply(self, run) -> None:
        run.engine.set_gravity(run.p["gravity"] if self.g is None else self.g)


@dataclass(frozen=True)
class DampGravity:
    """The damping rule from here on: on the whole force (True) or sparing gravity (False)."""
    on: bool

    def apply(self, run) -> None:
        run.engine.set_damp_gravity(self.on)


@dataclass(frozen=True)
class ParkReservoir:
    """Every disk blocked where it is (at rest): the reservoir pluviation rains from."""

    def apply(self, run) -> None:
        run.engine.set_blocked(np.arange(_now(run).n_disks))


@dataclass(frozen=True)
class RainReservoir:
    """Releases blocked disks, lowest first (by each disk's bottom, y - r, then id), at
    pluviation_rate [kg/(m*s)] per metre of the placement box's width: applied as the phase enters
    and after every sample, it releases each disk due before the next sample, that is, whose
    mass released before it is at most rate*width*(t + sample_interval), t the time since the
    phase began [s]. The mass rained is the flux's to within one disk and one sample interval,
    and a rate too high to resolve releases everything as the phase enters: deposition. Keeps no
    state of its own: what is released is the engine's blocked flags, checkpointed, so a resumed
    run releases the very same disks at the same steps."""

    def apply(self, run, m: dict | None = None) -> None:
        s = _now(run)
        blocked = np.asarray(s.bodies["blocked"], dtype=bool)
        if not blocked.any():
            return
        elapsed = run.engine.time - run.state["phase_t0"] if run.state["entered"] else 0.0
        mass = np.asarray(s.bodies["mass"], dtype=float)
        waiting = np.flatnonzero(blocked)
        order = waiting[np.lexsort((waiting, (s.bodies["y"] - s.bodies["radius"])[waiting]))]
        before = float(np.sum(mass[~blocked])) + np.cumsum(mass[order]) - mass[order]
        due = order[before <= run.p["pluviation_rate"] * run.width * (elapsed + run.p["sample_interval"])]
        if len(due):
            run.engine.set_blocked(due, False)


# -- end conditions: what a phase needs besides being steady


@dataclass(frozen=True)
class ReservoirEmpty:
    """No disk is blocked any more: everything has been rained."""
    off = "reservoir not empty"

    def holds(self, run, m: dict) -> bool:
        return not np.asarray(_now(run).bodies["blocked"], dtype=bool).any()


@dataclass(frozen=True)
class SigmaVOnTarget:
    """The measured sigma_v [N/m] within sigma_tol (a fraction) of the parameter sigma_v."""
    off = "sigma_v off target"  #: what the progress line says while it does not hold

    def holds(self, run, m: dict) -> bool:
        p = run.p
        return abs(m["sigma_v"] - p["sigma_v"]) <= p["sigma_tol"] * p["sigma_v"]


@dataclass(frozen=True)
class WallStressesOnTarget:
    """Every wall of `walls` pushed with a stress within sigma_tol (a fraction) of p[stress] [N/m]."""
    stress: str
    walls: tuple = WALLS
    off = "wall stresses off target"

    def holds(self, run, m: dict) -> bool:
        target, tol = run.p[self.stress], run.p["sigma_tol"]
        s = _now(run)
        return all(abs(wall_stress(s, w) - target) <= tol * target for w in self.walls)


# -- kinetic-energy bounds of the steady test [J per disk]: how still is still, a phase's property


def lifting_energy(run) -> float:
    """ke_tol*m_mean*g*d_mean: a fraction ke_tol of the energy of lifting a mean disk by its
    diameter (rollpack.steady). Meaningless without gravity (g is floored at 1e-12 m/s**2)."""
    p = run.p
    d_mean = 0.5 * (p["d_min"] + p["d_max"])
    m_mean = p["areal_density"] * mean_disk_area(p["d_min"], p["d_max"])
    return p["ke_tol"] * m_mean * max(p["gravity"], 1e-12) * d_mean


@dataclass(frozen=True)
class ContactEnergy:
    """ke_tol*(sigma*d_mean)**2/kn, sigma = p[stress] [N/m]: a fraction ke_tol of the elastic energy
    a disk stores when the packing is confined by sigma (a contact carries about sigma*d_mean [N]
    and stores f**2/(2 kn); a disk with its Z ~ 4 contacts owns two). Kinetic against elastic
    energy, as MercuryDPM's quasi-static test; from the parameters, not measured, so the bound is
    one number for the whole phase, as the gravity bound is. Without gravity the lifting energy
    vanishes, and sigma*area (the stress's work over a disk) is kn/sigma ~ 4000 times the stored
    energy: a bound that loose would call a packing still with a third of its energy in motion."""
    stress: str

    def __call__(self, run) -> float:
        p = run.p
        d_mean = 0.5 * (p["d_min"] + p["d_max"])
        return p["ke_tol"] * (p[self.stress] * d_mean) ** 2 / p["kn"]


def fall_time(run) -> float:
    """The time [s] a disk at the top of the box needs to land: sqrt(2H/g)."""
    return math.sqrt(2 * run.box_height / max(run.p["gravity"], 1e-12))


def rain_time(run) -> float:
    """The time [s] pluviation needs to release every disk (params.rain_time) and the last
    of them to land (fall_time)."""
    return rain_time_of(run.p) + fall_time(run)


# -- the declarations


@dataclass(frozen=True)
class Phase:
    name: str
    on_entry: tuple = ()
    control: tuple = ()   # objects with apply(run, sample), called after every sample
    until: tuple = ()     # objects with holds(run, sample) and `off`, all needed to end
    export: str | None = None
    lasts_at_least: Callable | None = None  # run -> seconds of simulated time
    steady_energy: Callable = lifting_energy  # run -> the steady test's kinetic-energy bound [J per disk]
    needs_steady: bool = True  # False: the phase ends on its own conditions alone (a shear is never steady)


def box_of_disks(run):
    """Build step: the run's disks placed at random in the box (rollpack.placement), numbered
    by column, with the bottom, left and right walls; returns the started engine."""
    p = run.p
    t0 = time.time()
    x, y, r = place_disks(p["n"], run.width, run.box_height, p["d_min"], p["d_max"], p["seed"])
    x, y, r = number_by_column(x, y, r, 2 * p["d_max"])
    eng = engines.create(p["engine"], run.model, run.dynamics, **engines.engine_options(p["engine"], p))
    eng.add_disks(x, y, r)
    eng.add_wall("bottom", 0.0)
    eng.add_wall("left", 0.0)
    eng.add_wall("right", run.width)
    eng.start()
    filling = float(np.sum(np.pi * r * r)) / (run.width * run.box_height)
    run.log(f"placed {p['n']} disks in a {run.width * 1e3:.1f} x {run.box_height * 1e3:.1f} mm box "
            f"(filling {filling:.1%}) in {time.time() - t0:.1f} s")
    return eng


@dataclass(frozen=True)
class Smallest:
    """The smallest run a scenario can measure: `n` disks (a number, or params -> number where the
    geometry the parameters ask for sets it), and `why` fewer measure nothing."""
    n: int | Callable
    why: str

    def bound(self, p: dict) -> int:
        return int(self.n(p) if callable(self.n) else self.n)


@dataclass(frozen=True)
class Scenario:
    name: str
    build: Callable        # run -> started engine
    phases: Callable       # params -> tuple of Phase, in order (names unique)
    smallest: Smallest     # the fewest disks whose run measures anything; params.validate refuses fewer
    measure: Callable = box_sample     # (run, snapshot) -> history sample (export.HISTORY_COLUMNS)
    summarize: Callable = box_summary  # (run, sample, snapshot) -> the measured summary keys
    # params -> None, raising params.ParameterError for what only its build knows is bad, before anything
    # runs; None: params.check_box (the placement box can take the disks)
    check: Callable | None = None


DEPOSITION = Phase("deposition", on_entry=(DampGravity(False),), lasts_at_least=fall_time)
DEPOSITION_EQUILIBRIUM = Phase("deposition_equilibrium", on_entry=(DampGravity(True),))
COMPRESSION = Phase("compression", on_entry=(AddTopWall(), StartTopServo(), DampGravity(False)),
                    until=(SigmaVOnTarget(),))
COMPRESSION_EQUILIBRIUM = Phase("compression_equilibrium", on_entry=(DampGravity(True),),
                                until=(SigmaVOnTarget(),))


ISOTROPIC = Phase("isotropic", on_entry=(SetGravity(0.0), AddBoxTop(), DampGravity(True), ServoWalls("sigma_iso")),
                  control=(ServoWalls("sigma_iso"),), until=(WallStressesOnTarget("sigma_iso"),),
                  export="prepared", steady_energy=ContactEnergy("sigma_iso"))
SETTLE = Phase("settle", on_entry=(StopServos(), RemoveWall("top"), SetGravity(), DampGravity(True)))


PLUVIATION = Phase("pluviation", on_entry=(DampGravity(False), ParkReservoir(), RainReservoir()),
                   control=(RainReservoir(),), until=(ReservoirEmpty(),), lasts_at_least=rain_time)


def packing_phases(p: dict) -> tuple:
    if p["method"] == "isotropic":
        if p["equilibrium"] == "none":  # damping spares gravity once it is on
            return ISOTROPIC, replace(SETTLE, on_entry=SETTLE.on_entry[:-1] + (DampGravity(False),)), COMPRESSION
        return ISOTROPIC, SETTLE, COMPRESSION, COMPRESSION_EQUILIBRIUM
    fall = PLUVIATION if p["method"] == "pluviation" else DEPOSITION
    if p["equilibrium"] == "none":
        return replace(fall, export="deposited"), COMPRESSION
    return (fall, replace(DEPOSITION_EQUILIBRIUM, export="deposited"),
            COMPRESSION, COMPRESSION_EQUILIBRIUM)


#: the box of box_size is about 1.5*sqrt(n) mean diameters wide and deposits about 0.7*sqrt(n) deep
BOX_OF_30 = Smallest(30, "nu, Z and K are averages over the packing, and 30 disks deposit a bed about 8 mean "
                         "diameters wide and 4 deep, nearly half of it against a wall; fewer are mostly wall")
PACKING = Scenario("packing", build=box_of_disks, phases=packing_phases, smallest=BOX_OF_30)

#: every scenario a run may name (parameter ``scenario``); register() adds one
SCENARIOS = {PACKING.name: PACKING}


def register(scenario: Scenario) -> Scenario:
    SCENARIOS[scenario.name] = scenario
    return scenario


def get(name: str) -> Scenario:
    """The scenario called `name`; KeyError names the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise KeyError(f"{name!r} is not a scenario; known: {', '.join(sorted(SCENARIOS))}") from None


# The other experiments declare themselves with register(); imported last, since they build on the
# declarations above (and import them from this module).
from . import avalanche, biaxial, repose  # noqa: E402,F401
