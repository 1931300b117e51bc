"""A sweep of packings (scenario=packing): summary.csv, summary_grouped.csv, the sweep figures and
comparison.md.

Where a (mu, b) point has several seeds the figures show the mean with an error bar of one
sample standard deviation (ddof = 1) over the seeds; single-seed points have no bar. Trend checks
and the plateau values use these per-(mu, b) means; the K-A and nu-Z fits use every run.
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from . import io
from .comparison import comparison_markdown
from .errors import PostprocError
from .paper import PAPER, k_a_fit, nu_z_fit
from .stats import KIND_COLUMNS, group_means, with_kind

SWEEP_FIGURES = ("nu_vs_b", "Z_vs_b", "nu_vs_Z", "fabric_polar", "K_vs_b", "A_vs_b",
                 "fn_angular", "K_vs_A", "pfn")
FORMATS = ("png", "pdf")
REFERENCE_MU = 0.36
DEFAULT_FABRIC_PAIRS = ((0.08, 0.02), (0.36, 0.05), (0.70, 0.15))


def _nearest(values, target):
    values = np.asarray(sorted(set(values)), dtype=float)
    return float(values[np.argmin(np.abs(values - target))]) if len(values) else math.nan


def reference_mu(runs: pd.DataFrame, target: float = REFERENCE_MU) -> float:
    """The μ present in the sweep closest to ``target``; NaN if none known."""
    return _nearest(runs["mu"].dropna(), target)


def choose_fabric_pairs(runs: pd.DataFrame, targets=DEFAULT_FABRIC_PAIRS) -> list:
    """For each target (μ, b): nearest μ present, then nearest b at that μ."""
    ok = runs.dropna(subset=["mu", "b"])
    chosen = []
    for mu_t, b_t in targets:
        mu = _nearest(ok["mu"], mu_t)
        if not math.isfinite(mu):
            break
        b = _nearest(ok.loc[ok["mu"] == mu, "b"], b_t)
        if (mu, b) not in chosen:
            chosen.append((mu, b))
    return chosen


def _mean_curve(arrays):
    """Element-wise nanmean of equal-length arrays (else the first array)."""
    arrays = [np.asarray(a, dtype=float) for a in arrays]
    if not arrays:
        return np.array([])
    if len({len(a) for a in arrays}) != 1:
        return arrays[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN bins stay NaN
        return np.nanmean(np.stack(arrays), axis=0)


def _mean_pfn(pfns):
    """Average P(f) of several runs on their common bin grid (zero-padded)."""
    widths = {p.get("bin_width") for p in pfns}
    pfns = [p for p in pfns if len(p["bin_centres"])]
    if not pfns:
        return np.array([]), np.array([])
    longest = max(pfns, key=lambda p: len(p["bin_centres"]))
    if len(widths) != 1:
        return np.asarray(longest["bin_centres"]), np.asarray(longest["density"], float)
    n = len(longest["bin_centres"])
    dens = np.stack([np.pad(np.asarray(p["density"], float), (0, n - len(p["density"])))
                     for p in pfns])
    return np.asarray(longest["bin_centres"]), dens.mean(axis=0)


def _runs_at(runs, mu, b=None):
    sel = runs["mu"] == mu
    if b is not None:
        sel &= runs["b"] == b
    return runs.loc[sel & (runs["error"] == "")]


def write_figures(sweep: Path, runs, groups, analyses, formats=FORMATS,
                  fabric_pairs=DEFAULT_FABRIC_PAIRS, mu_ref=REFERENCE_MU,
                  reference=None, reference_label=None) -> list[Path]:
    from . import figures

    out = sweep / io.FIGURES_DIR
    good = runs[runs["error"] == ""]
    w = []
    band = dict(band=reference, band_label=reference_label)
    w += figures.sweep_vs_b(groups, "volume_fraction", "volume fraction ν [–]",
                            out / "nu_vs_b", formats, **band)
    w += figures.sweep_vs_b(groups, "coordination_number",
                            "coordination number Z (no rattlers) [–]", out / "Z_vs_b", formats,
                            **band)
    w += figures.sweep_nu_vs_z(good, nu_z_fit(good), out / "nu_vs_Z", formats)

    curves = []
    for mu, b in choose_fabric_pairs(good, fabric_pairs):
        sel = _runs_at(good, mu, b)
        hists = [analyses[r]["fabric_hist"] for r in sel["run"]]
        curves.append((f"μ = {mu:g}, b = {b:g} ({len(hists)} run{'s' * (len(hists) > 1)})",
                       hists[0]["theta_deg"],
                       _mean_curve([h["relative_density"] for h in hists])))
    w += figures.sweep_fabric_polar(curves, out / "fabric_polar", formats)

    w += figures.sweep_vs_b(groups, "K", "K = σ_h/σ_v [–]", out / "K_vs_b", formats, **band)
    w += figures.sweep_vs_b(groups, "A", "normal-force anisotropy A [–]", out / "A_vs_b",
                            formats, **band)

    mu = reference_mu(good, mu_ref)
    fn_series, pfn_series = [], []
    if math.isfinite(mu):
        at_mu = _runs_at(good, mu)
        for b, sel in at_mu.dropna(subset=["b"]).groupby("b"):
            an = [analyses[r] for r in sel["run"]]
            fn_series.append((b, an[0]["fn_angular"]["theta_deg"],
                              _mean_curve([a["fn_angular"]["fn_ratio"] for a in an]),
                              float(np.nanmean(sel["A"])) if sel["A"].notna().any()
                              else math.nan))
            pfn_series.append((b, *_mean_pfn([a["pfn"] for a in an])))
    w += figures.sweep_fn_angular(fn_series, mu, out / "fn_angular", formats)
    w += figures.sweep_k_vs_a(good, k_a_fit(good)[3], out / "K_vs_A", formats,
                              paper=(PAPER["alpha"], PAPER["beta"]))
    w += figures.sweep_pfn(pfn_series, mu, out / "pfn", formats)
    return w


def reference_groups(reference):
    """Per-(μ, b) means and stds of another sweep (a runs.Reference: say the same points over
    seeds), and its label."""
    ref_runs = reference.runs
    n = ref_runs["n"].dropna().unique()
    seeds = with_kind(ref_runs).groupby([*KIND_COLUMNS, "mu", "b"]).size()
    label = (f"{reference.name}: " + (f"{int(n[0]):,} disks, " if len(n) == 1 else "")
             + f"±1 std over {int(seeds.min())}" + (f"–{int(seeds.max())}" if seeds.max() != seeds.min() else "")
             + " seeds")
    return group_means(ref_runs), label


def aggregate_packings(sweep: Path, runs, analyses, reference=None, formats=FORMATS,
                       fabric_pairs=DEFAULT_FABRIC_PAIRS, mu_ref=REFERENCE_MU) -> dict:
    """summary.csv, summary_grouped.csv, the sweep figures and comparison.md of a sweep of
    packings; ``reference`` (a runs.Reference): its per-(μ, b) seed scatter drawn behind the ν, Z,
    K and A figures and compared point by point in comparison.md."""
    ref, ref_label = reference_groups(reference) if reference is not None else (None, None)
    good = runs[runs["error"] == ""]
    if good.empty:
        raise PostprocError(f"{sweep}: no run could be analysed "
                            f"(first error: {runs['error'].iloc[0]})")
    skipped = list(runs.loc[runs["error"] != "", ["run", "error"]].itertuples(index=False))
    groups = group_means(good)
    io.write_csv(sweep / io.SUMMARY_CSV, runs)
    io.write_csv(sweep / io.GROUPED_CSV, groups)
    figs = write_figures(sweep, runs, groups, analyses, formats, fabric_pairs, mu_ref,
                         ref, ref_label)
    io.write_text(sweep / io.COMPARISON_MD, comparison_markdown(runs, groups, skipped, ref,
                                                                ref_label or "reference"))
    return {"runs": runs, "groups": groups, "figures": figs,
            "n_runs": len(good), "n_skipped": len(skipped)}
