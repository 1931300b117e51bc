"""The avalanche angle of a tilted box (scenario ``avalanche``): a
layer of the run's disks, deposited flat on a rough base between two walls, is tilted slowly until
it avalanches; the tilt it avalanches at, and the slope its surface comes to rest at, are what
post-processing measures (postproc/avalanche.py).

The box is not rotated: gravity is. A box tilted by t (its floor descending towards +x) feels
gravity g*cos(t) along -y and g*sin(t) along +x in its own frame (engine.set_gravity(g, gx)), with
the walls, the base and every coordinate where they were. Both engines integrate the x component
as they do the y one (the damping rule included), so the tilted box is the same law in the same
box frame.

What is built (:func:`layer_of_disks`), SI units:

* **the base**: repose's rough base (rollpack.scenarios.base.base_row: blocked disks side by side) across
  the whole floor, from the left wall at x = 0 to the right wall just beyond its last disk. A
  frictionless flat floor (the engines' walls) would let the whole layer slide at any tilt;
* **the layer**: the run's n disks placed at random (rollpack.placement, the packing's placement,
  filling PLACEMENT_FILLING) above the base between the walls. The box is layer_aspect times as
  wide as the settled layer (at volume fraction COLUMN_NU) is high. Ids 0..n-1 are the layer's
  disks (numbered by column), n.. the base's, left to right. No top wall.

The phases (:func:`avalanche_phases`):

    fill -> fill_equilibrium -> [export layer/] -> tilt -> avalanche -> avalanche_equilibrium -> [final export]

* fill, fill_equilibrium: as repose's column (gravity on, the study's damping sparing gravity,
  then the whole force damped: static equilibrium);
* tilt: the whole force damped, as in the equilibrium phases (the run's ``damping``: under the
  study's 0.2 a slowly tilted layer creeps with the box instead of avalanching, under 0.02 it
  avalanches; docs/manual/scenarios/avalanche.md); the tilt t = tilt_rate*(time in the phase),
  set after every history sample (:class:`TiltGravity`: gravity steps by tilt_rate*sample_interval,
  0.02 deg by default); ends, without the steady test, once the layer has avalanched
  (:class:`Avalanched`): its surface's angle to the horizontal has fallen more than
  avalanche_drop [deg] below the steepest it stood at so far in the tilt. Until the layer
  fails its surface turns with the box, the angle following the tilt; an avalanche carries
  disks down the slope and the angle falls. An end on the surface's angle rather than on the
  kinetic energy, since a layer between two walls fails by slips and creep whose energy is
  no sharp signal (a 300-disk layer at mu = 0.5 showed precursors at 1e-4 m*g*d per disk at a
  tilt of 8 deg and its failure at no more than 1e-3);
* avalanche: the tilt held where it was, the study's flowing rule (damping spares gravity), until
  steady; avalanche_equilibrium: the whole force damped, until steady. Exported at the end.
  With equilibrium=none: fill (exported to layer/), tilt and avalanche, damping sparing gravity.

History samples (:func:`layer_sample`) carry ``tilt_deg`` (from the engine's gravity, so a resumed
run reads what the engine has) and ``surface_angle_deg`` (:func:`surface_angle`: a coarse
two-window estimate, the end condition's); post-processing takes the avalanche angle from them,
and fits the surface at rest itself (postproc/avalanche.py).

Parameters only this scenario reads (:data:`PARAMETERS`): ``tilt_rate`` [deg/s] (default 10:
the tilt moves by 0.1 deg in the time sqrt(d/g) ~ 0.01 s a disk needs to fall its own diameter,
quasi-static), ``layer_aspect`` (box width over layer height, default 4) and ``avalanche_drop``
[deg] (default 1).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from .. import snapshot as snap
from ..surface import highest_in_columns
from ..assembly import disk_area_of
from ..parameter import Param, ParameterError
from .base import BASE_GAP, COLUMN_NU, PLACEMENT_FILLING, base_energy, base_row, disks_on_base, fill_time
from .phases import DampGravity, Phase, Scenario, Smallest

#: the steepest tilt [deg] the tilt phase must be able to reach within max_phase_time
TILT_REACH_DEG = 45.0
#: surface_angle's windows: the columns of d_max whose centres lie in [a, b] and [1 - b, 1 - a] of the box's
#: width (clear of the walls, which hold the surface next to them)
SURFACE_WINDOW = (0.1, 0.35)


def layer_geometry(p: dict) -> dict:
    """The box and layer the parameters ask for [m]: the layer's expected settled height (at
    COLUMN_NU, above the base) and the box's width (layer_aspect times it)."""
    area = p["n"] * disk_area_of(p)
    height = math.sqrt(area / (COLUMN_NU * p["layer_aspect"]))
    return dict(height=height, width=p["layer_aspect"] * height)


#: the fewest columns of d_max each SURFACE_WINDOW must hold for its mean top to be a point of the surface
WINDOW_COLUMNS = 2


