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

Scenarios are found by name in rollpack.scenarios.SCENARIOS (the run parameter
``scenario``), one module each: packing (the study's), biaxial, repose and avalanche.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..assembly import diameter_of, disk_area_of
from ..measures import box_sample, box_summary, wall_spans, wall_stress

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
        run.engine.start_top_servo(run.p["sigma_v"] * wall_spans(now(run))["top"], run.p["servo_speed"])


#: the four walls of the box
WALLS = ("bottom", "left", "right", "top")


def now(run):
    """The run's state after its last step, walls and disks without contacts."""
    return run.engine.snapshot(contacts=False)


@dataclass(frozen=True)
class AddBoxTop:
    """A top wall at the top of the placement box (geometry["height"]): every disk starts below it."""

    def apply(self, run) -> None:
        run.engine.add_wall("top", run.geometry["height"])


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
        spans = wall_spans(now(run))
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
        present = now(run).walls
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
        run.engine.set_blocked(np.arange(now(run).n_disks))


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
        s = now(run)
        blocked = np.asarray(s.bodies["blocked"], dtype=bool)
        if not blocked.any():
            return
        elapsed = run.engine.time - run.state["phase_t0"] if run.state["entered"] else 0.0
        mass = np.asarray(s.bodies["mass"], dtype=float)
        waiting = np.flatnonzero(blocked)
        order = waiting[np.lexsort((waiting, (s.bodies["y"] - s.bodies["radius"])[waiting]))]
        before = float(np.sum(mass[~blocked])) + np.cumsum(mass[order]) - mass[order]
        due = order[before <= run.p["pluviation_rate"] * run.geometry["width"] * (elapsed + run.p["sample_interval"])]
        if len(due):
            run.engine.set_blocked(due, False)


# -- end conditions: what a phase needs besides being steady


@dataclass(frozen=True)
class ReservoirEmpty:
    """No disk is blocked any more: everything has been rained."""
    off = "reservoir not empty"

    def holds(self, run, m: dict) -> bool:
        return not np.asarray(now(run).bodies["blocked"], dtype=bool).any()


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
        s = now(run)
        return all(abs(wall_stress(s, w) - target) <= tol * target for w in self.walls)


# -- kinetic-energy bounds of the steady test [J per disk]: how still is still, a phase's property


def lifting_energy(run) -> float:
    """ke_tol*m_mean*g*d_mean: a fraction ke_tol of the energy of lifting a mean disk by its
    diameter (rollpack.steady). Meaningless without gravity (g is floored at 1e-12 m/s**2)."""
    p = run.p
    d_mean = diameter_of(p)
    m_mean = p["areal_density"] * disk_area_of(p)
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
        d_mean = diameter_of(p)
        return p["ke_tol"] * (p[self.stress] * d_mean) ** 2 / p["kn"]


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
    geometry: Callable     # params -> dict [m]: the box (and base) the build and the phases use, a pure
                           # function of the parameters; the driver keeps it as run.geometry
    check: Callable        # params -> None, raising ParameterError for what only this scenario knows is
                           # bad (its geometry, its rates), before anything runs
    parameters: tuple = ()  # the Params (rollpack.parameter) only this scenario reads; params merges them
    measure: Callable = box_sample     # (run, snapshot) -> history sample (export.HISTORY_COLUMNS)
    summarize: Callable = box_summary  # (run, sample, snapshot) -> the measured summary keys
