"""Analyse one run folder: ``analysis.json`` and ``figures/*.png``, as the run's kind says.

The run's scenario (``summary.json``'s ``scenario``) names its entry of :data:`postproc.kinds.KINDS`:
its analysis (a packing's is :mod:`postproc.packing`, a heap's :mod:`postproc.repose`, a tilted
box's :mod:`postproc.avalanche`), its freshness test and the run figures it draws. This module
only looks the entry up, and reuses an analysis.json that is fresh.
"""

from __future__ import annotations

import math
from pathlib import Path

from . import io, recorded
from .errors import PostprocError
from .kinds import KINDS, Kind, kind


def scenario_of(run_dir) -> str:
    """The scenario summary.json names (packing when it names none or cannot be read: the packing's
    reading then says what is wrong)."""
    try:
        summary = io.read_json(Path(run_dir) / io.SUMMARY)
    except PostprocError:
        return recorded.UNRECORDED["scenario"]
    return recorded.run_kind(summary)["scenario"]


def kind_of(run_dir) -> Kind:
    """The kind of the run in ``run_dir`` (an unknown scenario is an error naming it)."""
    return kind(scenario_of(run_dir))


def analyze_run(run_dir, figures: bool = True, deposited: bool = True) -> dict:
    """Analyse ``run_dir`` (and its ``deposited/`` state if present and asked).

    Writes ``analysis.json`` (and figures) in each analysed folder and
    returns the analysis of ``run_dir``; the deposited one is stored under
    the key ``deposited`` of the returned dict only (not in the file).
    """
    return kind_of(run_dir).analyze(run_dir, figures=figures, deposited=deposited)


def describe(analysis: dict) -> str:
    """One line of what ``analysis`` found, for the command line."""
    return kind(str(analysis.get("scenario") or recorded.UNRECORDED["scenario"])).describe(analysis)


def is_fresh(run_dir) -> bool:
    """True if the run's ``analysis.json`` can be reused: its kind's test."""
    return kind_of(run_dir).is_fresh(run_dir)


def load_analysis(run_dir) -> dict:
    """Read ``analysis.json`` with ``null`` turned back into NaN in the keys its kind always has."""
    data = io.read_json(Path(run_dir) / io.ANALYSIS)
    scenario = str(data.get("scenario") or recorded.UNRECORDED["scenario"])
    for key in (KINDS[scenario].keys if scenario in KINDS else ()):
        if data.get(key) is None:
            data[key] = math.nan
    return data


def load_or_analyze(run_dir, force: bool = False, figures: bool = True) -> dict:
    """Reuse a fresh ``analysis.json``, else analyse the run (no deposited/).

    With ``figures`` the run is also re-analysed when a run figure is missing.
    A published run (``analysis.json`` without the exports) cannot be
    re-analysed: its analysis is read as it is, and refused if an older
    post-processing version wrote it.
    """
    if not (Path(run_dir) / io.CONTACTS).exists() and (Path(run_dir) / io.ANALYSIS).exists():
        data = load_analysis(run_dir)
        if data.get("postproc_version") != io.ANALYSIS_VERSION:
            raise PostprocError(
                f"{Path(run_dir) / io.ANALYSIS}: written by post-processing version "
                f"{data.get('postproc_version')!r}, this is {io.ANALYSIS_VERSION!r}, and the run's "
                f"exports are not here to analyse it again")
        return data
    k = kind_of(run_dir)
    fig_dir = Path(run_dir) / io.FIGURES_DIR
    have_figures = not figures or all((fig_dir / f"{name}.png").exists() for name in k.figures)
    if not force and have_figures and k.is_fresh(run_dir):
        return load_analysis(run_dir)
    k.analyze(run_dir, figures=figures, deposited=False)
    return load_analysis(run_dir)
