"""The study under several packing methods, side by side, from published runs only.

``python3 -m postproc methods OUT_DIR --method LABEL=DIR ... [--rate DIR]`` reads the runs below
each DIR (``LABEL`` names the method, the first one is the reference, e.g.
``deposition=results/seeds``), and writes

* ``OUT_DIR/summary_methods.csv``: per method, μ and b, the mean, sample std and count of ν, Z
  (rattlers excluded), K, A and the width of P(f_n) over seeds;
* ``OUT_DIR/comparison.md``: for each of the study's findings, whether it holds under each method
  (the same checks as ``aggregate``'s comparison.md, with their numbers); the ν(Z) curve and the
  K–A line of each method, and whether the other methods lie on the reference's; each measure's
  difference from the reference point by point, in units of its standard error; K at μ = 0.08;
  and, with ``--rate``, the pluviation rate study at its one point;
* ``OUT_DIR/figures/``: ν, Z, K and A against b (one panel per μ, one line per method), ν
  against Z and K against A coloured by method, and the rate study.

Differences are tested against the seed scatter: se = std/√n per point and method, the
difference over √(se₁² + se₂²), and Welch's t-test where a p is given.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from . import figures, io, recorded
from .errors import PostprocError
from .paper import PLATEAU_MU, k_a_fit_subsets, more_trends, nu_z_fit, trends
from .runs import collect_good
from .stats import MEASURES, group_means, seed_stats, welch_p

#: the figures' file stems of the measures (as aggregate's: nu_vs_b.png, ...)
FIGURE_STEM = dict(volume_fraction="nu", coordination_number="Z", K="K", A="A")


def parse_methods(items) -> list[tuple[str, Path]]:
    """``LABEL=DIR`` words into [(label, folder)], checked: each folder exists, labels unique."""
    out = []
    for item in items:
        label, sep, folder = item.partition("=")
        if not sep or not label or not folder:
            raise PostprocError(f"--method: expected LABEL=DIR, got {item!r}")
        if not Path(folder).is_dir():
            raise PostprocError(f"--method {label}: folder {folder} not found")
        if label in [m for m, _ in out]:
            raise PostprocError(f"--method {label} given twice")
        out.append((label, Path(folder)))
    if len(out) < 2:
        raise PostprocError("give at least two methods (--method LABEL=DIR), the reference first")
    return out


def _rate_of(source: str, run: str) -> float:
    s = io.read_json(Path(source) / run / io.SUMMARY)
    return float(recorded.get(s, "pluviation_rate")) if s.get("method") == "pluviation" else math.inf


def load(methods) -> pd.DataFrame:
    """Every analysed, converged run of every method, with its method's label in ``method``."""
    frames = []
    for label, folder in methods:
        runs = collect_good([folder])
        runs = runs[runs["converged"].astype(bool)].copy()
        if runs.empty:
            raise PostprocError(f"--method {label}: no converged run below {folder}")
        runs["method"] = label
        frames.append(runs)
    return pd.concat(frames, ignore_index=True)


