"""Aggregate a sweep: ``summary.csv``, sweep figures and ``comparison.md``.

A *run folder* is any folder below the sweep folder holding
``summary.json`` and either ``contacts.csv`` (a run with its exports) or
``analysis.json`` (a published run, as ``postproc publish`` writes them:
its analysis is the record); ``deposited/`` (the state after deposition) and
``figures/`` folders are never runs themselves.  Each run with exports is
analysed (or its ``analysis.json`` reused when newer than its inputs).

Where a (mu, b) point has several seeds the figures show the mean with an
error bar of one sample standard deviation (ddof = 1) over the seeds;
single-seed points have no bar.  Trend checks and the plateau values use
these per-(mu, b) means; the K-A and nu-Z fits use every run.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from . import analyze, io, measures
from .errors import PostprocError

SUMMARY_CSV = "summary.csv"
GROUPED_CSV = "summary_grouped.csv"
COMPARISON_MD = "comparison.md"
SWEEP_FIGURES = ("nu_vs_b", "Z_vs_b", "nu_vs_Z", "fabric_polar", "K_vs_b", "A_vs_b",
                 "fn_angular", "K_vs_A", "pfn")
FORMATS = ("png", "pdf")

#: Values reported by the paper the study reproduces.
PAPER = {"nu": 0.83, "Z": 3.9, "K": 0.8, "alpha": 1.391, "beta": 0.997, "r2": 0.989}
PLATEAU_MU = 0.08
REFERENCE_MU = 0.36
DEFAULT_FABRIC_PAIRS = ((0.08, 0.02), (0.36, 0.05), (0.70, 0.15))
#: R^2 of one quadratic nu(Z) over all runs above which the data "collapse".
COLLAPSE_R2 = 0.9

SUMMARY_COLUMNS = (
    "run", "scenario", "method", "b", "mu", "seed", "n", "n_particles", "n_contacts",
    "volume_fraction", "coordination_number", "coordination_number_all",
    "rattler_fraction", "sigma_v", "sigma_h", "K", "A", "A_stderr", "A_r2",
    "fabric_anisotropy", "fabric_direction_deg", "weak_contact_fraction", "fn_relative_std",
    "mean_fn", "converged", "engine", "engine_variant",
)
#: What a run is (its scenario and the method that prepared it): runs of different kinds are
#: never averaged together, and within a sweep of one kind the tables are those of (mu, b) alone.
KIND_COLUMNS = ("scenario", "method")
#: Columns of summary.csv that hold text, not numbers.
_TEXT_COLUMNS = ("run", "scenario", "method", "converged", "engine", "engine_variant", "error")
#: Quantities averaged per (scenario, method, mu, b) in summary_grouped.csv and the figures.
GROUPED = ("volume_fraction", "coordination_number", "coordination_number_all",
           "rattler_fraction", "K", "A", "fabric_anisotropy", "weak_contact_fraction",
           "fn_relative_std")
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
                         if d not in (analyze.DEPOSITED_DIR, analyze.FIGURES_DIR)
                         and not os.path.isfile(os.path.join(root, d, "summary.csv")))
        if io.SUMMARY in files and (io.CONTACTS in files or analyze.ANALYSIS_FILE in files):
            # a run's subfolders are its own intermediate states (deposited/, prepared/, ...), not runs
            dirs[:] = []
            if _state(Path(root)) in (None, "final"):
                runs.append(Path(root))
    return sorted(runs, key=lambda p: str(p.relative_to(sweep)))


def pfn_relative_std(pfn: dict) -> float:
    """Standard deviation of f_n/<f_n>, from the run's P(f_n) histogram (bins of 0.1: the
    binning adds about 0.1**2/12 to the variance, negligible beside a width of order 0.6)."""
    x = np.asarray(pfn.get("bin_centres", []), float)
    p = np.asarray(pfn.get("density", []), float)
    if not len(x) or not np.isfinite(p).all():
        return math.nan
    w = pfn.get("bin_width") or (x[1] - x[0] if len(x) > 1 else math.nan)
    m1, m2 = float(np.sum(p * x * w)), float(np.sum(p * x * x * w))
    return math.sqrt(max(m2 - m1 * m1, 0.0)) if math.isfinite(m1) else math.nan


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
            rows.append({"run": name, **(analyze.run_kind(summary) if summary else {}), "error": str(exc)})
            continue
        row = {c: a.get(c) for c in SUMMARY_COLUMNS if c != "run"}
        row["run"] = name
        # from summary.json, not the analysis: a published analysis.json predates these keys
        row.update(analyze.run_kind(summary))
        row["fn_relative_std"] = pfn_relative_std(a.get("pfn") or {})
        for k, v in (a.get("simulation") or {}).items():
            row[f"sim_{k}"] = v
        dep = path / analyze.DEPOSITED_DIR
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
    missing = {k: v for k, v in analyze.DEFAULT_KIND.items()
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


# --------------------------------------------------------------------------
# checks against the paper
# --------------------------------------------------------------------------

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


def _slopes(groups, quantity):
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


#: a slope counts as a trend when it is this many standard errors from zero
TREND_SE = 2.0


def _trend(groups, quantity, sign):
    """Does ``quantity`` move with b in the direction ``sign`` at every μ? yes: at every μ the slope
    has that sign and lies more than TREND_SE standard errors from zero; no: at some μ it has the
    other sign that clearly; not resolved: some slope is within TREND_SE se of zero (a flat line is
    not a fall)."""
    slopes = _slopes(groups, quantity)
    if not slopes:
        return "n/a (not enough data)", "needs ≥ 2 values of b at one μ"
    resolved = {mu: (abs(s) > TREND_SE * se if math.isfinite(se) else False) for mu, (s, se) in slopes.items()}
    wrong = [mu for mu, (s, _) in slopes.items() if resolved[mu] and np.sign(s) != sign]
    flat = [mu for mu in slopes if not resolved[mu]]
    detail = ", ".join(f"μ={mu:g}: {s:+.3g}" + (f" ± {se:.2g}" if math.isfinite(se) and se > 0 else "")
                       for mu, (s, se) in slopes.items())
    verdict = ("no" if wrong else
               f"not resolved at μ = {', '.join(f'{mu:g}' for mu in flat)} (slope within {TREND_SE:g} se of 0)"
               if flat else "yes")
    return verdict, f"slope d/db per μ (± se): {detail}"


def trends(groups, runs) -> list[tuple[str, str, str]]:
    """Qualitative checks: (check, yes/no/n/a, detail)."""
    rows = [("ν falls as b grows", *_trend(groups, "volume_fraction", -1)),
            ("Z falls as b grows", *_trend(groups, "coordination_number", -1)),
            ("K falls as b grows", *_trend(groups, "K", -1)),
            ("A grows with b", *_trend(groups, "A", +1))]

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
    rows.append(("fabric anisotropy a_c grows with b", *_trend(groups, "fabric_anisotropy", +1)))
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
        result, _ = _trend(above, col, +1)
        _, detail = _trend(groups, col, +1)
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


def seed_scatter_markdown(groups, reference, label) -> list[str]:
    """Each point of this sweep against the same (μ, b) of ``reference`` (mean ± std)."""
    lines = [f"## Against the seed scatter ({label})", "",
             "Each point here beside the same (μ, b) in the reference sweep: its mean ± sample std "
             "over seeds, and (ours − mean)/std. |z| > 2 is outside the seed scatter.", "",
             "| μ | b | ν ours | ν ref | z | Z ours | Z ref | z | K ours | K ref | z | A ours | A ref | z |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    ref = reference.set_index(["mu", "b"])
    quantities = (("volume_fraction", 4, "ν"), ("coordination_number", 3, "Z"), ("K", 3, "K"), ("A", 3, "A"))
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


# --------------------------------------------------------------------------
# driver
# --------------------------------------------------------------------------

def write_figures(sweep: Path, runs, groups, analyses, formats=FORMATS,
                  fabric_pairs=DEFAULT_FABRIC_PAIRS, mu_ref=REFERENCE_MU,
                  reference=None, reference_label=None) -> list[Path]:
    from . import figures

    out = sweep / "figures"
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


def reference_groups(reference_dir):
    """Per-(μ, b) means and stds of another sweep (say the same points over seeds), and its label."""
    ref_runs = collect_good([reference_dir])
    n = ref_runs["n"].dropna().unique()
    seeds = with_kind(ref_runs).groupby([*KIND_COLUMNS, "mu", "b"]).size()
    label = (f"{Path(reference_dir).name}: " + (f"{int(n[0]):,} disks, " if len(n) == 1 else "")
             + f"±1 std over {int(seeds.min())}" + (f"–{int(seeds.max())}" if seeds.max() != seeds.min() else "")
             + " seeds")
    return group_means(ref_runs), label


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
    runs, analyses = collect(sweep, force=force, run_figures=run_figures, strict=strict)
    kinds = set(runs.loc[runs["error"] == "", "scenario"].dropna())
    if kinds == {"biaxial"}:  # a sweep of strength tests: its own tables, and Jaky's rule against the reference
        from .strength import aggregate_strength
        return aggregate_strength(sweep, runs, analyses, reference=reference, full_size=full_size,
                                  formats=formats)
    if full_size:
        raise PostprocError(f"{sweep}: --full-size sets a full-size K beside Jaky's rule, for a sweep of "
                            f"biaxial tests only (this one holds {', '.join(sorted(map(str, kinds))) or 'no run'})")
    if kinds == {"repose"}:  # a sweep of heaps: the angle of repose
        from .heaps import aggregate_heaps
        return aggregate_heaps(sweep, runs, analyses, formats=formats)
    if kinds == {"avalanche"}:  # a sweep of tilted boxes: the avalanche and rest angles
        from .heaps import aggregate_avalanches
        return aggregate_avalanches(sweep, runs, analyses, formats=formats)
    if len(kinds) > 1 and kinds != {"packing"}:  # no one report fits runs of several scenarios
        io.write_csv(sweep / SUMMARY_CSV, runs)
        io.write_text(sweep / COMPARISON_MD, f"# {sweep.name}\n\nThis folder holds runs of several scenarios "
                      f"({', '.join(sorted(kinds))}): summary.csv lists them all; aggregate each scenario's runs in "
                      f"a folder of their own for its report, and `python3 -m postproc compare-engines` compares "
                      f"engines across them.\n")
        good = runs[runs["error"] == ""]
        return {"runs": runs, "groups": None, "figures": [], "n_runs": len(good),
                "n_skipped": int((runs["error"] != "").sum())}
    ref, ref_label = reference_groups(reference) if reference else (None, None)
    good = runs[runs["error"] == ""]
    if good.empty:
        raise PostprocError(f"{sweep}: no run could be analysed "
                            f"(first error: {runs['error'].iloc[0]})")
    skipped = list(runs.loc[runs["error"] != "", ["run", "error"]].itertuples(index=False))
    groups = group_means(good)
    io.write_csv(sweep / SUMMARY_CSV, runs)
    io.write_csv(sweep / GROUPED_CSV, groups)
    figs = write_figures(sweep, runs, groups, analyses, formats, fabric_pairs, mu_ref,
                         ref, ref_label)
    io.write_text(sweep / COMPARISON_MD, comparison_markdown(runs, groups, skipped, ref,
                                                             ref_label or "reference"))
    return {"runs": runs, "groups": groups, "figures": figs,
            "n_runs": len(good), "n_skipped": len(skipped)}
