"""Finding a sweep's runs and gathering their analyses into one table.

A *run folder* is any folder below the sweep folder holding ``summary.json`` and either
``contacts.csv`` (a run with its exports) or ``analysis.json`` (a published run, as ``postproc
publish`` writes them: its analysis is the record); ``deposited/`` (the state after deposition)
and ``figures/`` folders are never runs themselves. Each run with exports is analysed (or its
``analysis.json`` reused when fresh: the freshness test of the run's kind, postproc.kinds).
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import analyze, io, measures, recorded
from .errors import PostprocError

SUMMARY_COLUMNS = (
    "run", "scenario", "method", "b", "mu", "seed", "n", "n_particles", "n_contacts",
    "volume_fraction", "coordination_number", "coordination_number_all",
    "rattler_fraction", "sigma_v", "sigma_h", "K", "A", "A_stderr", "A_r2",
    "fabric_anisotropy", "fabric_direction_deg", "weak_contact_fraction", "fn_relative_std",
    "mean_fn", "converged", "engine", "engine_variant",
)
#: Columns of summary.csv that hold text, not numbers.
_TEXT_COLUMNS = ("run", "scenario", "method", "converged", "engine", "engine_variant", "error")
_DEPOSITED = ("volume_fraction", "coordination_number", "coordination_number_all",
              "fabric_anisotropy")


def _warn(msg: str) -> None:
    print(f"postproc: warning: {msg}", file=sys.stderr)


def _state(folder: Path):
    """The exported state a folder holds (summary.json's ``state``: final, deposited, prepared, ...;
    None for runs written before the key existed)."""
    try:
        return io.read_json(folder / io.SUMMARY).get("state")
    except PostprocError:
        return None  # the analysis reports what is wrong with it


def find_runs(sweep_dir) -> list[Path]:
    """Run folders below ``sweep_dir`` (itself included), sorted by path: folders holding a final
    state, not a run's intermediate ones (an unfinished run's prepared/ is not a run), nor those
    of another study inside this one's folder (below a summary.csv of its own)."""
    sweep = Path(sweep_dir)
    if not sweep.is_dir():
        raise PostprocError(f"{sweep}: sweep folder not found")
    runs = []
    for root, dirs, files in os.walk(sweep):
        # a folder below holding its own summary.csv is a study of its own (a variant or another
        # engine published inside its study's folder: results/repose/damping/, results/paper/yade/)
        dirs[:] = sorted(d for d in dirs
                         if d not in (io.DEPOSITED_DIR, io.FIGURES_DIR)
                         and not os.path.isfile(os.path.join(root, d, io.SUMMARY_CSV)))
        if io.SUMMARY in files and (io.CONTACTS in files or io.ANALYSIS in files):
            # a run's subfolders are its own intermediate states (deposited/, prepared/, ...), not runs
            dirs[:] = []
            if _state(Path(root)) in (None, "final"):
                runs.append(Path(root))
    return sorted(runs, key=lambda p: str(p.relative_to(sweep)))


def _is_scalar(value) -> bool:
    # null is how a NaN is written to summary.json: a key that is null in one run and a number
    # in another is one column, not a column that comes and goes with the data
    return value is None or isinstance(value, (bool, int, float, str))


def _summary_of(path: Path) -> dict:
    """The run's summary.json, or {} when it cannot be read (the analysis reports why)."""
    try:
        return io.read_json(path / io.SUMMARY)
    except PostprocError:
        return {}


def _add_summary_keys(row: dict, summary: dict, types: dict) -> None:
    """The scalar keys of ``summary`` that no other column holds, into ``row``; ``types``
    collects the Python types seen per key, which decide the column's dtype."""
    for k, v in summary.items():
        if k in SUMMARY_COLUMNS or k in row or k == "error" or not _is_scalar(v):
            continue
        row[k] = v
        if v is not None:
            types.setdefault(k, set()).add(type(v))


