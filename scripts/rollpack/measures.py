"""What a run of disks in a box measures: one history sample, and the measured part of
its summary. SI units: stresses in N/m (force per unit length of wall), energies in J.

Every measure is computed from the engine's snapshot (rollpack.snapshot), never asked
of the engine, so both engines are measured alike. A scenario names these functions as
what it measures (rollpack.scenarios); the driver (rollpack.protocol) only records them.
"""
from __future__ import annotations

import numpy as np

from . import snapshot as snap

#: each wall's axis (0: x, 1: y): the component of its force that the disks push it with
WALL_AXES = {"bottom": 1, "left": 0, "right": 0, "top": 1}


def box_extent(s) -> tuple[float, float, float]:
    """(width, height, top) [m] of the box in snapshot `s`: the width between the side walls
    where they are now (they move under an isotropic servo), the height from the floor to the
    top wall when there is one, else to the highest free disk's top (a parked reservoir above
    the packing is not part of it), and that top's y."""
    walls = s.wall_positions()
    if "top" in walls:
        return walls["right"] - walls["left"], walls["top"] - walls["bottom"], walls["top"]
    free = s.free()
    tops = s.bodies["y"] + s.bodies["radius"]
    top = float(np.max(tops if free is None else tops[free]))
    return walls["right"] - walls["left"], top - walls["bottom"], top


def wall_spans(s) -> dict:
    """Each wall's span [m] in snapshot `s`: bottom and top the box's width, left and right its
    height (box_extent)."""
    width, height, _ = box_extent(s)
    return dict(bottom=width, top=width, left=height, right=height)


def wall_stress(s, *walls: str) -> float:
    """The stress [N/m] the disks exert on `walls` of snapshot `s` taken together: their forces
    along their axes summed over their spans summed (NaN without a span). One wall's is its force
    over its span (the isotropic phase's targets); the top wall's is sigma_v; the left and right
    walls' together is sigma_h, their mean force over the height (summed spans rather than a mean
    of two stresses: the same rounding as the mean force). Forces count as magnitudes: contacts
    only push, so that is each wall's push along its outward normal."""
    spans = wall_spans(s)
    force = sum(abs(s.walls[w]["fy" if WALL_AXES[w] else "fx"]) for w in walls)
    span = sum(spans[w] for w in walls)
    return force / span if span > 0 else float("nan")


def box_sample(run, s) -> dict:
    """One history sample of snapshot `s` of `run` (a rollpack.protocol.Protocol), in the box
    of box_extent."""
    x, y = s.bodies["x"], s.bodies["y"]
    walls = s.wall_positions()
    width, height, top = box_extent(s)
    sv = wall_stress(s, "top") if "top" in s.walls else 0.0
    sh = wall_stress(s, "left", "right")
    # a free disk whose centre left the box has gone through a wall
    out = (x < walls["left"]) | (x > walls["right"]) | (y < walls["bottom"]) | (y > top)
    free = s.free()
    outside = int(np.count_nonzero(out if free is None else out & free))
    run.state["max_outside"] = max(run.state.get("max_outside", 0), outside)
    m = dict(step=s.iter, time=s.time, phase=run.state["phase"],
             volume_fraction=snap.volume_fraction(s, width * height),
             coordination_number=snap.coordination_number(s), sigma_v=sv, sigma_h=sh,
             kinetic_energy=snap.kinetic_energy(s),
             unbalanced_force=snap.unbalanced_force(s, run.p["gravity"] if s.gravity is None else s.gravity),
             top_y=top)
    if free is not None:  # only while some disk is blocked (a reservoir, a base): the others' measures are unchanged
        m["blocked_disks"] = int(np.count_nonzero(~free))
    return m


def box_summary(run, m: dict, s) -> dict:
    """The measured part of the summary of an exported state: sample `m` of snapshot `s`."""
    sv, sh = m["sigma_v"], m["sigma_h"]
    width, height, _ = box_extent(s)
    return dict(n_particles=s.n_disks, width=width, height=height,
                volume_fraction=m["volume_fraction"], coordination_number=m["coordination_number"],
                sigma_v=sv, sigma_h=sh, K=(sh / sv) if sv > 0 else None,
                max_particles_outside_box=run.state.get("max_outside", 0),
                coordination_number_note="2M/N over all disks; rattler-free Z is post-processing's")
