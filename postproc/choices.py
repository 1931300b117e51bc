"""What each protocol choice moves: runs that differ from the study's protocol in one choice,
against the runs that do not.

``python3 -m postproc choices OUT_DIR DIR [DIR...]`` gathers the runs below the DIRs (with
exports or published), reads each one's protocol parameters from its ``summary.json`` and names
its *variant* by those of :data:`CHOICES` that differ from the study's protocol (``servo_speed=0.01``,
``equilibrium=none``, ...; ``defaults`` when none does). Runs are grouped by (n, b, μ); in each
group every variant is set beside ``defaults``: mean ± standard error over seeds of ν, Z
(rattlers excluded), K and A, the difference, and how likely seed scatter alone is to give it.
A variant run with seeds that ``defaults`` also holds starts from the same placements (and, for
the choices that act after deposition, from the very same deposits), so it is compared seed by
seed over its seeds: the mean of the per-seed differences, its standard error and the paired
t-test's p
(``scipy.stats.ttest_rel``). Otherwise the groups are compared as independent samples: the
difference of means over √(se_v² + se_d²) and Welch's t-test (``scipy.stats.ttest_ind`` with
unequal variances). With 3 seeds a side a t-test has 2 to 4 degrees of freedom, so a difference
of 2 standard errors is not yet p < 0.05. Written: ``OUT_DIR/choices.csv`` and
``OUT_DIR/choices.md``. A group without a ``defaults`` variant is listed without differences.
"""
from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from . import io, recorded
from .errors import PostprocError
from .runs import collect_good
from .stats import MEASURES, seed_stats, welch_p

#: the protocol choices the paper leaves open, and the values of the study's protocol
CHOICES = recorded.STUDY_PROTOCOL
DEFAULT_VARIANT = "defaults"


def variant_of(summary: dict) -> str:
    parts = []
    for key, default in CHOICES.items():
        value = recorded.get(summary, key)
        same = (value == default if isinstance(default, str)
                else isinstance(value, (int, float)) and math.isclose(value, default, rel_tol=1e-9))
        if not same:
            parts.append(f"{key}={value:g}" if isinstance(value, (int, float)) else f"{key}={value}")
    return ", ".join(parts) or DEFAULT_VARIANT


def gather(dirs) -> pd.DataFrame:
    runs = collect_good(dirs)
    runs["variant"] = [variant_of(io.read_json(Path(d) / r / io.SUMMARY))
                       for d, r in zip(runs["source"], runs["run"])]
    return runs.drop_duplicates(subset=["n", "b", "mu", "seed", "variant", "engine_variant"])


def shift(variant: pd.DataFrame, base: pd.DataFrame, col: str) -> dict:
    """How ``col`` moves from ``base`` to ``variant``: diff, its standard error se_diff, z =
    diff/se_diff, the t-test's p and which test (``paired``, over the variant's seeds, when it
    has ≥ 2 and ``base`` holds each of them; else ``welch``)."""
    a = variant.dropna(subset=[col]).drop_duplicates("seed").set_index("seed")[col]
    b = base.dropna(subset=[col]).drop_duplicates("seed").set_index("seed")[col]
    # runs that barely differ (a choice that changes nothing) make scipy warn of cancellation;
    # the p it gives then is near 1 or undefined, which is what the table should show
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _shift(a, b)


def _shift(a: pd.Series, b: pd.Series) -> dict:
    if len(a) >= 2 and set(a.index) <= set(b.index):  # every variant run has its defaults twin
        va, vb = a.to_numpy(float), b.loc[a.index].to_numpy(float)
        diff, se, _ = seed_stats(va - vb)
        p = float(stats.ttest_rel(va, vb).pvalue) if se > 0 else math.nan
        test = "paired"
    else:
        m, se_v, _ = seed_stats(a)
        m0, se0, _ = seed_stats(b)
        diff, se = m - m0, math.hypot(se_v, se0)
        p = welch_p(a, b) if se > 0 else math.nan
        test = "welch"
    z = diff / se if math.isfinite(se) and se > 0 else math.nan
    return dict(diff=diff, se_diff=se, z=z, p=p, test=test)


