"""The angle of repose (scenario ``repose``): a column of the run's disks, deposited
behind a gate on a rough base, collapses when the gate is removed, and the heap it leaves at rest
has a free surface whose slope post-processing measures (postproc/repose.py).

What is built (:func:`heap_of_disks`), SI units:

* **the base**: one row of blocked disks (diameters uniform in [d_min, d_max], seeded by a random
  stream of their own so the column's placement is the seed's) resting on y = 0 side by side from
  the left wall at x = 0 to ``base_length``, each a gap of BASE_GAP*d_min from the next: no disk
  passes between them, and blocked disks that do not overlap carry no contact between themselves.
  A row of disks rather than a wall because a frictionless flat floor (the engines' walls) would
  let a heap spread without limit; the base's bumps are the roughness that holds its toe. There is
  no floor beyond it: a disk that runs off its far end falls, and is caught (below);
* **the column**: the run's n disks placed at random (rollpack.placement, the packing's placement,
  filling PLACEMENT_FILLING) in a box above the base between the left wall and the gate, a right
  wall at the first gap between base disks at or beyond ``column_width`` (so no base disk straddles
  it). Ids 0..n-1 are the column's disks (numbered by column, as the packing's), n.. the base's,
  left to right.

The phases (:func:`repose_phases`):

    fill -> fill_equilibrium -> [export column/] -> collapse -> collapse_equilibrium -> [final export]

* fill: gravity on, the study's deposition damping (sparing gravity), until steady;
* fill_equilibrium: the whole force damped, until steady (true static equilibrium, as the
  packing's deposition_equilibrium); the column is exported to ``column/``;
* collapse: the gate is removed (RemoveWall("right")) and the damping spares gravity again, as in
  the deposition the study's law flows with; until steady;
* collapse_equilibrium: the whole force damped, until steady: the heap in static equilibrium,
  whose surface is measured. Damping that spares gravity holds a disk with up to 20 % of its
  contact forces unbalanced, enough to keep a slope steeper than the contacts alone would.
  With equilibrium=none there are no *_equilibrium phases (the column exported at the end of fill).

During both collapse phases a control (:class:`CatchStrays`) blocks, after every sample, every
free disk whose centre passed the base's far end or fell below the base (below its lowest disk's
centre, where no disk resting on the base ever is): a disk off the base would otherwise fall or
roll away for ever, and the native engine's neighbour grid spans every disk, so one disk falling
for seconds would stretch it over metres. Caught disks stay where they were caught, are counted
(history ``caught_disks``, summary ``n_caught``, ``caught_ids``) and are not part of the heap.

Parameters only this scenario reads (:data:`PARAMETERS`): ``column_width`` [m] (negative: the
width at which the settled column, at volume fraction COLUMN_NU, stands -column_width times as
high as wide; default -2) and ``base_length`` [m] (negative: that multiple of the shortest base
accepted; default -1). A base shorter than column_width + H/tan(MIN_REPOSE_DEG), H the column's
height, is refused before anything runs (:func:`check`): a heap whose surface never rises, stands
no higher than the column did and slopes at least MIN_REPOSE_DEG beyond the column's width holds
the column's area only within that length, so a base that long holds any heap of at least that
angle (and disks that run further are caught and counted, not lost).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from .. import snapshot as snap
from ..assembly import disk_area_of
from ..parameter import Param, ParameterError
from .base import BASE_GAP, COLUMN_NU, PLACEMENT_FILLING, base_energy, base_row, disks_on_base, fill_time
from .phases import DampGravity, Phase, RemoveWall, Scenario, Smallest

#: the smallest angle of repose [deg] the base must hold a heap of (frictionless disks go below it)
MIN_REPOSE_DEG = 10.0


def column_geometry(p: dict) -> dict:
    """The column and base the parameters ask for [m]: width, expected settled height (at COLUMN_NU,
    above the base), the shortest base accepted (width + height/tan(MIN_REPOSE_DEG)) and base_length."""
    area = p["n"] * disk_area_of(p)
    cw = p["column_width"]
    width = cw if cw > 0 else math.sqrt(area / (COLUMN_NU * -cw))
    height = area / (COLUMN_NU * width)
    shortest = width + height / math.tan(math.radians(MIN_REPOSE_DEG))
    bl = p["base_length"]
    return dict(width=width, height=height, shortest_base=shortest, base_length=bl if bl > 0 else -bl * shortest)


def check(p: dict) -> None:
    """Refuse, before anything runs, a column too narrow or too low to be a column, and a base too
    short to hold the heap (module docstring); each message names the parameters."""
    g = column_geometry(p)
    cw = f"column_width={p['column_width']!r} ({g['width']:.4g} m)"
    if g["width"] < 2 * p["d_max"]:
        raise ParameterError(f"parameter {cw} is narrower than two of the largest disks (2*d_max = "
                             f"{2 * p['d_max']:.4g} m): widen the column")
    if g["height"] < 2 * p["d_max"]:
        raise ParameterError(f"parameter {cw} leaves the n={p['n']} disks a column {g['height']:.3g} m high, "
                             f"lower than two of the largest disks (2*d_max = {2 * p['d_max']:.4g} m): "
                             f"narrow the column or add disks")
    if g["base_length"] < g["shortest_base"]:
        raise ParameterError(f"parameter base_length={p['base_length']!r} ({g['base_length']:.4g} m) is too short "
                             f"for the heap of a column of {cw} and height {g['height']:.4g} m: a heap of "
                             f"{MIN_REPOSE_DEG:g} deg needs {g['shortest_base']:.4g} m (column_width + "
                             f"height/tan {MIN_REPOSE_DEG:g} deg); lengthen the base or narrow the column")


def layout(p: dict) -> dict:
    """The base and the gate, a pure function of the parameters (the build, the controls and the
    steady bound all read it, before and after a resume): the base disks' centres x, y and radii r
    [m] (bottoms on y = 0, left to right), the gate's x (the first gap at or beyond the column's
    width), the base's far end (its last disk's right edge), its lowest centre, its mean top, and the
    height of the box the column is placed in."""
    g = column_geometry(p)
    gap = BASE_GAP * p["d_min"]
    x, r = base_row(p, g["base_length"])
    gaps = x[:-1] + r[:-1] + 0.5 * gap
    gate = float(gaps[np.argmax(gaps >= g["width"])])
    area = p["n"] * disk_area_of(p)
    return dict(x=x, y=r.copy(), r=r, gate_x=gate, base_end_x=float(x[-1] + r[-1]),
                base_lowest_centre=float(np.min(r)), base_top=float(np.mean(2 * r)),
                under_column_top=float(np.max(2 * r[x - r < gate])),
                placement_height=max(area / (PLACEMENT_FILLING * gate), 2 * p["d_max"]))


def heap_of_disks(run):
    """Build step: the base (blocked), the column above it, the left wall and the gate; returns the
    started engine."""
    p, lay = run.p, run.geometry
    t0 = time.time()
    eng = disks_on_base(run, lay, lay["gate_x"], lay["under_column_top"], lay["gate_x"])
    run.log(f"placed {p['n']} disks in a {lay['gate_x'] * 1e3:.1f} x {lay['placement_height'] * 1e3:.1f} mm column "
            f"on a base of {len(lay['r'])} disks, {lay['base_end_x'] * 1e3:.1f} mm long, in {time.time() - t0:.1f} s")
    return eng


def _heap(run, s) -> np.ndarray:
    """Mask of the heap's disks in snapshot `s`: the column's disks not caught (free)."""
    free = ~np.asarray(s.bodies["blocked"], dtype=bool)
    free[run.p["n"]:] = False
    return free


def _extent(run, s) -> tuple[float, float, float, float]:
    """(left, right, bottom, top) [m] of the heap's disks: the bounding box of their edges."""
    b, h = s.bodies, _heap(run, s)
    x, y, r = b["x"][h], b["y"][h], b["radius"][h]
    return float(np.min(x - r)), float(np.max(x + r)), float(np.min(y - r)), float(np.max(y + r))


