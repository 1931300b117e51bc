"""The study's checks against the paper it reproduces: the paper's values, the K-A and ν-Z fits,
and the qualitative trends its figures show, as (check, verdict, detail) rows.

Used by the packing sweep's comparison.md and by the methods study, which asks the same questions
of every packing method.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from . import measures
from .stats import trend

#: Values reported by the paper the study reproduces.
PAPER = {"nu": 0.83, "Z": 3.9, "K": 0.8, "alpha": 1.391, "beta": 0.997, "r2": 0.989}
PLATEAU_MU = 0.08
#: R^2 of one quadratic nu(Z) over all runs above which the data "collapse".
COLLAPSE_R2 = 0.9


def k_a_fit(runs):
    """Linear fit K = -alpha A + beta over all runs: (alpha, beta, r2, fit)."""
    fit = measures.polyfit_r2(runs["A"], runs["K"], 1)
    return -fit["coef"][0], fit["coef"][1], fit["r2"], fit


def _k_a_line(runs):
    """scipy's linregress of K on A over the usable runs, or None with fewer than 3 of them or
    a single value of A."""
    ok = runs[["A", "K"]].astype(float).dropna()
    if len(ok) < 3 or ok["A"].nunique() < 2:
        return None
    return stats.linregress(ok["A"], ok["K"]), len(ok)


def k_a_fit_errors(runs):
    """Standard errors (alpha, beta) of the K-A line, or None with fewer than 3 usable runs."""
    line = _k_a_line(runs)
    return None if line is None else (line[0].stderr, line[0].intercept_stderr)


def k_a_fit_subsets(runs):
    """The K-A line over all runs, each μ alone and μ above the smallest: [(label, n_runs,
    alpha, alpha_se, beta, beta_se, r2)], a subset with fewer than 3 usable runs left out. The
    paper does not say which runs its Fig. 9 fits, and its later text speaks only of μ = 0.36:
    which subset reproduces its α and β is evidence of what it fitted."""
    mus = sorted(runs["mu"].astype(float).dropna().unique())
    subsets = [("all runs", runs)] + [(f"μ = {mu:g}", runs[runs["mu"] == mu]) for mu in mus]
    if len(mus) > 2:
        subsets.append((f"μ ≥ {mus[1]:g}", runs[runs["mu"] >= mus[1]]))
    out = []
    for label, d in subsets:
        line = _k_a_line(d)
        if line is not None:
            f, n = line
            out.append((label, n, -f.slope, f.stderr, f.intercept, f.intercept_stderr, f.rvalue ** 2))
    return out


def nu_z_fit(runs):
    """Single ν(Z) fit over all runs: quadratic, linear with 2 distinct Z."""
    z = runs["coordination_number"].to_numpy(float)
    nu = runs["volume_fraction"].to_numpy(float)
    distinct = len(np.unique(z[np.isfinite(z) & np.isfinite(nu)]))
    return measures.polyfit_r2(z, nu, 2 if distinct >= 3 else 1)


def trends(groups, runs) -> list[tuple[str, str, str]]:
    """Qualitative checks: (check, yes/no/n/a, detail)."""
    rows = [("ν falls as b grows", *trend(groups, "volume_fraction", -1)),
            ("Z falls as b grows", *trend(groups, "coordination_number", -1)),
            ("K falls as b grows", *trend(groups, "K", -1)),
            ("A grows with b", *trend(groups, "A", +1))]

    ranges = {}
    for mu, g in groups.groupby("mu"):
        v = g["volume_fraction_mean"].dropna()
        if g.loc[v.index, "b"].nunique() >= 2:
            ranges[mu] = float(v.max() - v.min())
    low = [mu for mu in ranges if math.isclose(mu, PLATEAU_MU, abs_tol=1e-9)]
    high = [mu for mu in ranges if mu > PLATEAU_MU + 1e-9]
    if low and high:
        r0 = ranges[low[0]]
        ok = all(ranges[mu] > r0 for mu in high)
        detail = "range of ν over b: " + ", ".join(f"μ={mu:g}: {ranges[mu]:.4f}"
                                                   for mu in sorted(ranges))
        rows.append(("effect of b small at μ=0.08, larger at higher μ",
                     "yes" if ok else "no", detail))
    else:
        rows.append(("effect of b small at μ=0.08, larger at higher μ",
                     "n/a (not enough data)", "needs ≥ 2 b at μ=0.08 and at a higher μ"))

    ok = runs.dropna(subset=["volume_fraction", "coordination_number"])
    if ok["mu"].nunique() >= 2 and len(ok) >= 4:
        fit = nu_z_fit(ok)
        if math.isfinite(fit["r2"]):
            rows.append(("ν against Z collapses onto one curve",
                         "yes" if fit["r2"] >= COLLAPSE_R2 else "no",
                         f"R² of one {'quadratic' if len(fit['coef']) == 3 else 'linear'} "
                         f"fit ν(Z) over {fit['n']} runs = {fit['r2']:.3f} "
                         f"(yes if ≥ {COLLAPSE_R2})"))
            return rows
    rows.append(("ν against Z collapses onto one curve", "n/a (not enough data)",
                 "needs ≥ 4 runs over ≥ 2 values of μ"))
    return rows


#: |θ_c − principal direction| below which a fabric counts as aligned with the principal
#: stresses (vertical 90°, horizontal 0°/180°), and the a_c above which θ_c means anything
ALIGN_DEG = 20.0
ALIGN_MIN_AC = 0.05
#: mean |K − (1 − A/2)/(1 + A/2)| below which the isotropic relation is said to hold
ISOTROPIC_TOL = 0.05


def more_trends(groups, runs) -> list[tuple[str, str, str]]:
    """The paper's other claims: fabric, force distribution, isotropic K(A)."""
    rows = []
    ac = {mu: float(g["fabric_anisotropy_mean"].mean()) for mu, g in groups.groupby("mu")}
    if len(ac) >= 2:
        mus = sorted(ac)
        ok = all(ac[a] <= ac[b] for a, b in zip(mus, mus[1:]))
        rows.append(("fabric anisotropy a_c grows with μ (most isotropic at the smallest μ)",
                     "yes" if ok else "no",
                     "mean a_c over b: " + ", ".join(f"μ={mu:g}: {ac[mu]:.3f}" for mu in mus)))
    else:
        rows.append(("fabric anisotropy a_c grows with μ (most isotropic at the smallest μ)",
                     "n/a (not enough data)", "needs ≥ 2 values of μ"))
    rows.append(("fabric anisotropy a_c grows with b", *trend(groups, "fabric_anisotropy", +1)))
    sel = runs[runs["fabric_anisotropy"] >= ALIGN_MIN_AC]
    if len(sel):
        th = sel["fabric_direction_deg"].to_numpy(float) % 180.0
        off = np.minimum.reduce([np.abs(th - 90.0), th, 180.0 - th])
        n_ok = int(np.sum(off <= ALIGN_DEG))
        vertical = int(np.sum(np.abs(th - 90.0) <= ALIGN_DEG))
        rows.append((f"fabric direction along a principal stress (within {ALIGN_DEG:g}°)",
                     "yes" if n_ok == len(sel) else ("mostly" if n_ok >= 0.8 * len(sel) else "no"),
                     f"{n_ok} of {len(sel)} runs with a_c ≥ {ALIGN_MIN_AC:g} ({vertical} vertical); "
                     f"largest offset {float(off.max()):.0f}°"))
    else:
        rows.append((f"fabric direction along a principal stress (within {ALIGN_DEG:g}°)",
                     "n/a (not enough data)", f"no run with a_c ≥ {ALIGN_MIN_AC:g}"))
    a = runs["A"].dropna()
    rows.append(("largest normal forces vertical (A > 0)",
                 ("yes" if (a > 0).all() else "no") if len(a) else "n/a (not enough data)",
                 f"A > 0 in {int((a > 0).sum())} of {len(a)} runs"))
    # the paper claims these for μ = 0.36 and 0.70, and finds P(f_n) insensitive to b at μ = 0.08
    above = groups[groups["mu"] > PLATEAU_MU + 1e-9]
    for check, col in (("P(f_n) widens with b at μ > 0.08 (std of f_n/⟨f_n⟩)", "fn_relative_std"),
                       ("more weak contacts (f_n < 0.2⟨f_n⟩) with b at μ > 0.08", "weak_contact_fraction")):
        result, _ = trend(above, col, +1)
        _, detail = trend(groups, col, +1)
        rows.append((check, result, detail))
    ok = runs.dropna(subset=["A", "K"])
    if len(ok):
        dev = ok["K"] - measures.k_isotropic_theory(ok["A"])
        per_mu = {mu: float(d.mean()) for mu, d in dev.groupby(ok["mu"])}
        holds = [mu for mu, d in dev.abs().groupby(ok["mu"]) if d.mean() < ISOTROPIC_TOL]
        rows.append(("isotropic relation K = (1 − A/2)/(1 + A/2) holds "
                     f"(mean |K − K_iso| < {ISOTROPIC_TOL:g})",
                     ("at μ = " + ", ".join(f"{mu:g}" for mu in holds)) if holds else "nowhere",
                     "mean K − K_iso per μ: "
                     + ", ".join(f"μ={mu:g}: {d:+.3f}" for mu, d in sorted(per_mu.items()))))
    return rows


