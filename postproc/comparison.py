"""comparison.md of a sweep of packings: the paper's values beside ours, the K-A fit, the trend
checks, the paper's figures and ours, the seed scatter of a reference sweep, and the per-(μ, b)
means.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from .paper import (PAPER, PAPER_FIGURES, PLATEAU_MU, k_a_fit, k_a_fit_errors, k_a_fit_subsets, more_trends,
                    trends)
from .stats import KIND_COLUMNS, MEASURES

def seed_scatter_markdown(groups, reference, label) -> list[str]:
    """Each point of this sweep against the same (μ, b) of ``reference`` (mean ± std)."""
    lines = [f"## Against the seed scatter ({label})", "",
             "Each point here beside the same (μ, b) in the reference sweep: its mean ± sample std "
             "over seeds, and (ours − mean)/std. |z| > 2 is outside the seed scatter.", "",
             "| μ | b | ν ours | ν ref | z | Z ours | Z ref | z | K ours | K ref | z | A ours | A ref | z |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    ref = reference.set_index(["mu", "b"])
    quantities = tuple((col, digits, label) for col, label, digits in MEASURES)
    diffs = {q: [] for q, _, _ in quantities}
    for _, g in groups.sort_values(["mu", "b"]).iterrows():
        key = (g["mu"], g["b"])
        if key not in ref.index:
            continue
        r = ref.loc[key]
        cells = []
        for q, d, _ in quantities:
            ours, m, sd = g[f"{q}_mean"], r[f"{q}_mean"], r[f"{q}_std"]
            z = (ours - m) / sd if math.isfinite(sd) and sd > 0 else math.nan
            cells += [_fmt(ours, d), f"{_fmt(m, d)} ± {_fmt(sd, d)}", _fmt(z, 1)]
            if math.isfinite(ours) and math.isfinite(m):
                diffs[q].append(ours - m)
        lines.append(f"| {g['mu']:g} | {g['b']:g} | " + " | ".join(cells) + " |")
    lines += ["", *systematic_shift_markdown(diffs, quantities)]
    return lines + [""]


def systematic_shift_markdown(diffs: dict, quantities) -> list[str]:
    """Whether ours sits off the reference the same way at every point (a sign test).

    One point's z says whether it is outside the seed scatter; a difference of one sign at
    nearly every point is a shift even where each z is small. The sign test
    (``scipy.stats.binomtest``, two-sided, ties dropped) gives how likely chance alone is to
    put that many points on one side. ``quantities``: (column, decimals, label) per measure."""
    n_points = max((len(v) for v in diffs.values()), default=0)
    if n_points < 2:
        return []
    lines = ["Systematic shift: ours − reference over the points above, and how many lie above the "
             "reference (sign test: how likely seed scatter alone is to put that many on one side).", "",
             "| quantity | points | mean ours − ref | min | max | above ref | sign test p |",
             "|---|---|---|---|---|---|---|"]
    for q, d, label in quantities:
        v = np.asarray(diffs.get(q, []), float)
        if len(v) < 2:
            continue
        above, below = int(np.sum(v > 0)), int(np.sum(v < 0))
        p = stats.binomtest(above, above + below, 0.5).pvalue if above + below else math.nan
        lines.append(f"| {label} | {len(v)} | {v.mean():+.{d}f} | {v.min():+.{d}f} | {v.max():+.{d}f} | "
                     f"{above} of {len(v)} | {p:.2g} |")
    return lines


def _fmt(x, digits=3):
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _diff(ours, paper, digits=3):
    return "n/a" if not math.isfinite(ours) else f"{ours - paper:+.{digits}f}"


def comparison_markdown(runs, groups, skipped, reference=None, reference_label="reference") -> str:
    """Text of comparison.md: paper values beside ours, then trend checks."""
    good = runs[runs["error"] == ""]
    lines = ["# Comparison with the paper", "",
             f"Runs analysed: {len(good)}"
             + (f" (skipped: {len(skipped)})" if skipped else "")
             + f"; μ values: {', '.join(f'{m:g}' for m in sorted(good['mu'].dropna().unique())) or 'n/a'}"
             + f"; b values: {', '.join(f'{b:g}' for b in sorted(good['b'].dropna().unique())) or 'n/a'}.",
             "Per-(μ, b) values are means over seeds; figure error bars are ±1 sample "
             "standard deviation over seeds.", ""]

    plateau = groups[np.isclose(groups["mu"], PLATEAU_MU, atol=1e-9)] if len(groups) else groups
    lines += [f"## Plateau values at μ = {PLATEAU_MU:g}", ""]
    if len(plateau):
        row = plateau.sort_values("b").iloc[-1]
        lines.append(f"Ours: mean over {int(row['n_runs'])} run(s) at the largest b "
                     f"present, b = {row['b']:g}.")
        ours = {"nu": row["volume_fraction_mean"], "Z": row["coordination_number_mean"],
                "K": row["K_mean"]}
    else:
        lines.append(f"No run at μ = {PLATEAU_MU:g}.")
        ours = {"nu": math.nan, "Z": math.nan, "K": math.nan}
    lines += ["", "| quantity | paper | ours | ours − paper |", "|---|---|---|---|"]
    for key, label in (("nu", "volume fraction ν"), ("Z", "coordination number Z"),
                       ("K", "K = σ_h/σ_v")):
        lines.append(f"| {label} | {PAPER[key]:g} | {_fmt(ours[key])} | "
                     f"{_diff(ours[key], PAPER[key])} |")

    alpha, beta, r2, fit = k_a_fit(good)
    lines += ["", "## K–A relation, fit K = −αA + β over all runs", ""]
    if not math.isfinite(alpha):
        lines.append("n/a (not enough data): the fit needs ≥ 2 distinct values of A.")
        lines.append("")
    lines += ["| parameter | paper | ours | ours − paper |", "|---|---|---|---|"]
    for key, value in (("alpha", alpha), ("beta", beta), ("r2", r2)):
        label = {"alpha": "α", "beta": "β", "r2": "R²"}[key]
        lines.append(f"| {label} | {PAPER[key]:g} | {_fmt(value)} | {_diff(value, PAPER[key])} |")
    se = k_a_fit_errors(good)
    if se is not None:
        a_se, b_se = se
        lines += ["", f"Standard errors of our fit (`scipy.stats.linregress`): α ± {a_se:.3f}, "
                  f"β ± {b_se:.3f}; the paper's α is {(PAPER['alpha'] - alpha) / a_se:+.1f} and its β "
                  f"{(PAPER['beta'] - beta) / b_se:+.1f} of them from ours."]
    subsets = k_a_fit_subsets(good)
    if len(subsets) > 1:
        lines += ["", "The paper does not say which runs its fit is over. The same fit over parts of ours:",
                  "", "| runs | n | α | β | R² |", "|---|---|---|---|---|"]
        for label, n, a, a_se, b, b_se, rr in subsets:
            lines.append(f"| {label} | {n} | {a:.3f} ± {a_se:.3f} | {b:.3f} ± {b_se:.3f} | {rr:.3f} |")
    lines += ["", "Isotropic theory for comparison: K = (1 − A/2)/(1 + A/2) "
              "(slope −1 and intercept 1 at A = 0).", ""]

    checks = trends(groups, good) + more_trends(groups, good)
    lines += ["## Qualitative trends", "", "| check | result | detail |", "|---|---|---|"]
    for check, result, detail in checks:
        lines.append(f"| {check} | {result} | {detail} |")

    result = {check: res for check, res, _ in checks}
    lines += ["", "## The paper's figures and ours", "",
              "| paper | quantity | the paper says | ours | check |", "|---|---|---|---|---|"]
    for fig, quantity, ours, says, check in PAPER_FIGURES:
        res = (result.get(check, "n/a") if check else
               f"α = {_fmt(alpha)}, β = {_fmt(beta)}, R² = {_fmt(r2)}")
        links = ", ".join(f"[{f}](figures/{f}.png)" for f in ((ours,) if isinstance(ours, str) else ours))
        lines.append(f"| {fig} | {quantity} | {says} | {links} | {res} |")
    lines.append("")
    if reference is not None and len(reference):
        lines += seed_scatter_markdown(groups, reference, reference_label)

    if len(groups):
        # two methods at one (μ, b) are two rows: which is which must be said
        kinds = [k for k in KIND_COLUMNS if k in groups.columns and groups[k].nunique() > 1]
        lines += ["", "## Per-(μ, b) means", "",
                  "| " + "".join(f"{k} | " for k in kinds) + "μ | b | runs | ν | Z | K | A | a_c |",
                  "|" + "---|" * (len(kinds) + 8)]
        for _, g in groups.sort_values(["mu", "b", *kinds]).iterrows():
            lines.append("| " + "".join(f"{g[k]} | " for k in kinds)
                         + f"{g['mu']:g} | {g['b']:g} | {int(g['n_runs'])} | "
                         f"{_fmt(g['volume_fraction_mean'], 4)} | "
                         f"{_fmt(g['coordination_number_mean'])} | {_fmt(g['K_mean'])} | "
                         f"{_fmt(g['A_mean'])} | {_fmt(g['fabric_anisotropy_mean'])} |")
    if skipped:
        lines += ["", "## Skipped runs", ""]
        lines += [f"- `{name}`: {err}" for name, err in skipped]
    return "\n".join(lines) + "\n"
