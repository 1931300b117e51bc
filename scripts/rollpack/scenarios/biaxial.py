"""Biaxial compression (``scenario=biaxial``): the strength of a sample made by any packing method.

    [the method's preparation: deposition | isotropic | pluviation, as in packing]
    -> consolidation   any servo of the preparation stopped; gravity off; a top wall on the highest disk (kept if the method has one);
                       servos on the left, right and top walls to sigma_confining times their
                       current spans, re-targeted after every sample; the floor fixed; the whole
                       force damped; until steady (the elastic-energy bound of ContactEnergy) and
                       every servoed wall within sigma_tol of its target. Exported to consolidated/.
    -> shear           the top wall driven down at the constant speed strain_rate*H0 (H0 the box
                       height at the start of shear: a constant engineering axial strain rate);
                       the side walls servoed to sigma_confining times their current height,
                       re-targeted after every sample; until the axial strain reaches
                       axial_strain_max. The packing is not steady while it is sheared: this
                       phase ends on its strain alone. Exported as the final state.

Gravity is off from the consolidation on, so the stress is the same at every depth (under gravity
a 2,000-disk sample weighs about 0.5 % of sigma_confining = 1e5 N/m; at the study's size 1.7 %).

Every history sample of the shear records the axial strain eps_a = (H0 - H)/H0, the lateral strain
eps_l = (W0 - W)/W0, the volumetric strain eps_v = (A0 - A)/A0 (A = W*H; compression positive),
sigma_1 (the top wall's stress), sigma_3 (the side walls'), the stress ratio
(sigma_1 - sigma_3)/(sigma_1 + sigma_3) (the mobilised sin(phi)) and the inertial number
I = strain_rate*d_mean*sqrt(areal_density/p), p = (sigma_1 + sigma_3)/2: quasi-static when
I <= 1e-3. Post-processing (postproc.biaxial) reads them from history.csv.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..assembly import diameter_of
from ..measures import box_extent, box_sample, box_summary
from ..parameter import Param, ParameterError
from .packing import METHOD_PARAMETERS, box_geometry, box_of_disks, packing_phases
from .packing import check as check_preparation
from .phases import (AddTopWall, ContactEnergy, DampGravity, Phase, Scenario, ServoWalls, SetGravity, Smallest,
                     StopServos, WallStressesOnTarget, now)

#: the walls servoed to the confining stress in consolidation, and in shear
CONSOLIDATED_WALLS = ("left", "right", "top")
SIDE_WALLS = ("left", "right")
#: the side walls' top servo speed in shear, in units of strain_rate*height [m/s]: each wall moves out at
#: about strain_rate*width/2 as the sample is squeezed (more as it dilates), and the servo lags by that
#: speed over its top speed, about 1 % of sigma_confining here
SERVO_RATE_SPEED = 50.0


@dataclass(frozen=True)
class AddTopWallIfNone:
    """A top wall where the highest disk's top just touches it, unless the box has one."""

    def apply(self, run) -> None:
        if "top" not in now(run).walls:
            AddTopWall().apply(run)


@dataclass(frozen=True)
class StartShear:
    """Records the box's width W0, height H0 and area at the start of shear (in the run's state,
    so a resumed run strains from the same reference) and drives the top wall down at
    strain_rate*H0 [m/s]."""

    def apply(self, run) -> None:
        width, height, _ = box_extent(now(run))
        run.state["shear_reference"] = dict(width=width, height=height, time=run.engine.time)
        run.engine.set_wall_velocity("top", -run.p["strain_rate"] * height)


@dataclass(frozen=True)
class AxialStrainReached:
    """The axial strain eps_a [-] of the last sample at least axial_strain_max."""
    off = "axial strain below axial_strain_max"

    def holds(self, run, m: dict) -> bool:
        return m.get("axial_strain", -math.inf) >= run.p["axial_strain_max"]


def shear_sample(run, s) -> dict:
    """box_sample, and during shear its strains, principal stresses, stress ratio and inertial
    number (module docstring)."""
    m = box_sample(run, s)
    ref = run.state.get("shear_reference")
    if ref is None or run.state["phase"] != "shear":
        return m
    p = run.p
    width, height, _ = box_extent(s)
    s1, s3 = m["sigma_v"], m["sigma_h"]
    mean = 0.5 * (s1 + s3)
    d_mean = diameter_of(p)
    m.update(axial_strain=(ref["height"] - height) / ref["height"],
             lateral_strain=(ref["width"] - width) / ref["width"],
             volumetric_strain=(ref["width"] * ref["height"] - width * height) / (ref["width"] * ref["height"]),
             sigma_1=s1, sigma_3=s3,
             stress_ratio=(s1 - s3) / (s1 + s3) if s1 + s3 > 0 else math.nan,
             inertial_number=(p["strain_rate"] * d_mean * math.sqrt(p["areal_density"] / mean)
                              if mean > 0 else math.inf))
    return m


