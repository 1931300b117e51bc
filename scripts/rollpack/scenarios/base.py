"""The rough base that repose's heap and avalanche's tilted layer stand on, and what builds on it.

The base is one row of blocked disks (diameters uniform in [d_min, d_max], from a random stream of
their own, so the run's placement is its seed's) resting on y = 0 side by side from x = 0, each a
gap of BASE_GAP*d_min from the next: no disk passes between them, and blocked disks that do not
overlap carry no contact between themselves. A row of disks rather than a wall because a
frictionless flat floor (the engines' walls) would let a heap spread or a layer slide without
limit. A scenario on the base declares its geometry (Scenario.geometry) as a dict with at least the
base's disks (x, y, r [m]) and the placement box's height (placement_height [m]); the run carries
it as ``run.geometry``.
"""
from __future__ import annotations

import math

import numpy as np

from .. import engines
from ..assembly import small_fraction_of
from ..placement import number_by_column, place_disks
from .phases import lifting_energy

#: volume fraction assumed for the settled column when sizing it (the study's deposits: 0.77 to 0.84)
COLUMN_NU = 0.8
#: filling of the box the column is placed in: the packing's (0.46), which random addition reaches quickly
PLACEMENT_FILLING = 0.46
#: gap between neighbouring base disks, in units of d_min: far too narrow for a disk, wide enough that
#: the blocked disks never overlap (no contact, no force between two parts of the boundary)
BASE_GAP = 1e-6
#: the base's diameters come from a random stream of their own, (seed, BASE_STREAM)
BASE_STREAM = 1


def base_row(p: dict, length: float) -> tuple[np.ndarray, np.ndarray]:
    """The rough base (module docstring): centres x and radii r [m] of disks side by side from x = 0,
    BASE_GAP*d_min apart, diameters uniform in [d_min, d_max] from the stream (seed, BASE_STREAM), up to
    the first disk that reaches `length` [m]. Their centres are at y = r (bottoms on y = 0)."""
    gap = BASE_GAP * p["d_min"]
    rng = np.random.default_rng([p["seed"], BASE_STREAM])
    size, frac = int(length / p["d_min"]) + 2, small_fraction_of(p)
    if frac is None:
        r = 0.5 * rng.uniform(p["d_min"], p["d_max"], size=size)
    else:  # bidisperse: each base disk small with the number fraction's probability
        r = 0.5 * np.where(rng.random(size) < frac, p["d_min"], p["d_max"])
    x = np.empty(len(r))
    x[0] = gap + r[0]
    for k in range(1, len(r)):
        x[k] = x[k - 1] + r[k - 1] + gap + r[k]
    last = int(np.argmax(x + r >= length))  # the first disk that reaches the base's length
    return x[:last + 1], r[:last + 1]


def disks_on_base(run, lay: dict, width: float, above: float, right_wall: float):
    """The started engine of a build on a rough base: the run's n disks placed at random (the packing's
    placement, numbered by column) in a box `width` [m] wide and lay["placement_height"] high whose
    bottom is at y = `above` [m], then the base's disks (lay's x, y, r: ids n..), blocked; a left
    wall at x = 0 and a right one at `right_wall` [m]."""
    p = run.p
    x, y, r = place_disks(p["n"], width, lay["placement_height"], p["d_min"], p["d_max"], p["seed"],
                          small_fraction=small_fraction_of(p))
    x, y, r = number_by_column(x, y, r, 2 * p["d_max"])
    eng = engines.create(p["engine"], run.model, run.dynamics, **engines.engine_options(p["engine"], p))
    eng.add_disks(np.concatenate([x, lay["x"]]), np.concatenate([y + above, lay["y"]]), np.concatenate([r, lay["r"]]))
    eng.add_wall("left", 0.0)
    eng.add_wall("right", right_wall)
    eng.start()
    eng.set_blocked(np.arange(p["n"], p["n"] + len(lay["r"])))
    return eng


def base_energy(run) -> float:
    """The steady test's kinetic-energy bound [J per disk]: lifting_energy, scaled by n/(n + base).
    The driver divides the motion energy by every disk, the base's included; the base never moves,
    so without the scaling a longer base would make the same heap look stiller."""
    n = run.p["n"]
    return lifting_energy(run) * n / (n + len(run.geometry["r"]))


def fill_time(run) -> float:
    """The time [s] a disk at the top of the placement box needs to land: sqrt(2H/g)."""
    return math.sqrt(2 * run.geometry["placement_height"] / max(run.p["gravity"], 1e-12))
