"""Do two engines give the same packings? Statistics over seeds, from exported runs only.

``python3 -m postproc compare-engines DIR [--out FILE]`` analyses every run below DIR (as
``aggregate`` does), groups them by (scenario, method, b, mu) and engine (``engine`` of each
summary.json), and writes a markdown table (with a scenario and a method column when the runs
hold more than one of them): for nu, Z (rattlers excluded), K and A, each engine's mean and
standard error over seeds, their difference and that difference in units of its own standard
error, sqrt(se1**2 + se2**2). A biaxial test compares sin(phi) at peak and at the critical state and
nu at the critical state instead, a heap its angle of repose (each kind's ``engine_measures``,
postproc.kinds). Two engines with
the same physics give |difference| < 2 such units in about 95 % of comparisons.
"""
from __future__ import annotations

import math
from pathlib import Path

from . import io
from . import kinds
from .runs import collect
from .stats import KIND_COLUMNS, MEASURES, seed_stats, with_kind


def compare(sweep_dir) -> tuple[list[dict], str]:
    """Every pair of engine variants (native (angle), native (quaternion), yade) present."""
    sweep = Path(sweep_dir)
    runs, analyses = collect(sweep, run_figures=False)
    runs = with_kind(runs[runs["error"] == ""]).copy()
    # the scenarios' own measures live in analysis.json only; a heap's analysis names no engine variant
    packing_columns = {col for col, *_ in MEASURES}
    for col in dict.fromkeys(c for k in kinds.KINDS.values() for c, _ in k.engine_measures if c not in packing_columns):
        runs[col] = [io.as_float(analyses.get(r, {}).get(col)) for r in runs["run"]]
    runs["engine_variant"] = runs["engine_variant"].fillna(runs["engine"])
    variants = sorted(runs["engine_variant"].dropna().unique())
    rows, lines = [], []
    if len(variants) < 2:
        return rows, f"compare-engines: need runs of two engines below {sweep}, found {variants}\n"
    # a column that would say the same on every line is left out: one method's table is as before
    shown = [k for k in KIND_COLUMNS if runs[k].nunique() > 1]
    lines.append("| " + "".join(f"{k} | " for k in shown)
                 + "b | μ | measure | A | B | A: mean ± se (n) | B: mean ± se (n) | A − B | (A − B) / se |")
    lines.append("|" + "---|" * (len(shown) + 9))
    cell = lambda s: f"{s[0]:.4f} ± {s[1]:.4f} ({s[2]})"  # noqa: E731
    for (scenario, method, b, mu), g in runs.groupby([*KIND_COLUMNS, "b", "mu"]):
        kind = {"scenario": scenario, "method": method}
        front = "".join(f"{kind[k]} | " for k in shown)
        for col, label in kinds.kind(scenario).engine_measures:
            stats = {}
            for e in variants:
                stats[e] = seed_stats(g.loc[g["engine_variant"] == e, col])
            for k, e1 in enumerate(variants):
                for e2 in variants[k + 1:]:
                    if not (stats[e1][2] and stats[e2][2]):
                        continue
                    d = stats[e1][0] - stats[e2][0]
                    se_d = math.hypot(stats[e1][1], stats[e2][1])
                    z = d / se_d if se_d > 0 else math.nan
                    rows.append(dict(scenario=scenario, method=method, b=b, mu=mu, measure=col, a=e1,
                                     b_engine=e2, difference=d, se=se_d, z=z,
                                     a_mean=stats[e1][0], a_se=stats[e1][1], a_n=stats[e1][2],
                                     b_mean=stats[e2][0], b_se=stats[e2][1], b_n=stats[e2][2]))
                    lines.append(f"| {front}{b:g} | {mu:g} | {label} | {e1} | {e2} | {cell(stats[e1])} | "
                                 f"{cell(stats[e2])} | {d:+.4f} | {z:+.2f} |")
    return rows, "\n".join(lines) + "\n"


def main(sweep_dir, out=None) -> int:
    rows, table = compare(sweep_dir)
    if out:
        io.write_text(out, table)
    print(table, end="")
    return 0 if rows else 2
