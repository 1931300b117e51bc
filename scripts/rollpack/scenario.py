"""Scenarios made of phases: what a run does, declared, not programmed in the driver.

A **phase** (:class:`Phase`) declares

* ``on_entry``: the actions applied once when it begins (add the top wall, start the
  servo, choose the damping rule), in order;
* ``control``: what acts while it runs, called after every history sample (nothing yet:
  the hook for later phases; control inside a sample belongs to the engine, like the servo);
* ``until``: its own end conditions, on top of the steady test every phase passes
  (rollpack.steady); a phase also ends, unconverged, after max_phase_time;
* ``export``: the folder (below the run's) its end state is exported to, or None;
* ``lasts_at_least``: a lower bound [s] of its simulated duration, for the progress line.

A **scenario** (:class:`Scenario`) is a build step (the disks and the walls), its phases
(a function of the run's parameters) and what it measures (rollpack.measures). The
final state is exported when the last phase ends. The driver, rollpack.protocol, runs
any scenario: enter (entry actions, checkpoint), loop (steps, sample, steady test, end
conditions, progress, periodic checkpoint), end (record, declared export, checkpoint).

Scenarios are found by name in :data:`SCENARIOS` (the run parameter ``scenario``). The
study's is ``packing``:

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
from .measures import box_sample, box_summary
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
    """The top-wall servo holding the force sigma_v*width [N/m * m], at most servo_speed [m/s]."""

    def apply(self, run) -> None:
        run.engine.start_top_servo(run.p["sigma_v"] * run.width, run.p["servo_speed"])


@dataclass(frozen=True)
class DampGravity:
    """The damping rule from here on: on the whole force (True) or sparing gravity (False)."""
    on: bool

    def apply(self, run) -> None:
        run.engine.set_damp_gravity(self.on)


# -- end conditions: what a phase needs besides being steady


@dataclass(frozen=True)
class SigmaVOnTarget:
    """The measured sigma_v [N/m] within sigma_tol (a fraction) of the parameter sigma_v."""
    off = "sigma_v off target"  #: what the progress line says while it does not hold

    def holds(self, run, m: dict) -> bool:
        p = run.p
        return abs(m["sigma_v"] - p["sigma_v"]) <= p["sigma_tol"] * p["sigma_v"]


def fall_time(run) -> float:
    """The time [s] a disk at the top of the box needs to land: sqrt(2H/g)."""
    return math.sqrt(2 * run.box_height / max(run.p["gravity"], 1e-12))


# -- the declarations


@dataclass(frozen=True)
class Phase:
    name: str
    on_entry: tuple = ()
    control: tuple = ()   # objects with apply(run, sample), called after every sample
    until: tuple = ()     # objects with holds(run, sample) and `off`, all needed to end
    export: str | None = None
    lasts_at_least: Callable | None = None  # run -> seconds of simulated time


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
class Scenario:
    name: str
    build: Callable        # run -> started engine
    phases: Callable       # params -> tuple of Phase, in order (names unique)
    measure: Callable = box_sample     # (run, snapshot) -> history sample (export.HISTORY_COLUMNS)
    summarize: Callable = box_summary  # (run, sample, snapshot) -> the measured summary keys


DEPOSITION = Phase("deposition", on_entry=(DampGravity(False),), lasts_at_least=fall_time)
DEPOSITION_EQUILIBRIUM = Phase("deposition_equilibrium", on_entry=(DampGravity(True),))
COMPRESSION = Phase("compression", on_entry=(AddTopWall(), StartTopServo(), DampGravity(False)),
                    until=(SigmaVOnTarget(),))
COMPRESSION_EQUILIBRIUM = Phase("compression_equilibrium", on_entry=(DampGravity(True),),
                                until=(SigmaVOnTarget(),))


def packing_phases(p: dict) -> tuple:
    if p["equilibrium"] == "none":
        return replace(DEPOSITION, export="deposited"), COMPRESSION
    return (DEPOSITION, replace(DEPOSITION_EQUILIBRIUM, export="deposited"),
            COMPRESSION, COMPRESSION_EQUILIBRIUM)


PACKING = Scenario("packing", build=box_of_disks, phases=packing_phases)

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