#: The paper's figures, what it says they show, and which figure of ours shows the same quantity.
PAPER_FIGURES = (
    ("Fig. 3", "ν against b, per μ", "nu_vs_b",
     "ν falls with b for every μ; at μ = 0.08 it levels off near 0.83", "ν falls as b grows"),
    ("Fig. 4", "Z against b, per μ", "Z_vs_b",
     "Z falls with b for every μ; at μ = 0.08 near 3.9", "Z falls as b grows"),
    ("Fig. 5", "ν against Z, every run", "nu_vs_Z",
     "ν grows with Z, all runs on one curve", "ν against Z collapses onto one curve"),
    ("Fig. 6", "contact-normal fabric at (μ, b) = (0.08, 0.02), (0.36, 0.05), (0.70, 0.15)",
     "fabric_polar", "nearly isotropic at μ = 0.08; anisotropy grows with μ and b, along the "
     "principal stresses", "fabric anisotropy a_c grows with μ (most isotropic at the smallest μ)"),
    ("Fig. 7", "K against b, per μ", "K_vs_b", "K falls with b", "K falls as b grows"),
    ("Fig. 8", "f_n(θ)/⟨f_n⟩ at μ = 0.36 with 1 − A cos 2θ", ("fn_angular", "A_vs_b"),
     "A grows with b; largest forces at 90°, smallest at 0°", "A grows with b"),
    ("Fig. 9", "K against A, every run", "K_vs_A",
     "K = −1.391·A + 0.997 (R² = 0.989), off the isotropic curve", None),
    ("Fig. 10", "P(f_n/⟨f_n⟩) at μ = 0.36", "pfn",
     "widens with b; more weak contacts with b (at μ = 0.08 insensitive to b)",
     "P(f_n) widens with b at μ > 0.08 (std of f_n/⟨f_n⟩)"),
)