def _caught(run, s) -> np.ndarray:
    """Ids of the column's disks that were caught (blocked: the base's disks are the others)."""
    return np.flatnonzero(np.asarray(s.bodies["blocked"], dtype=bool)[:run.p["n"]])


@dataclass(frozen=True)
class CatchStrays:
    """A control (after every sample): every free disk whose centre is past the base's far end, or
    below its lowest disk's centre, is blocked where it is. Keeps no state of its own: the caught
    disks are the engine's blocked flags (checkpointed), so a resumed run catches the same disks."""

    def apply(self, run, m: dict | None = None) -> None:
        lay, b = run.geometry, run.engine.snapshot(contacts=False).bodies
        off = (b["x"] > lay["base_end_x"]) | (b["y"] < lay["base_lowest_centre"])
        stray = np.flatnonzero(off & ~np.asarray(b["blocked"], dtype=bool))
        if len(stray):
            run.engine.set_blocked(stray)


@dataclass(frozen=True)
class RecordColumn:
    """Entry action of the collapse (before the gate goes): the settled column's height above the
    base's mean top and its width [m], kept in the run's state (and so its checkpoint) for the summary."""

    def apply(self, run) -> None:
        s = run.engine.snapshot(contacts=False)
        left, right, _, top = _extent(run, s)
        run.state["column"] = dict(height=top - run.geometry["base_top"], width=right - left)