def grouped(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean, std and count per (method, μ, b) of the compared measures and the P(f_n) width."""
    cols = [c for c, _, _ in MEASURES] + ["fn_relative_std"]
    g = runs.groupby(["method", "mu", "b"], sort=False)[cols].agg(["mean", "std", "count"])
    g.columns = [f"{c}_{s}" for c, s in g.columns]
    return g.reset_index()


# ------------------------------------------------------------------ the findings, per method


def findings(runs: pd.DataFrame, order: list[str]) -> list[tuple[str, dict]]:
    """[(finding, {method: 'yes|no|... — detail'})]: aggregate's checks of the study's findings
    (trends and more_trends), run on each method's runs alone."""
    rows: dict[str, dict] = {}
    for m in order:
        r = runs[runs["method"] == m]
        groups = group_means(r)
        checks = trends(groups, r) + more_trends(groups, r)
        for check, verdict, detail in checks:
            rows.setdefault(check, {})[m] = f"{verdict} — {detail}"
    return list(rows.items())


def curves(runs: pd.DataFrame, order: list[str]) -> dict:
    """Per method: its quadratic ν(Z) (coef, R²), its K–A line over all runs (α, se, β, se, R²),
    and how far its runs lie from the reference's ν(Z) and K–A (mean residual ± se, in se units)."""
    ref = runs[runs["method"] == order[0]]
    ref_nu = nu_z_fit(ref)
    ref_ka = k_a_fit_subsets(ref)[0]  # (label, n, alpha, alpha_se, beta, beta_se, r2), all runs
    out = {}
    for m in order:
        r = runs[runs["method"] == m].dropna(subset=["volume_fraction", "coordination_number", "K", "A"])
        nu_fit = nu_z_fit(r)
        ka = k_a_fit_subsets(r)[0]
        res_nu = r["volume_fraction"] - np.polyval(ref_nu["coef"], r["coordination_number"])
        res_k = r["K"] - (-ref_ka[2] * r["A"] + ref_ka[4])
        out[m] = dict(nu_z=nu_fit, ka=ka, off_nu=seed_stats(res_nu), off_k=seed_stats(res_k))
    return out


def differences(g: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Each measure of each method against the reference's, point by point: difference, its se,
    difference/se."""
    ref = g[g["method"] == order[0]].set_index(["mu", "b"])
    rows = []
    for m in order[1:]:
        other = g[g["method"] == m].set_index(["mu", "b"])
        for key in other.index.intersection(ref.index):
            for col, sym, _ in MEASURES:
                a, b = other.loc[key], ref.loc[key]
                se = math.hypot(a[f"{col}_std"] / math.sqrt(a[f"{col}_count"]),
                                b[f"{col}_std"] / math.sqrt(b[f"{col}_count"]))
                d = a[f"{col}_mean"] - b[f"{col}_mean"]
                rows.append(dict(method=m, mu=key[0], b=key[1], measure=col, symbol=sym, difference=d, se=se,
                                 z=d / se if se > 0 else math.nan))
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ the rate study


def rate_study(runs: pd.DataFrame, rate_dir: Path, method: str, reference: str) -> pd.DataFrame:
    """ν, Z, K, A (mean, std, n) per pluviation rate at the rate study's one point: the runs below
    ``rate_dir``, the runs of ``method`` at that point (the default rate) and of ``reference``
    (deposition, the limit of a rate too high to resolve)."""
    extra = collect_good([rate_dir])
    extra = extra[extra["converged"].astype(bool)].copy()
    if extra.empty:
        raise PostprocError(f"--rate: no converged run below {rate_dir}")
    extra["rate"] = [_rate_of(s, r) for s, r in zip(extra["source"], extra["run"])]
    points = extra[["mu", "b"]].drop_duplicates()
    if len(points) != 1:
        raise PostprocError(f"--rate: the runs below {rate_dir} are at {len(points)} (μ, b) points; one is needed")
    mu, b = points.iloc[0]
    at = runs[(runs["mu"] == mu) & (runs["b"] == b)].copy()
    main = at[at["method"] == method].copy()
    main["rate"] = [_rate_of(s, r) for s, r in zip(main["source"], main["run"])]
    dep = at[at["method"] == reference].copy()
    dep["rate"] = math.inf
    every = pd.concat([extra, main, dep], ignore_index=True)
    rows = []
    for rate, g in every.groupby("rate"):
        row = dict(mu=mu, b=b, pluviation_rate=rate, n_runs=len(g))
        for col, _, _ in MEASURES:
            mean, se, n = seed_stats(g[col])
            row[f"{col}_mean"], row[f"{col}_std"] = mean, se * math.sqrt(n) if n > 1 else math.nan
        rows.append(row)
    table = pd.DataFrame(rows).sort_values("pluviation_rate").reset_index(drop=True)
    table.attrs["runs"] = every
    return table


# ------------------------------------------------------------------ the report


def _f(x, digits=4):
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def markdown(order, runs, g, found, fits, diffs, rates=None) -> str:
    ref = order[0]
    n_seeds = runs.groupby(["method", "mu", "b"]).size()
    lines = ["# The study under other packing methods", "",
             "Methods: " + ", ".join(f"**{m}** ({int((runs['method'] == m).sum())} runs)" for m in order) + "; "
             f"the reference is **{ref}**. Seeds per point: {int(n_seeds.min())}–{int(n_seeds.max())}. "
             "Every number is computed from the published summary.json and analysis.json of each run "
             "(`python3 -m postproc methods`). Z excludes rattlers.", "",
             "## Which findings hold under which method", "",
             "The checks of each sweep's own comparison.md, run on each method's runs alone "
             "(slopes are of the per-point means against b).", "",
             "| finding | " + " | ".join(order) + " |", "|---|" + "---|" * len(order)]
    for finding, per in found:
        lines.append(f"| {finding} | " + " | ".join(per.get(m, "–") for m in order) + " |")
    lines += ["", "## One ν(Z) curve and one K–A line?", "",
              "Each method's own quadratic ν(Z) and K = −α·A + β over all its runs, and the mean offset of "
              f"its runs from **{ref}**'s ν(Z) and K–A line (± its standard error over runs; "
              "|offset/se| > 2 means the method's runs do not lie on the reference's curve).", "",
              "| method | ν(Z): R² (runs) | ν off ref. ν(Z) | α ± se | β ± se | K–A R² | K off ref. line |",
              "|---|---|---|---|---|---|---|"]
    for m in order:
        f = fits[m]
        (on, ose, _), (ok, kse, _) = f["off_nu"], f["off_k"]
        _, n, a, ase, b, bse, r2 = f["ka"]
        lines.append(f"| {m} | {_f(f['nu_z']['r2'], 3)} ({f['nu_z']['n']}) | {on:+.4f} ± {_f(ose)} | "
                     f"{_f(a, 3)} ± {_f(ase, 3)} | {_f(b, 3)} ± {_f(bse, 3)} | {_f(r2, 3)} | {ok:+.4f} ± {_f(kse)} |")
    lines += ["", f"## How far each method moves each measure from {ref}", "",
              "Per (μ, b): the method's mean minus the reference's, in units of the difference's standard "
              "error. Summary per measure and μ: the mean difference over b, and over the points with at least two "
              "seeds of both methods the mean z, the largest |z| and how many are more than 2 se apart.", "",
              "| method | measure | μ | mean difference | mean z | max abs z | abs z > 2 |", "|---|---|---|---|---|---|---|"]
    for (m, col, mu), d in diffs.groupby(["method", "measure", "mu"], sort=False):
        sym = d["symbol"].iloc[0]
        z = d["z"][np.isfinite(d["z"])]  # a point with one seed of either method has no se
        zs = (f"{z.mean():+.2f} | {z.abs().max():.2f} | {int((z.abs() > 2).sum())} of {len(z)}" if len(z)
              else "– | – | – (one seed)")
        lines.append(f"| {m} | {sym} | {mu:g} | {d['difference'].mean():+.4f} ({len(d)} points) | {zs} |")
    lines += ["", f"## K at μ = {PLATEAU_MU:g}", "",
              "The one value of the study that deposition does not reproduce is K on the μ = 0.08 plateau "
              "(the paper ≈ 0.8). K, mean ± std over seeds:", "",
              "| b | " + " | ".join(order) + " |", "|---|" + "---|" * len(order)]
    at = g[np.isclose(g["mu"], PLATEAU_MU)]
    for b in sorted(at["b"].unique()):
        cells = []
        for m in order:
            r = at[(at["method"] == m) & (at["b"] == b)]
            cells.append(f"{r['K_mean'].iloc[0]:.3f} ± {_f(r['K_std'].iloc[0], 3)}" if len(r) else "–")
        lines.append(f"| {b:g} | " + " | ".join(cells) + " |")
    if rates is not None:
        lines += ["", f"## The rain's rate (μ = {rates['mu'].iloc[0]:g}, b = {rates['b'].iloc[0]:g})", "",
                  "Pluviation at three rates [kg/(m·s) per metre of width]; ∞ is deposition, the limit of a rate "
                  "too high to resolve. Mean ± std over seeds; p: Welch's t-test between the slowest and the "
                  "fastest finite rate.", "",
                  "| rate | runs | ν | Z | K | A |", "|---|---|---|---|---|---|"]
        for _, r in rates.iterrows():
            rate = "∞ (deposition)" if not np.isfinite(r["pluviation_rate"]) else f"{r['pluviation_rate']:g}"
            lines.append(f"| {rate} | {int(r['n_runs'])} | " + " | ".join(
                f"{r[f'{c}_mean']:.4f} ± {_f(r[f'{c}_std'])}" for c, _, _ in MEASURES) + " |")
        every = rates.attrs["runs"]
        finite = sorted(x for x in every["rate"].unique() if np.isfinite(x))
        if len(finite) >= 2:
            slow, fast = (every[every["rate"] == x] for x in (finite[0], finite[-1]))
            lines += ["", "p (rate " + f"{finite[0]:g} against {finite[-1]:g}): " + ", ".join(
                f"{sym} {welch_p(slow[c], fast[c]):.2g}" for c, sym, _ in MEASURES)]
    return "\n".join(lines) + "\n"


def methods_study(out_dir, methods, rate_dir=None, formats=("png",)) -> dict:
    out = Path(out_dir)
    order = [m for m, _ in methods]
    runs = load(methods)
    g = grouped(runs)
    found = findings(runs, order)
    fits = curves(runs, order)
    diffs = differences(g, order)
    rates = None
    if rate_dir is not None:
        pluv = next((m for m in order if m == "pluviation"), None)
        if pluv is None:
            raise PostprocError("--rate needs a method labelled pluviation")
        rates = rate_study(runs, Path(rate_dir), pluv, order[0])
    io.write_csv(out / io.SUMMARY_METHODS_CSV, g)
    if rates is not None:
        io.write_csv(out / io.RATE_CSV, rates)
    io.write_text(out / io.COMPARISON_MD, markdown(order, runs, g, found, fits, diffs, rates))
    fig_dir = out / io.FIGURES_DIR
    drawn = []
    for col, sym, _ in MEASURES:
        drawn += figures.methods_vs_b(g, col, sym, order, fig_dir / f"{FIGURE_STEM[col]}_vs_b", formats)
    drawn += figures.methods_scatter(runs, "coordination_number", "volume_fraction", order,
                                     {m: fits[m]["nu_z"]["coef"] for m in order},
                                     "coordination number Z (no rattlers) [–]", "volume fraction ν [–]",
                                     fig_dir / "nu_vs_Z", formats)
    drawn += figures.methods_scatter(runs, "A", "K", order,
                                     {m: [-fits[m]["ka"][2], fits[m]["ka"][4]] for m in order},
                                     "normal-force anisotropy A [–]", "K = σ_h/σ_v [–]",
                                     fig_dir / "K_vs_A", formats)
    if rates is not None:
        drawn += figures.rate_study(rates, [(c, s) for c, s, _ in MEASURES], fig_dir / "rate", formats)
    return dict(runs=runs, groups=g, findings=found, fits=fits, differences=diffs, rates=rates, figures=drawn)

