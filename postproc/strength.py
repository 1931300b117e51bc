"""A sweep of biaxial tests (scenario=biaxial): the strength against b for each μ, and Jaky's rule.

``aggregate`` hands a sweep whose runs are all biaxial tests to :func:`aggregate_strength`, which
writes, from each run's analysis.json (postproc.biaxial's keys) alone:

* ``summary.csv``: one row per run (b, μ, seed, sin φ at peak and critical state, φ in degrees, the
  dilatancy angle at peak, ν and Z at the critical state, σ₃'s mean, the largest inertial number);
* ``summary_grouped.csv``: their mean, sample std and count per (μ, b);
* ``comparison.md``: the strength table, whether sin φ grows with b at each μ (the slope test of
  aggregate's trends), and, given a reference sweep of the packing study (``--reference``, e.g.
  results/seeds), Jaky's K₀ = 1 − sin φ beside the K that sweep measures at the same (μ, b), for the
  peak and for the critical-state φ, with the difference in units of its standard error; and given
  a full-size packing sweep too (``--full-size``, e.g. results/paper: one seed a point), its K beside
  the same K₀ (``jaky_full_size.csv``);
* ``figures/sin_phi_vs_b.png`` and ``figures/jaky.png``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import io
from .errors import PostprocError
from .stats import group_means, trend

#: the per-run strength measures (postproc.biaxial), in the tables' order
STRENGTH = ("sin_phi_peak", "sin_phi_cs", "phi_peak_deg", "phi_cs_deg", "dilatancy_angle_peak_deg",
            "axial_strain_peak", "volume_fraction_cs", "coordination_number_cs", "sigma_3_mean",
            "inertial_number_max")


def strength_runs(runs: pd.DataFrame, analyses: dict) -> pd.DataFrame:
    """The runs' keys and their strength measures, one row per run."""
    rows = []
    for _, r in runs[runs["error"] == ""].iterrows():
        a = analyses.get(r["run"], {})
        rows.append({"run": r["run"], "b": r["b"], "mu": r["mu"], "seed": r["seed"], "n": r["n"],
                     "method": r.get("method"), "converged": r["converged"],
                     **{k: io.as_float(a.get(k)) for k in STRENGTH}})
    return pd.DataFrame(rows)


def grouped(t: pd.DataFrame) -> pd.DataFrame:
    g = t.groupby(["mu", "b"])[list(STRENGTH)].agg(["mean", "std"])
    g.columns = [f"{c}_{s}" for c, s in g.columns]
    g["n_runs"] = t.groupby(["mu", "b"]).size()
    return g.reset_index()


def jaky(g: pd.DataFrame, ref: pd.DataFrame) -> pd.DataFrame:
    """K of the reference sweep beside 1 − sin φ (peak and critical state) at every (μ, b) both have:
    the difference K − (1 − sin φ) and its standard error from the two sweeps' seed scatter."""
    rows = []
    for _, r in g.iterrows():
        m = ref[np.isclose(ref["mu"], r["mu"]) & np.isclose(ref["b"], r["b"])]
        if m.empty:
            continue
        k, k_sd, k_n = float(m["K_mean"].iloc[0]), float(m["K_std"].iloc[0]), int(m["n_runs"].iloc[0])
        row = dict(mu=r["mu"], b=r["b"], K=k, K_std=k_sd, K_runs=k_n)
        for which in ("peak", "cs"):
            s, s_sd, n = r[f"sin_phi_{which}_mean"], r[f"sin_phi_{which}_std"], r["n_runs"]
            k0 = 1 - s
            # without two seeds on either side there is no standard error of the difference
            both = np.isfinite(k_sd) and k_n > 1 and np.isfinite(s_sd) and n > 1
            se = math.sqrt(k_sd ** 2 / k_n + s_sd ** 2 / n) if both else math.nan
            row.update({f"K0_{which}": k0, f"K_minus_K0_{which}": k - k0, f"se_{which}": se,
                        f"z_{which}": (k - k0) / se if se > 0 else math.nan})
        rows.append(row)
    return pd.DataFrame(rows)


