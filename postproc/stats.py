"""Statistics over runs: seed means and their errors, Welch's test, slopes against b and the
verdict a trend gets, and the per-(scenario, method, μ, b) means of the packing's measures.

Pure functions of tables (no files read or written): every study module uses these, so that a
mean, an error bar or a trend means the same in every table postproc writes.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats

from . import recorded

#: The packing's measures the studies compare: (column, symbol, decimals shown).
MEASURES = (("volume_fraction", "ν", 4), ("coordination_number", "Z", 3), ("K", "K", 3), ("A", "A", 3))
#: What a run is (its scenario and the method that prepared it): runs of different kinds are
#: never averaged together, and within a sweep of one kind the tables are those of (mu, b) alone.
KIND_COLUMNS = ("scenario", "method")
#: Quantities averaged per (scenario, method, mu, b) in summary_grouped.csv and the figures.
GROUPED = ("volume_fraction", "coordination_number", "coordination_number_all",
           "rattler_fraction", "K", "A", "fabric_anisotropy", "weak_contact_fraction",
           "fn_relative_std")
#: a slope counts as a trend when it is this many standard errors from zero
TREND_SE = 2.0


def seed_stats(values) -> tuple[float, float, int]:
    """Mean, standard error (sample std, ddof = 1, over √n; NaN below 2) and count of the finite
    values."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    se = float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1 else math.nan
    return (float(np.mean(v)) if len(v) else math.nan), se, len(v)


def welch_p(a, b) -> float:
    """Two-sided p of Welch's t-test between two sets of runs (nan with < 2 runs in either)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < 2 or len(b) < 2:
        return math.nan
    with warnings.catch_warnings():  # runs that agree to roundoff: scipy warns, and p says so
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.ttest_ind(a, b, equal_var=False).pvalue)


def with_kind(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with :data:`KIND_COLUMNS` filled in (a table built without them is the study's
    packings by deposition, as every run was before these parameters existed)."""
    missing = {k: recorded.UNRECORDED[k] for k in KIND_COLUMNS
               if k not in runs.columns or runs[k].isna().any()}
    if not missing:
        return runs
    runs = runs.copy()
    for k, v in missing.items():
        runs[k] = runs[k].fillna(v) if k in runs.columns else v
    return runs


def group_means(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean, sample std and seed count of :data:`GROUPED` per (scenario, method, mu, b).

    Columns and rows in the order (scenario, method, mu, b): a sweep of one method gives the
    per-(mu, b) table it gave before the method was a key, with two more columns in front."""
    keys = [*KIND_COLUMNS, "mu", "b"]
    cols = [c for c in GROUPED if c in runs.columns]
    ok = with_kind(runs).dropna(subset=["mu", "b"])
    if ok.empty:
        return pd.DataFrame(columns=keys + ["n_runs"]
                            + [f"{c}_{s}" for c in cols for s in ("mean", "std")])
    g = ok.groupby(keys)[cols].agg(["mean", "std"])
    g.columns = [f"{c}_{s}" for c, s in g.columns]
    g["n_runs"] = ok.groupby(keys).size()
    return g.reset_index()


def slopes(groups, quantity):
    """{μ: (slope, its standard error) of a straight line through the per-(μ, b) means against b}
    (≥ 2 b only; the standard error is scipy's, from the means' scatter about the line, 0 with
    two b and NaN when every mean is the same)."""
    out = {}
    col = f"{quantity}_mean"
    for mu, g in groups.groupby("mu"):
        ok = g[["b", col]].astype(float).dropna()
        if ok["b"].nunique() < 2:
            continue
        if ok[col].nunique() < 2:
            out[mu] = (0.0, math.nan)
            continue
        fit = stats.linregress(ok["b"], ok[col])
        out[mu] = (float(fit.slope), float(fit.stderr))
    return out


def trend(groups, quantity, sign):
    """Does ``quantity`` move with b in the direction ``sign`` at every μ? yes: at every μ the slope
    has that sign and lies more than TREND_SE standard errors from zero; no: at some μ it has the
    other sign that clearly; not resolved: some slope is within TREND_SE se of zero (a flat line is
    not a fall)."""
    found = slopes(groups, quantity)
    if not found:
        return "n/a (not enough data)", "needs ≥ 2 values of b at one μ"
    resolved = {mu: (abs(s) > TREND_SE * se if math.isfinite(se) else False) for mu, (s, se) in found.items()}
    wrong = [mu for mu, (s, _) in found.items() if resolved[mu] and np.sign(s) != sign]
    flat = [mu for mu in found if not resolved[mu]]
    detail = ", ".join(f"μ={mu:g}: {s:+.3g}" + (f" ± {se:.2g}" if math.isfinite(se) and se > 0 else "")
                       for mu, (s, se) in found.items())
    verdict = ("no" if wrong else
               f"not resolved at μ = {', '.join(f'{mu:g}' for mu in flat)} (slope within {TREND_SE:g} se of 0)"
               if flat else "yes")
    return verdict, f"slope d/db per μ (± se): {detail}"