def compare(runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (n, b, mu), g in runs.groupby(["n", "b", "mu"]):
        base = g[g["variant"] == DEFAULT_VARIANT]
        for variant, v in g.groupby("variant"):
            row = dict(n=int(n), b=b, mu=mu, variant=variant, n_runs=len(v))
            for col, _, _ in MEASURES:
                m, se, k = seed_stats(v[col])
                row[f"{col}_mean"], row[f"{col}_se"] = m, se
                if variant != DEFAULT_VARIANT and len(base):
                    row.update({f"{col}_{k}": x for k, x in shift(v, base, col).items()})
            rows.append(row)
    out = pd.DataFrame(rows)
    order = {DEFAULT_VARIANT: 0}
    out["_o"] = [order.get(v, 1) for v in out["variant"]]
    return out.sort_values(["n", "mu", "b", "_o", "variant"]).drop(columns="_o").reset_index(drop=True)


def markdown(table: pd.DataFrame) -> str:
    lines = ["# What each protocol choice moves", "",
             "Per (n, b, μ), each variant's mean ± standard error over seeds (runs), and in brackets "
             "its difference from `defaults`, that difference in its standard errors and the "
             "t-test's two-sided p. A variant whose seeds `defaults` also has starts from the same "
             "placement and is compared seed by seed over its seeds (paired t-test, marked ⁼); otherwise as two "
             "independent samples (Welch's t-test). **Bold**: p < 0.05, a shift seed scatter alone "
             "gives less than 1 time in 20. With 3 seeds a side the test has 2 to 4 degrees of "
             "freedom, so about 3 to 4 standard errors are needed to reach it.", "",
             "| n | b | μ | variant | runs | " + " | ".join(l for _, l, _ in MEASURES) + " |",
             "|---|---|---|---|---|" + "---|" * len(MEASURES)]
    for _, r in table.iterrows():
        cells = []
        for col, _, d in MEASURES:
            m, se = r[f"{col}_mean"], r[f"{col}_se"]
            cell = f"{m:.{d}f}" + (f" ± {se:.{d}f}" if math.isfinite(se) else "")
            diff = r.get(f"{col}_diff", math.nan)
            if isinstance(diff, float) and math.isfinite(diff):
                z, p = r[f"{col}_z"], r.get(f"{col}_p", math.nan)
                mark = "⁼" if r.get(f"{col}_test") == "paired" else ""
                if math.isfinite(z) and math.isfinite(p):
                    inner = f"{diff:+.{d}f}, {z:+.1f}σ, p {p:.2g}{mark}"
                    cell += f" (**{inner}**)" if p < 0.05 else f" ({inner})"
                else:
                    cell += f" ({diff:+.{d}f})"
            cells.append(cell)
        lines.append(f"| {int(r['n']):,} | {r['b']:g} | {r['mu']:g} | {r['variant']} | "
                     f"{int(r['n_runs'])} | " + " | ".join(cells) + " |")
    p = np.concatenate([table[f"{col}_p"].to_numpy(float) for col, _, _ in MEASURES
                        if f"{col}_p" in table]) if len(table) else np.array([])
    p = p[np.isfinite(p)]
    if len(p):
        lines += ["", f"{len(p)} tests; {int(np.sum(p < 0.05))} with p < 0.05, where seed scatter "
                      f"alone would give about {0.05 * len(p):.1f}. A shift is worth believing when it "
                      f"stays below 0.05 with more seeds, or when p < 0.05/{len(p)} = {0.05 / len(p):.2g} "
                      f"(Bonferroni)."]
    return "\n".join(lines) + "\n"


def choices_study(out_dir, dirs) -> pd.DataFrame:
    runs = gather(dirs)
    if runs.empty:
        raise PostprocError(f"no analysed run below {', '.join(map(str, dirs))}")
    table = compare(runs)
    if not (table["variant"] != DEFAULT_VARIANT).any():
        print("postproc: note: every run has the default protocol; nothing to compare",
              file=sys.stderr)
    out = Path(out_dir)
    io.write_csv(out / io.CHOICES_CSV, table)
    io.write_text(out / io.CHOICES_MD, markdown(table))
    return table
