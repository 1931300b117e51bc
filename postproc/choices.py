"""What each protocol choice moves: runs that differ from the study's protocol in one choice,
against the runs that do not.

``python3 -m postproc choices OUT_DIR DIR [DIR...]`` gathers the runs below the DIRs (with
exports or published), reads each one's protocol parameters from its ``summary.json`` and names
its *variant* by those of :data:`CHOICES` that differ from rollpack's defaults (``servo_speed=0.01``,
``equilibrium=none``, ...; ``defaults`` when none does). Runs are grouped by (n, b, μ); in each
group every variant is set beside ``defaults``: mean ± standard error over seeds of ν, Z
(rattlers excluded), K and A, the difference and that difference in units of its standard error
√(se_v² + se_d²). Written: ``OUT_DIR/choices.csv`` and ``OUT_DIR/choices.md``. A group without
a ``defaults`` variant is listed without differences.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import pandas as pd

from . import io
from .aggregate import collect_good, seed_stats
from .errors import PostprocError

#: the protocol choices the paper leaves open, with rollpack's defaults (scripts/rollpack/params.py)
CHOICES = {"servo_speed": 0.05, "steady_window": 0.04, "nu_tol": 1e-3, "z_tol": 0.02,
           "ke_tol": 1e-4, "sigma_tol": 0.01, "equilibrium": "whole_force", "dt": 5e-7,
           "damping": 0.2}
MEASURES = (("volume_fraction", "ν", 4), ("coordination_number", "Z", 3), ("K", "K", 3),
            ("A", "A", 3))
DEFAULT_VARIANT = "defaults"


def variant_of(summary: dict) -> str:
    parts = []
    for key, default in CHOICES.items():
        value = summary.get(key, default)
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
                    m0, se0, _ = seed_stats(base[col])
                    d = m - m0
                    sd = math.hypot(se, se0)
                    row[f"{col}_diff"] = d
                    row[f"{col}_z"] = d / sd if math.isfinite(sd) and sd > 0 else math.nan
            rows.append(row)
    out = pd.DataFrame(rows)
    order = {DEFAULT_VARIANT: 0}
    out["_o"] = [order.get(v, 1) for v in out["variant"]]
    return out.sort_values(["n", "mu", "b", "_o", "variant"]).drop(columns="_o").reset_index(drop=True)


def markdown(table: pd.DataFrame) -> str:
    lines = ["# What each protocol choice moves", "",
             "Per (n, b, μ), each variant's mean ± standard error over seeds (runs), and in brackets "
             "its difference from `defaults` and that difference in standard errors; |z| > 2 is a "
             "real shift at about 95 % confidence.", "",
             "| n | b | μ | variant | runs | " + " | ".join(l for _, l, _ in MEASURES) + " |",
             "|---|---|---|---|---|" + "---|" * len(MEASURES)]
    for _, r in table.iterrows():
        cells = []
        for col, _, d in MEASURES:
            m, se = r[f"{col}_mean"], r[f"{col}_se"]
            cell = f"{m:.{d}f}" + (f" ± {se:.{d}f}" if math.isfinite(se) else "")
            diff = r.get(f"{col}_diff", math.nan)
            if isinstance(diff, float) and math.isfinite(diff):
                z = r[f"{col}_z"]
                cell += f" ({diff:+.{d}f}, {z:+.1f}σ)" if math.isfinite(z) else f" ({diff:+.{d}f})"
            cells.append(cell)
        lines.append(f"| {int(r['n']):,} | {r['b']:g} | {r['mu']:g} | {r['variant']} | "
                     f"{int(r['n_runs'])} | " + " | ".join(cells) + " |")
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
    io.write_csv(out / "choices.csv", table)
    io.write_text(out / "choices.md", markdown(table))
    return table