def smallest_layer(p: dict) -> int:
    """The fewest disks whose layer (layer_geometry: a box sqrt(layer_aspect*area/COLUMN_NU) wide) gives
    each SURFACE_WINDOW WINDOW_COLUMNS columns of d_max."""
    width = WINDOW_COLUMNS * p["d_max"] / (SURFACE_WINDOW[1] - SURFACE_WINDOW[0])
    return math.ceil(width ** 2 * COLUMN_NU / (p["layer_aspect"] * disk_area_of(p)))


SMALLEST = Smallest(smallest_layer, f"the surface angle is the slope between two windows, each a quarter of the box "
                                    f"wide, which must hold at least {WINDOW_COLUMNS} columns of the largest disk; "
                                    f"fewer disks (at this layer_aspect, d_min and d_max) make a box too narrow")


def check(p: dict) -> None:
    """Refuse, before anything runs, a layer thinner than two of the largest disks and a tilt too
    slow to reach TILT_REACH_DEG within max_phase_time; each message names the parameters."""
    g = layer_geometry(p)
    if g["height"] < 2 * p["d_max"]:
        raise ParameterError(f"parameter layer_aspect={p['layer_aspect']!r} spreads the n={p['n']} disks into a "
                             f"layer {g['height']:.3g} m high, lower than two of the largest disks (2*d_max = "
                             f"{2 * p['d_max']:.4g} m): lower layer_aspect or add disks")
    reach = p["tilt_rate"] * p["max_phase_time"]
    if reach < TILT_REACH_DEG:
        raise ParameterError(f"parameter tilt_rate={p['tilt_rate']!r} deg/s tilts the box only {reach:.3g} deg within "
                             f"max_phase_time={p['max_phase_time']!r} s, less than {TILT_REACH_DEG:g} deg: raise "
                             f"tilt_rate or max_phase_time")


def layout(p: dict) -> dict:
    """The base and the walls, a pure function of the parameters: the base disks' centres x, y and
    radii r [m], the right wall's x (just beyond the last base disk), the base's mean top and
    highest top, and the height of the box the layer is placed in."""
    g = layer_geometry(p)
    x, r = base_row(p, g["width"])
    area = p["n"] * disk_area_of(p)
    right = float(x[-1] + r[-1] + BASE_GAP * p["d_min"])
    return dict(x=x, y=r.copy(), r=r, right_x=right, base_top=float(np.mean(2 * r)), base_highest=float(np.max(2 * r)),
                placement_height=max(area / (PLACEMENT_FILLING * right), 2 * p["d_max"]))


def layer_of_disks(run):
    """Build step: the base (blocked), the layer's disks above it, the two walls; the started engine."""
    p, lay = run.p, run.geometry
    t0 = time.time()
    # every layer disk above every base disk
    eng = disks_on_base(run, lay, lay["right_x"], lay["base_highest"], lay["right_x"])
    run.log(f"placed {p['n']} disks in a {lay['right_x'] * 1e3:.1f} x {lay['placement_height'] * 1e3:.1f} mm box "
            f"on a base of {len(lay['r'])} disks in {time.time() - t0:.1f} s")
    return eng


def tilt_deg(s) -> float:
    """The box's tilt [deg] in snapshot `s`: the angle of its gravity from -y, towards +x."""
    g = s.gravity if s.gravity is not None else 0.0
    return math.degrees(math.atan2(s.gravity_x, g)) if (g or s.gravity_x) else 0.0


@dataclass(frozen=True)
class TiltGravity:
    """A control (after every sample): gravity of magnitude p[gravity] tilted by
    t = tilt_rate*(time since the phase began) [deg] towards +x. Keeps no state of its own: t is a
    function of the engine's time, and the gravity the engine has is checkpointed."""

    def apply(self, run, m: dict | None = None) -> None:
        t = math.radians(run.p["tilt_rate"]) * (run.engine.time - run.state["phase_t0"])
        g = run.p["gravity"]
        run.engine.set_gravity(g * math.cos(t), g * math.sin(t))


@dataclass(frozen=True)
class RecordLayer:
    """Entry action of the tilt: the settled layer's height above the base's mean top [m], kept in
    the run's state (and so its checkpoint) for the summary."""

    def apply(self, run) -> None:
        s = run.engine.snapshot(contacts=False)
        b, h = s.bodies, _layer(run, s)
        run.state["layer"] = dict(height=float(np.max((b["y"] + b["radius"])[h])) - run.geometry["base_top"])


def _layer(run, s) -> np.ndarray:
    """Mask of the layer's disks (the first n) in snapshot `s`."""
    m = np.zeros(s.n_disks, dtype=bool)
    m[:run.p["n"]] = True
    return m