def _cell(mean, sd, digits=3):
    if not np.isfinite(mean):
        return "–"
    return f"{mean:.{digits}f}" + (f" ± {sd:.{digits}f}" if np.isfinite(sd) else "")


def _jaky_markdown(j: pd.DataFrame, heading: str, note: str) -> list:
    lines = ["", heading, "", note, "",
             "| μ | b | K | 1 − sin φ peak | K − K₀ (z) | 1 − sin φ cs | K − K₀ (z) |", "|---|---|---|---|---|---|---|"]
    for _, r in j.sort_values(["mu", "b"]).iterrows():
        z = {w: (f"{r[f'z_{w}']:+.1f}" if np.isfinite(r[f"z_{w}"]) else "–") for w in ("peak", "cs")}
        lines.append(f"| {r['mu']:g} | {r['b']:g} | {_cell(r['K'], r['K_std'])} | {r['K0_peak']:.3f} | "
                     f"{r['K_minus_K0_peak']:+.3f} ({z['peak']}) | {r['K0_cs']:.3f} | "
                     f"{r['K_minus_K0_cs']:+.3f} ({z['cs']}) |")
    for which, label in (("peak", "peak"), ("cs", "critical-state")):
        d, zs = j[f"K_minus_K0_{which}"], j[f"z_{which}"]
        n_z = int(np.isfinite(zs).sum())
        lines += ["", f"With the {label} φ: K − K₀ from {d.min():+.3f} to {d.max():+.3f}, mean {d.mean():+.3f}"
                  + (f"; {int((zs.abs() <= 2).sum())} of {n_z} points with two seeds on both sides within 2 se."
                     if n_z else ".")]
    return lines


