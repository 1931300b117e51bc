"""Do two engines give the same packings? Statistics over seeds, from exported runs only.

``python3 -m postproc compare-engines DIR [--out FILE]`` analyses every run below DIR (as
``aggregate`` does), groups them by (b, mu) and engine (``engine`` of each summary.json), and
writes a markdown table: for nu, Z (rattlers excluded), K and A, each engine's mean and
standard error over seeds, their difference and that difference in units of its own standard
error, sqrt(se1**2 + se2**2). Two engines with the same physics give |difference| < 2 such
units in about 95 % of comparisons.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import io
from .aggregate import collect

MEASURES = (("volume_fraction", "ν"), ("coordination_number", "Z"), ("K", "K"), ("A", "A"))


def compare(sweep_dir) -> tuple[list[dict], str]:
    sweep = Path(sweep_dir)
    runs, _ = collect(sweep, run_figures=False)
    runs = runs[runs["error"] == ""].copy()
    engines = sorted(runs["engine"].unique())
    rows, lines = [], []
    if len(engines) != 2:
        return rows, f"compare-engines: need runs of exactly two engines below {sweep}, found {engines}\n"
    e1, e2 = engines
    lines.append(f"| b | μ | measure | {e1} (mean ± se, n) | {e2} (mean ± se, n) | difference | difference / se |")
    lines.append("|---|---|---|---|---|---|---|")
    for (b, mu), g in runs.groupby(["b", "mu"]):
        for col, label in MEASURES:
            stats = {}
            for e in engines:
                v = g.loc[g["engine"] == e, col].dropna().to_numpy(float)
                se = float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1 else math.nan
                stats[e] = (float(np.mean(v)) if len(v) else math.nan, se, len(v))
            d = stats[e1][0] - stats[e2][0]
            se_d = math.hypot(stats[e1][1], stats[e2][1])
            z = d / se_d if se_d > 0 else math.nan
            rows.append(dict(b=b, mu=mu, measure=col, difference=d, se=se_d, z=z,
                             **{f"{e}_{k}": v for e in engines for k, v in zip(("mean", "se", "n"), stats[e])}))
            cell = lambda s: f"{s[0]:.4f} ± {s[1]:.4f} ({s[2]})"  # noqa: E731
            lines.append(f"| {b:g} | {mu:g} | {label} | {cell(stats[e1])} | {cell(stats[e2])} | {d:+.4f} | {z:+.2f} |")
    return rows, "\n".join(lines) + "\n"


def main(sweep_dir, out=None) -> int:
    rows, table = compare(sweep_dir)
    if out:
        io.write_text(out, table)
    print(table, end="")
    return 0 if rows else 2