def _summary_dtypes(runs: pd.DataFrame, types: dict) -> None:
    """Whole numbers stay whole next to a run without the key; numbers stay numbers; text and
    flags are left as they were written."""
    for k, seen in types.items():
        if seen == {int}:
            runs[k] = runs[k].astype("Int64")
        elif seen <= {int, float}:
            runs[k] = pd.to_numeric(runs[k], errors="coerce")


def collect(sweep_dir, force=False, run_figures=True, strict=False):
    """Analyse every run; returns (runs DataFrame, {run: analysis}).

    Besides :data:`SUMMARY_COLUMNS`, ``sim_*`` and ``deposited_*``, every scalar key of a run's
    summary.json that none of those holds is a column too (sorted by name after the known ones),
    so a parameter or measure the simulation adds reaches summary.csv without a change here."""
    sweep = Path(sweep_dir)
    paths = find_runs(sweep)
    if not paths:
        raise PostprocError(f"{sweep}: no run folder (summary.json + contacts.csv or analysis.json) found")
    rows, analyses, types = [], {}, {}
    for path in paths:
        name = path.relative_to(sweep).as_posix()
        summary = _summary_of(path)
        try:
            a = analyze.load_or_analyze(path, force=force, figures=run_figures)
        except PostprocError as exc:
            if strict:
                raise
            _warn(f"skipping run {name}: {exc}")
            rows.append({"run": name, **(recorded.run_kind(summary) if summary else {}), "error": str(exc)})
            continue
        row = {c: a.get(c) for c in SUMMARY_COLUMNS if c != "run"}
        row["run"] = name
        # from summary.json, not the analysis: a published analysis.json predates these keys
        row.update(recorded.run_kind(summary))
        row["fn_relative_std"] = measures.pfn_relative_std(a.get("pfn") or {})
        for k, v in (a.get("simulation") or {}).items():
            row[f"sim_{k}"] = v
        dep = path / io.DEPOSITED_DIR
        if (dep / io.SUMMARY).is_file():
            try:
                d = analyze.load_or_analyze(dep, force=force, figures=run_figures)
                row.update({f"deposited_{k}": d.get(k) for k in _DEPOSITED})
            except PostprocError as exc:
                _warn(f"run {name}: ignoring deposited state: {exc}")
        _add_summary_keys(row, summary, types)
        row["error"] = ""
        rows.append(row)
        analyses[name] = a
    runs = pd.DataFrame(rows)
    for col in SUMMARY_COLUMNS:
        if col not in runs.columns:
            runs[col] = np.nan
    numeric = [c for c in runs.columns if c not in _TEXT_COLUMNS and c not in types]
    runs[numeric] = runs[numeric].apply(pd.to_numeric, errors="coerce")
    _summary_dtypes(runs, types)
    for col in ("seed", "n", "n_particles", "n_contacts"):
        v = runs[col]
        if v.notna().any() and (v.dropna() % 1 == 0).all():
            runs[col] = v.astype("Int64")  # keeps ints as ints next to NaN
    # Parameters written as e.g. 0.36 and 0.36000000001 are the same point.
    for col in ("mu", "b"):
        runs[col] = runs[col].round(10)
    ordered = list(SUMMARY_COLUMNS) + sorted(set(runs.columns) - set(SUMMARY_COLUMNS) - {"error"})
    return runs[ordered + ["error"]], analyses


def collect_good(dirs) -> pd.DataFrame:
    """The analysed runs below every folder of ``dirs`` (bad runs left out), one table, each
    row with the folder it came from in ``source``."""
    frames = []
    for d in dirs:
        runs, _ = collect(d, run_figures=False)
        runs = runs[runs["error"] == ""].copy()
        runs["source"] = str(d)
        frames.append(runs)
    return pd.concat(frames, ignore_index=True)


@dataclass(frozen=True)
class Reference:
    """Another sweep a report sets beside its own runs (``--reference``, ``--full-size``): its
    folder's name and its analysed runs."""

    name: str
    runs: pd.DataFrame


def reference(folder) -> Reference | None:
    """The good runs below ``folder`` (None for no folder)."""
    return None if not folder else Reference(Path(folder).name, collect_good([folder]))
