"""Aggregate a sweep: ``summary.csv``, ``comparison.md`` and the sweep's figures, as its kind says.

The runs below the sweep folder are found and analysed (postproc.runs); a sweep whose runs are
all of one scenario is aggregated by that scenario's entry of :data:`postproc.kinds.KINDS` (a
sweep of packings by postproc.packing_sweep, of biaxial tests by postproc.strength, of heaps and of
tilted boxes by postproc.heaps). A sweep holding several scenarios gets summary.csv and a note:
no one report fits them all.
"""

from __future__ import annotations

from pathlib import Path

from . import io, recorded, runs as run_table
from .errors import PostprocError
from .kinds import kind
from .packing_sweep import DEFAULT_FABRIC_PAIRS, FORMATS, REFERENCE_MU


def _several_kinds(sweep: Path, runs, kinds) -> dict:
    io.write_csv(sweep / io.SUMMARY_CSV, runs)
    io.write_text(sweep / io.COMPARISON_MD, f"# {sweep.name}\n\nThis folder holds runs of several scenarios "
                  f"({', '.join(sorted(kinds))}): summary.csv lists them all; aggregate each scenario's runs in "
                  f"a folder of their own for its report, and `python3 -m postproc compare-engines` compares "
                  f"engines across them.\n")
    good = runs[runs["error"] == ""]
    return {"runs": runs, "groups": None, "figures": [], "n_runs": len(good),
            "n_skipped": int((runs["error"] != "").sum())}


def aggregate(sweep_dir, force=False, run_figures=True, strict=False,
              formats=FORMATS, fabric_pairs=DEFAULT_FABRIC_PAIRS,
              mu_ref=REFERENCE_MU, reference=None, full_size=None) -> dict:
    """Analyse all runs below ``sweep_dir`` and write the sweep outputs.

    ``reference``: another sweep folder (runs or published); its per-(μ, b) seed scatter is
    drawn behind the ν, Z, K and A figures and compared point by point in comparison.md. A sweep of
    biaxial tests only (scenario=biaxial) gets postproc.strength's tables instead, with Jaky's rule
    against the reference's K, and against ``full_size``'s K (a full-size packing sweep) when given.
    """
    sweep = Path(sweep_dir)
    runs, analyses = run_table.collect(sweep, force=force, run_figures=run_figures, strict=strict)
    kinds = set(runs.loc[runs["error"] == "", "scenario"].dropna())
    # a sweep of no good run is the packing's: its report says why none could be analysed
    k = kind(next(iter(kinds)) if len(kinds) == 1 else recorded.UNRECORDED["scenario"])
    if full_size and (len(kinds) > 1 or "full_size" not in k.options):
        raise PostprocError(f"{sweep}: --full-size sets a full-size K beside Jaky's rule, for a sweep of "
                            f"biaxial tests only (this one holds {', '.join(sorted(map(str, kinds))) or 'no run'})")
    if len(kinds) > 1:  # no one report fits runs of several scenarios
        return _several_kinds(sweep, runs, kinds)
    # the folders of other sweeps are read only for a kind whose report sets them beside its own
    options = {"reference": lambda: run_table.reference(reference), "full_size": lambda: run_table.reference(full_size),
               "fabric_pairs": lambda: fabric_pairs, "mu_ref": lambda: mu_ref}
    return k.aggregate(sweep, runs, analyses, formats=formats,
                       **{name: get() for name, get in options.items() if name in k.options})
