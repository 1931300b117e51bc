"""The packing study (``scenario=packing``): disks placed at random in a box, prepared by one of three
methods, then compressed by the top wall at sigma_v. Its build, its phases and its parameters; the
vocabulary of phases is rollpack.scenarios.phases.

The study's:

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
from dataclasses import replace

import numpy as np

from .. import engines
from ..assembly import box_of, disk_area_of, small_fraction_of
from ..parameter import Param, ParameterError
from ..placement import number_by_column, place_disks
from .phases import (AddBoxTop, AddTopWall, ContactEnergy, DampGravity, ParkReservoir, Phase, RainReservoir,
                     RemoveWall, ReservoirEmpty, Scenario, ServoWalls, SetGravity, SigmaVOnTarget, Smallest,
                     StartTopServo, StopServos, WallStressesOnTarget)

#: the preparation methods, and the parameters only that method reads: a run of another method that
#: sets one of them to a non-default value is refused (it would be silently ignored)
METHODS = {"deposition": (), "isotropic": ("sigma_iso",), "pluviation": ("pluviation_rate",)}
#: the parameters of the preparation, read by packing and by any scenario that prepares its sample as packing does
METHOD_PARAMETERS = (
    Param("method", "deposition", "", "how the disks are prepared before the oedometric loading: deposition (gravity) "
          "| isotropic (no gravity, servos on all four walls to sigma_iso) | pluviation (the placement parked, then "
          "rained lowest disk first at pluviation_rate)", f"is not a method; choose one of {', '.join(METHODS)}",
          lambda p: isinstance(p["method"], str) and p["method"] in METHODS),
    Param("sigma_iso", 1.0e4, "N/m", "stress every wall is servoed to before gravity is on", "must be > 0",
          lambda p: p["sigma_iso"] > 0, scope="method=isotropic"),
    Param("pluviation_rate", 150.0, "kg/(m*s)", "mass released per second per metre of box width, the deposition "
          "intensity (150 raises a packing of nu 0.82 by about 0.076 m/s)", "must be > 0",
          lambda p: p["pluviation_rate"] > 0, scope="method=pluviation"),
)


def box_geometry(p: dict) -> dict:
    """The placement box [m]: assembly.box_of's width and height for the run's n."""
    width, height = box_of(p)
    return dict(width=width, height=height)


def release_time(p: dict) -> float:
    """Expected time [s] method=pluviation takes to release all n disks: their expected mass
    over pluviation_rate times the box width (box_of)."""
    mass = p["n"] * p["areal_density"] * disk_area_of(p)
    return mass / (p["pluviation_rate"] * box_of(p)[0])


def check_box(p: dict) -> None:
    """Refuse n disks the placement box (box_of) cannot take: random sequential addition of disks
    jams near 55 % filling, so refuse above 50 % before trying."""
    width, height = box_of(p)
    area = p["n"] * disk_area_of(p)
    if area > 0.5 * width * height:
        raise ParameterError(f"the box ({width:.4g} x {height:.4g} m) cannot take n={p['n']} disks of "
                             f"diameter {p['d_min']}-{p['d_max']} m by random placement "
                             f"(filling {area / (width * height):.0%} > 50 %): reduce d_max or n")


def check_method(p: dict) -> None:
    """Refuse a method's parameter set for another method, and a rain too slow to end in time."""
    unread = [k for m, keys in METHODS.items() if m != p["method"] for k in keys
              if k not in METHODS[p["method"]] and p[k] != _default(k)]
    if unread:
        raise ParameterError(f"parameter {unread[0]}={p[unread[0]]!r} is not read by method={p['method']} "
                             f"(only by method={next(m for m, ks in METHODS.items() if unread[0] in ks)}); "
                             f"leave it out")
    if p["method"] == "pluviation":
        t_rain = release_time(p)
        if t_rain >= p["max_phase_time"] - p["steady_window"]:
            raise ParameterError(f"parameter pluviation_rate={p['pluviation_rate']!r} rains the {p['n']} disks in "
                                 f"{t_rain:.3g} s, which leaves the pluviation phase no time to become steady "
                                 f"before max_phase_time={p['max_phase_time']!r} s; raise the rate or max_phase_time")


def _default(name: str):
    return next(q.default for q in METHOD_PARAMETERS if q.name == name)


def check(p: dict) -> None:
    check_method(p)
    check_box(p)


def fall_time(run) -> float:
    """The time [s] a disk at the top of the box needs to land: sqrt(2H/g)."""
    return math.sqrt(2 * run.geometry["height"] / max(run.p["gravity"], 1e-12))


def rain_time(run) -> float:
    """The time [s] pluviation needs to release every disk (release_time) and the last
    of them to land (fall_time)."""
    return release_time(run.p) + fall_time(run)


def box_of_disks(run):
    """Build step: the run's disks placed at random in the box (rollpack.placement), numbered
    by column, with the bottom, left and right walls; returns the started engine."""
    p, g = run.p, run.geometry
    t0 = time.time()
    x, y, r = place_disks(p["n"], g["width"], g["height"], p["d_min"], p["d_max"], p["seed"],
                          small_fraction=small_fraction_of(p))
    x, y, r = number_by_column(x, y, r, 2 * p["d_max"])
    eng = engines.create(p["engine"], run.model, run.dynamics, **engines.engine_options(p["engine"], p))
    eng.add_disks(x, y, r)
    eng.add_wall("bottom", 0.0)
    eng.add_wall("left", 0.0)
    eng.add_wall("right", g["width"])
    eng.start()
    filling = float(np.sum(np.pi * r * r)) / (g["width"] * g["height"])
    run.log(f"placed {p['n']} disks in a {g['width'] * 1e3:.1f} x {g['height'] * 1e3:.1f} mm box "
            f"(filling {filling:.1%}) in {time.time() - t0:.1f} s")
    return eng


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
SMALLEST = Smallest(30, "nu, Z and K are averages over the packing, and 30 disks deposit a bed about 8 mean "
                        "diameters wide and 4 deep, nearly half of it against a wall; fewer are mostly wall")
PACKING = Scenario("packing", build=box_of_disks, phases=packing_phases, smallest=SMALLEST, geometry=box_geometry,
                   check=check, parameters=METHOD_PARAMETERS)
