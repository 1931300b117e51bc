"""What a run can do: the table of scenarios, one module each, declared in the vocabulary of
rollpack.scenarios.phases (phases, entry actions, controls, end conditions).

A scenario is a build step, its phases, its geometry, its smallest measurable run, its own
parameters and checks, and what it measures. Adding an experiment is one module that declares its
Scenario and one line in :data:`SCENARIOS`; nothing registers itself on import.
"""
from __future__ import annotations

from .avalanche import AVALANCHE
from .biaxial import BIAXIAL
from .packing import PACKING
from .phases import Scenario
from .repose import REPOSE

#: every scenario a run may name (parameter ``scenario``), by name
SCENARIOS = {s.name: s for s in (
    PACKING,    # the study: deposition (or isotropic, pluviation), then oedometric compression
    BIAXIAL,    # a packing's sample consolidated and sheared: its strength
    REPOSE,     # a column collapsed into a heap on a rough base: its angle of repose
    AVALANCHE,  # a layer on a rough base in a tilted box: its avalanche angle
)}


def get(name: str) -> Scenario:
    """The scenario called `name`; KeyError names the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise KeyError(f"{name!r} is not a scenario; known: {', '.join(sorted(SCENARIOS))}") from None