def surface_angle(run, s) -> float:
    """The angle [deg] of the layer's free surface to the horizontal in snapshot `s`: the tilt minus
    the slope, in the box's frame, of the line through two points, each the mean (x, top) of the
    highest disk top in every column of d_max in one SURFACE_WINDOW. Coarse, but the same every sample,
    which is all the end condition needs."""
    b, h = s.bodies, _layer(run, s)
    x, top = b["x"][h], (b["y"] + b["radius"])[h]
    d, width = run.p["d_max"], run.geometry["right_x"]
    cols, first = highest_in_columns(x, top, d, 0.0)
    tops, xc = top[first], (cols + 0.5) * d
    lo, hi = SURFACE_WINDOW
    left = (xc >= lo * width) & (xc <= hi * width)
    right = (xc >= (1 - hi) * width) & (xc <= (1 - lo) * width)
    if not left.any() or not right.any():
        return math.nan
    slope = (np.mean(tops[right]) - np.mean(tops[left])) / (np.mean(xc[right]) - np.mean(xc[left]))
    return tilt_deg(s) - math.degrees(math.atan(slope))


@dataclass(frozen=True)
class Avalanched:
    """The surface's angle to the horizontal more than avalanche_drop [deg] below the steepest of the
    tilt phase so far (its samples in the run's history, which the checkpoint carries)."""
    off = "no avalanche yet"

    def holds(self, run, m: dict) -> bool:
        steepest = max((h["surface_angle_deg"] for h in run.state["history"]
                        if h["phase"] == "tilt" and math.isfinite(h["surface_angle_deg"])), default=math.nan)
        return math.isfinite(steepest) and steepest - m["surface_angle_deg"] > run.p["avalanche_drop"]


def layer_sample(run, s) -> dict:
    """One history sample: the layer's volume fraction over its bounding box (a proxy for the steady
    test, as repose's), Z, kinetic energy [J] (the blocked base is at rest), unbalanced force with
    the tilted gravity, the tilt [deg] and the layer's top [m]."""
    b, h = s.bodies, _layer(run, s)
    x, y, r = b["x"][h], b["y"][h], b["radius"][h]
    left, right, bottom, top = (float(np.min(x - r)), float(np.max(x + r)), float(np.min(y - r)),
                                float(np.max(y + r)))
    g = run.p["gravity"] if s.gravity is None else s.gravity
    return dict(step=s.iter, time=s.time, phase=run.state["phase"],
                volume_fraction=snap.volume_fraction(s, (right - left) * (top - bottom)),
                coordination_number=snap.coordination_number(s), kinetic_energy=snap.kinetic_energy(s),
                unbalanced_force=snap.unbalanced_force(s, g, s.gravity_x), tilt_deg=tilt_deg(s),
                surface_angle_deg=surface_angle(run, s), top_y=top)


def layer_summary(run, m: dict, s) -> dict:
    """The measured part of the summary of an exported state (the flat layer, or the avalanched one)."""
    lay, n = run.geometry, run.p["n"]
    layer = run.state.get("layer")
    return dict(n_particles=s.n_disks, n_layer=n, n_base=len(lay["r"]), base_ids=list(range(n, n + len(lay["r"]))),
                box_width=lay["right_x"], base_top_y=lay["base_top"], tilt_deg=tilt_deg(s),
                layer_height=layer["height"] if layer else m["top_y"] - lay["base_top"],
                volume_fraction=m["volume_fraction"], coordination_number=m["coordination_number"],
                surface_angle_deg=m["surface_angle_deg"],
                volume_fraction_note="the layer's disks' area over their bounding box: the steady test's proxy, "
                                     "not a packing fraction")


FILL = Phase("fill", on_entry=(DampGravity(False),), lasts_at_least=fill_time, steady_energy=base_energy)
FILL_EQUILIBRIUM = Phase("fill_equilibrium", on_entry=(DampGravity(True),), export="layer", steady_energy=base_energy)
TILT = Phase("tilt", on_entry=(RecordLayer(), DampGravity(True)), control=(TiltGravity(),), until=(Avalanched(),),
             needs_steady=False, steady_energy=base_energy)
FLOW = Phase("avalanche", on_entry=(DampGravity(False),), steady_energy=base_energy)
AVALANCHE_EQUILIBRIUM = Phase("avalanche_equilibrium", on_entry=(DampGravity(True),), steady_energy=base_energy)


def avalanche_phases(p: dict) -> tuple:
    if p["equilibrium"] == "none":
        return (replace(FILL, export="layer"), replace(TILT, on_entry=(RecordLayer(), DampGravity(False))),
                FLOW)
    return FILL, FILL_EQUILIBRIUM, TILT, FLOW, AVALANCHE_EQUILIBRIUM


PARAMETERS = (
    Param("tilt_rate", 10.0, "deg/s", "how fast the box tilts", "must be > 0 [deg/s]", lambda p: p["tilt_rate"] > 0),
    Param("layer_aspect", 4.0, "-", "box width over the settled layer's height", "must be > 0",
          lambda p: p["layer_aspect"] > 0),
    Param("avalanche_drop", 1.0, "deg", "the tilt ends (the layer has avalanched) when its surface's angle to the "
          "horizontal is this far below the steepest it stood at", "must be > 0 [deg]",
          lambda p: p["avalanche_drop"] > 0),
)
AVALANCHE = Scenario("avalanche", build=layer_of_disks, phases=avalanche_phases, smallest=SMALLEST, geometry=layout,
                     check=check, parameters=PARAMETERS, measure=layer_sample, summarize=layer_summary)
