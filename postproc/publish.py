"""Publish a sweep's small outputs: what can be committed, redrawn and rechecked without the runs.

``python3 -m postproc publish SWEEP_DIR DOCS_DIR`` copies, for every finished run below
SWEEP_DIR, its ``summary.json`` and ``analysis.json`` (and those of its ``deposited/`` state) to
DOCS_DIR/<run>/, then aggregates DOCS_DIR itself: ``summary.csv``, ``summary_grouped.csv``,
``comparison.md`` and the sweep figures (PNG) are drawn from the published analyses alone, so
whoever has DOCS_DIR can redraw and recheck them exactly as they are committed. The raw exports
(particles, contacts, history, checkpoints: hundreds of MB at full size) stay in SWEEP_DIR.

Runs still running or unfinished (no ``summary.json`` yet) are left out; publishing again adds
them. A run published earlier and missing from SWEEP_DIR now (another machine's, or a checkout's
before this one) is kept and reported, never deleted; with nothing new, DOCS_DIR is aggregated
again as it is.
"""
from __future__ import annotations

import sys
from pathlib import Path

from . import aggregate, io, runs as run_table
from .errors import PostprocError

#: the small per-run files published (shear.csv: a biaxial test's curves, about 25 kB)
SMALL_FILES = (io.SUMMARY, io.ANALYSIS, io.SHEAR_CSV)


def _copy(src: Path, dst: Path) -> None:
    data = src.read_bytes()
    if dst.exists() and dst.read_bytes() == data:
        return  # unchanged: keep the file (and its mtime) as it is
    io.atomic_write(dst, lambda fh: fh.write(data), binary=True)


def publish(sweep_dir, docs_dir, **aggregate_options) -> dict:
    """Copy the small per-run files, then aggregate ``docs_dir`` (PNG figures only)."""
    sweep, docs = Path(sweep_dir), Path(docs_dir)
    if sweep.resolve() == docs.resolve():
        raise PostprocError(f"{docs}: publishing a sweep into itself")
    # Analyses first, so every run has a fresh analysis.json (no per-run figures: not published).
    runs = run_table.find_runs(sweep)
    if runs:
        run_table.collect(sweep, run_figures=False)
    published = []
    for run in runs:
        if not (run / io.ANALYSIS).is_file():
            continue
        name = run.relative_to(sweep)
        for sub in (Path("."), Path(io.DEPOSITED_DIR)):
            for f in SMALL_FILES:
                if (run / sub / f).is_file():
                    _copy(run / sub / f, docs / name / sub / f)
        published.append(name.as_posix())
    present = ({p.relative_to(docs).as_posix() for p in run_table.find_runs(docs)}
               if docs.is_dir() else set())
    if not published and not present:
        raise PostprocError(f"{sweep}: no finished run to publish, and none published in {docs}")
    kept = sorted(present - set(published))
    for name in kept:
        print(f"postproc: note: {docs / name} is published but not in {sweep}; kept",
              file=sys.stderr)
    res = aggregate.aggregate(docs, run_figures=False, formats=("png",), **aggregate_options)
    res["published"] = published
    res["kept"] = kept
    return res