def markdown(t: pd.DataFrame, g: pd.DataFrame, j: pd.DataFrame | None, ref_label: str | None,
             j_full: pd.DataFrame | None = None, full_label: str | None = None) -> str:
    n = t["n"].dropna().unique()
    lines = ["# Biaxial tests: the strength against rolling resistance", "",
             f"{len(t)} runs" + (f" of {int(n[0]):,} disks" if len(n) == 1 else "") + "; mean ± sample std over seeds "
             "(`python3 -m postproc aggregate`, from each run's analysis.json). sin φ = (σ₁ − σ₃)/(σ₁ + σ₃): at the "
             "peak (smoothed over 0.02 of axial strain) and at the critical state (the mean over the last 0.1 of "
             "axial strain); ψ the dilatancy angle at the peak; ν and Z at the critical state.", "",
             "| μ | b | runs | sin φ peak | sin φ cs | φ peak [°] | φ cs [°] | ψ peak [°] | ν cs | Z cs | I max |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in g.sort_values(["mu", "b"]).iterrows():
        lines.append(f"| {r['mu']:g} | {r['b']:g} | {int(r['n_runs'])} | "
                     + " | ".join(_cell(r[f"{c}_mean"], r[f"{c}_std"], d) for c, d in (
                         ("sin_phi_peak", 3), ("sin_phi_cs", 3), ("phi_peak_deg", 1), ("phi_cs_deg", 1),
                         ("dilatancy_angle_peak_deg", 1), ("volume_fraction_cs", 4), ("coordination_number_cs", 3)))
                     + f" | {r['inertial_number_max_mean']:.1e} |")
    trend_groups = g.rename(columns={"sin_phi_peak_mean": "peak_mean", "sin_phi_cs_mean": "cs_mean"})
    lines += ["", "## Does the strength grow with b?", "",
              "The slope of the per-point means against b at each μ, and whether it is more than two standard "
              "errors from zero (aggregate's trend test).", "",
              "| measure | verdict | slopes |", "|---|---|---|"]
    for col, label in (("peak", "sin φ at peak"), ("cs", "sin φ at critical state")):
        verdict, detail = trend(trend_groups, col, +1)
        lines.append(f"| {label} grows with b | {verdict} | {detail} |")
    lines += ["", "## Published values", "",
              "Estrada, Taboada and Radjai (PRE 78, 021301, 2008) shear disks whose rolling moment is capped at a "
              "rolling-friction threshold: the steady-state strength is controlled either by rolling resistance or by "
              "sliding friction, and it saturates once rolling is hindered enough. This law has no cap. What it does "
              "instead is below: the growth of sin φ per unit b between consecutive b (the per-point means), which "
              "falls where sliding takes over.", "",
              "| μ | sin φ cs | sin φ peak |", "|---|---|---|"]
    for mu, m in g.sort_values(["mu", "b"]).groupby("mu"):
        if len(m) < 2:
            continue
        cells = []
        for c in ("sin_phi_cs_mean", "sin_phi_peak_mean"):
            b, v = m["b"].to_numpy(), m[c].to_numpy()
            cells.append(", ".join(f"{(v[k + 1] - v[k]) / (b[k + 1] - b[k]):+.2f} ({b[k]:g}→{b[k + 1]:g})"
                                   for k in range(len(b) - 1)))
        lines.append(f"| {mu:g} | " + " | ".join(cells) + " |")
    if j is not None and len(j):
        lines += _jaky_markdown(j, f"## K against Jaky's K₀ = 1 − sin φ ({ref_label})",
                                "K is the packing study's K = σ_h/σ_v at the same (μ, b); K₀ from the biaxial φ of "
                                "the same deposited samples. z: the difference over its standard error from both "
                                "sweeps' seed scatter.")
    if j_full is not None and len(j_full):
        lines += _jaky_markdown(j_full, f"## K at full size against Jaky's K₀ ({full_label})",
                                "K of the full-size packings at the same (μ, b) (one seed a point, so no z); K₀ from "
                                "the biaxial φ above. How far K − K₀ moves from the table above is what the box "
                                "size does to K.")
    return "\n".join(lines) + "\n"


def _packing_k(t: pd.DataFrame, g: pd.DataFrame, reference) -> pd.DataFrame:
    """Jaky's table of the packings of ``reference`` (a runs.Reference): those of the samples' own
    method when the biaxial runs share one."""
    ref_runs = reference.runs
    ref_runs = ref_runs[ref_runs["scenario"] == "packing"]
    methods = t["method"].dropna().unique()
    if len(methods) == 1:  # the samples' own method: K of the same preparation
        ref_runs = ref_runs[ref_runs["method"] == methods[0]]
    return jaky(g, group_means(ref_runs))


def aggregate_strength(sweep: Path, runs: pd.DataFrame, analyses: dict, reference=None, full_size=None,
                       formats=("png",)) -> dict:
    """The strength tables and figures; ``reference`` (and ``full_size``, a full-size packing sweep),
    runs.Reference each, give the K set beside Jaky's K₀."""
    t = strength_runs(runs, analyses)
    if t.empty:
        raise PostprocError(f"{sweep}: no biaxial run could be analysed")
    g = grouped(t)
    j = _packing_k(t, g, reference) if reference is not None else None
    j_full = _packing_k(t, g, full_size) if full_size is not None else None
    io.write_csv(sweep / io.SUMMARY_CSV, t)
    io.write_csv(sweep / io.GROUPED_CSV, g)
    if j is not None:
        io.write_csv(sweep / io.JAKY_CSV, j)
    if j_full is not None:
        io.write_csv(sweep / io.JAKY_FULL_SIZE_CSV, j_full)
    io.write_text(sweep / io.COMPARISON_MD, markdown(t, g, j, reference and reference.name, j_full,
                                                     full_size and full_size.name))
    from . import figures
    figs = figures.strength_vs_b(g, sweep / io.FIGURES_DIR / "sin_phi_vs_b", formats)
    if j is not None and len(j):
        figs += figures.jaky(j, sweep / io.FIGURES_DIR / "jaky", formats, full=j_full)
    return {"runs": t, "groups": g, "jaky": j, "figures": figs, "n_runs": len(t),
            "n_skipped": int((runs["error"] != "").sum())}