def collapse_time(run) -> float:
    """The time [s] the column's top needs to fall its own height: a lower bound of the collapse."""
    return math.sqrt(2 * column_geometry(run.p)["height"] / max(run.p["gravity"], 1e-12))


def heap_sample(run, s) -> dict:
    """One history sample of snapshot `s`: the heap's disks (the column's, not caught) only.
    volume_fraction is their area over their bounding box's (width and height of _extent): a proxy
    for the steady test (it stops changing when the heap stops), not a packing fraction; top_y and
    toe_x are that box's top and right edge [m]; caught_disks the disks caught so far."""
    left, right, bottom, top = _extent(run, s)
    return dict(step=s.iter, time=s.time, phase=run.state["phase"],
                # the free disks are the heap's: the base and the caught disks are blocked
                volume_fraction=snap.volume_fraction(s, (right - left) * (top - bottom)),
                coordination_number=snap.coordination_number(s), kinetic_energy=snap.kinetic_energy(s),
                unbalanced_force=snap.unbalanced_force(s, run.p["gravity"] if s.gravity is None else s.gravity),
                top_y=top, toe_x=right, caught_disks=int(len(_caught(run, s))))


def heap_summary(run, m: dict, s) -> dict:
    """The measured part of the summary of an exported state (the column, or the heap)."""
    lay, n = run.geometry, run.p["n"]
    left, right, bottom, top = _extent(run, s)
    caught = _caught(run, s)
    column = run.state.get("column")
    return dict(n_particles=s.n_disks, n_heap=n, n_base=len(lay["r"]), base_ids=list(range(n, n + len(lay["r"]))),
                n_caught=len(caught), caught_ids=[int(i) for i in caught],
                width=right - left, height=top - bottom,
                volume_fraction=m["volume_fraction"], coordination_number=m["coordination_number"],
                heap_top_y=top, base_top_y=lay["base_top"], heap_height=top - lay["base_top"], toe_x=right,
                gate_x=lay["gate_x"], base_end_x=lay["base_end_x"],
                runout=right - lay["gate_x"],
                column_height=column["height"] if column else top - lay["base_top"],
                heap_held=bool(len(caught) == 0 and right < lay["base_end_x"]),
                volume_fraction_note="the heap's disks' area over their bounding box (width x height): "
                                     "the steady test's proxy, not a packing fraction",
                coordination_number_note="particle contacts per free disk (the base's count for the free "
                                         "end); rattler-free Z is post-processing's")


FILL = Phase("fill", on_entry=(DampGravity(False),), lasts_at_least=fill_time, steady_energy=base_energy)
FILL_EQUILIBRIUM = Phase("fill_equilibrium", on_entry=(DampGravity(True),), export="column",
                         steady_energy=base_energy)
COLLAPSE = Phase("collapse", on_entry=(RecordColumn(), RemoveWall("right"), DampGravity(False)),
                 control=(CatchStrays(),), lasts_at_least=collapse_time, steady_energy=base_energy)
COLLAPSE_EQUILIBRIUM = Phase("collapse_equilibrium", on_entry=(DampGravity(True),), control=(CatchStrays(),),
                             steady_energy=base_energy)


def repose_phases(p: dict) -> tuple:
    if p["equilibrium"] == "none":
        return replace(FILL, export="column"), COLLAPSE
    return FILL, FILL_EQUILIBRIUM, COLLAPSE, COLLAPSE_EQUILIBRIUM


#: a heap of 30 disks at 20 deg stands about 3 mean diameters high
SMALLEST = Smallest(30, "the angle is a line fit to the heap's free surface, and 30 disks make a heap about 3 "
                        "mean diameters high, the fewest whose slope spans more than one grain")
PARAMETERS = (
    Param("column_width", -2.0, "m", "width of the column the heap collapses from; negative: the width at which "
          "the settled column stands -column_width times as high as it is wide", "must be nonzero",
          lambda p: p["column_width"] != 0),
    Param("base_length", -1.0, "m", "length of the rough base the heap spreads on; negative: that multiple of the "
          "shortest base accepted (column_geometry)", "must be nonzero", lambda p: p["base_length"] != 0),
)
REPOSE = Scenario("repose", build=heap_of_disks, phases=repose_phases, smallest=SMALLEST, geometry=layout,
                  check=check, parameters=PARAMETERS, measure=heap_sample, summarize=heap_summary)