def shear_summary(run, m: dict, s) -> dict:
    out = box_summary(run, m, s)
    for k in ("axial_strain", "volumetric_strain", "stress_ratio", "inertial_number"):
        if k in m:
            out[k] = m[k]
    return out


CONSOLIDATION = Phase(
    "consolidation",
    on_entry=(StopServos(), SetGravity(0.0), AddTopWallIfNone(), DampGravity(True),
              ServoWalls("sigma_confining", CONSOLIDATED_WALLS)),
    control=(ServoWalls("sigma_confining", CONSOLIDATED_WALLS),),
    until=(WallStressesOnTarget("sigma_confining", CONSOLIDATED_WALLS),),
    export="consolidated", steady_energy=ContactEnergy("sigma_confining"))
SHEAR = Phase(
    "shear", on_entry=(StopServos(("top",)), ServoWalls("sigma_confining", SIDE_WALLS, SERVO_RATE_SPEED),
                       StartShear()),
    control=(ServoWalls("sigma_confining", SIDE_WALLS, SERVO_RATE_SPEED),), until=(AxialStrainReached(),),
    needs_steady=False, steady_energy=ContactEnergy("sigma_confining"))


def biaxial_phases(p: dict) -> tuple:
    """The method's preparation (packing's phases up to its first export), then consolidation and shear."""
    prep = []
    for ph in packing_phases(dict(p, equilibrium="whole_force")):
        prep.append(ph)
        if ph.export:
            break
    return tuple(prep) + (CONSOLIDATION, SHEAR)


#: the deposited sample is about 0.7*sqrt(n) mean diameters high and 1.5*sqrt(n) wide (packing's box)
SMALLEST = Smallest(100, "sin(phi) is the stress ratio of a sample sheared between walls, and 100 disks make a "
                            "sample about 7 mean diameters high and 15 wide; in a smaller one a few grains and "
                            "the walls carry the shear, not a granular assembly")
#: the largest inertial number a biaxial shear may start with: quasi-static below it
INERTIAL_NUMBER_MAX = 1.0e-3

PARAMETERS = METHOD_PARAMETERS + (
    Param("sigma_confining", 1.0e5, "N/m", "confining stress sigma_3 of the side walls", "must be > 0",
          lambda p: p["sigma_confining"] > 0),
    Param("strain_rate", 1.0, "1/s", "axial strain rate of the shear (inertial number about 1.5e-4)", "must be > 0",
          lambda p: p["strain_rate"] > 0),
    Param("axial_strain_max", 0.3, "-", "axial strain at which the shear ends", "must lie in (0, 0.9)",
          lambda p: 0 < p["axial_strain_max"] < 0.9),
)


def check(p: dict) -> None:
    """The preparation's checks (packing's), then a shear that is quasi-static and ends in time."""
    check_preparation(p)
    d_mean = diameter_of(p)
    inertial = p["strain_rate"] * d_mean * math.sqrt(p["areal_density"] / p["sigma_confining"])
    if inertial > INERTIAL_NUMBER_MAX:
        raise ParameterError(f"parameter strain_rate={p['strain_rate']!r} shears at an inertial number "
                             f"{inertial:.2g} > {INERTIAL_NUMBER_MAX:g} (strain_rate*d_mean*sqrt(areal_density/"
                             f"sigma_confining)): not quasi-static; lower it below "
                             f"{p['strain_rate'] * INERTIAL_NUMBER_MAX / inertial:.3g} 1/s")
    if p["axial_strain_max"] / p["strain_rate"] >= p["max_phase_time"]:
        raise ParameterError(f"parameter strain_rate={p['strain_rate']!r} takes "
                             f"{p['axial_strain_max'] / p['strain_rate']:.3g} s to reach axial_strain_max="
                             f"{p['axial_strain_max']!r}, beyond max_phase_time={p['max_phase_time']!r} s; "
                             f"raise the rate or max_phase_time")


BIAXIAL = Scenario("biaxial", build=box_of_disks, phases=biaxial_phases, smallest=SMALLEST,
                      geometry=box_geometry, check=check, parameters=PARAMETERS,
                      measure=shear_sample, summarize=shear_summary)
