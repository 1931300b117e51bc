"""The kinds of run post-processing knows, one entry each: how a run of the scenario is analysed,
when its analysis.json is fresh, and how a sweep of such runs is aggregated.

``postproc.analyze`` and ``postproc.aggregate`` look a run's scenario (``summary.json``'s
``scenario``) up here; neither knows any scenario by name. A new scenario is one entry here and
the modules its entry names.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from . import avalanche, heaps, packing, packing_sweep, repose, stats, strength
from .errors import PostprocError


@dataclass(frozen=True)
class Kind:
    """How post-processing treats the runs of one scenario."""

    #: (run_dir, figures=bool, deposited=bool) -> the analysis, written to the run's analysis.json
    analyze: Callable[..., dict]
    #: (run_dir) -> whether the run's analysis.json can be reused as it is
    is_fresh: Callable[..., bool]
    #: (sweep, runs, analyses, formats=..., **options) -> the aggregate's result; writes the sweep's tables
    aggregate: Callable[..., dict]
    #: one line of what an analysis found, for the command line
    describe: Callable[[dict], str]
    #: the run figures (figures/<name>.png) an analysis with figures has drawn
    figures: tuple = ()
    #: keys every analysis of the kind holds (null in analysis.json read back as NaN)
    keys: tuple = ()
    #: the aggregate's options beyond ``formats`` that it takes (reference, full_size, fabric_pairs, mu_ref)
    options: frozenset = frozenset()
    #: what compare-engines sets side by side for two engines: (analysis key, label)
    engine_measures: tuple = tuple((col, label) for col, label, _ in stats.MEASURES)


KINDS = {
    "packing": Kind(analyze=packing.analyze_run, is_fresh=packing.is_fresh,
                    aggregate=packing_sweep.aggregate_packings, describe=packing.describe,
                    figures=packing.RUN_FIGURES, keys=packing.ANALYSIS_KEYS,
                    options=frozenset({"reference", "fabric_pairs", "mu_ref"})),
    "biaxial": Kind(analyze=packing.analyze_test, is_fresh=packing.is_fresh,
                    aggregate=strength.aggregate_strength, describe=packing.describe,
                    figures=packing.RUN_FIGURES, keys=packing.ANALYSIS_KEYS,
                    options=frozenset({"reference", "full_size"}),
                    engine_measures=(("sin_phi_peak", "sin φ peak"), ("sin_phi_cs", "sin φ cs"),
                                     ("volume_fraction_cs", "ν cs"))),
    "repose": Kind(analyze=repose.analyze_run, is_fresh=repose.is_fresh,
                   aggregate=heaps.aggregate_heaps, describe=repose.describe,
                   figures=(repose.FIGURE,), engine_measures=(("repose_angle_deg", "angle of repose [°]"),)),
    "avalanche": Kind(analyze=avalanche.analyze_run, is_fresh=avalanche.is_fresh,
                      aggregate=heaps.aggregate_avalanches, describe=avalanche.describe,
                      figures=(avalanche.FIGURE,)),
}


def kind(scenario: str) -> Kind:
    """The entry of ``scenario``; an unknown one is an error naming the known ones."""
    try:
        return KINDS[scenario]
    except KeyError:
        raise PostprocError(f"summary.json: scenario {scenario!r} is not one post-processing knows "
                            f"({', '.join(KINDS)})") from None
