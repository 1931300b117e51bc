"""What the box size costs: ν, Z, K and A of one (b, μ) against the number of disks.

``python3 -m postproc size OUT_DIR DIR [DIR...] [--b 0.05] [--mu 0.36]`` gathers the runs at
(b, μ) below every DIR (runs with exports or published ones, as ``aggregate`` finds them; a run
found twice, same n, seed and engine variant, counts once), and writes to OUT_DIR:

- ``size.csv``: per number of disks n, the mean, sample standard deviation (ddof = 1) and
  standard error over seeds of ``volume_fraction``, ``coordination_number`` (rattlers excluded),
  ``K``, ``A``, ``rattler_fraction``, and ``n_runs``;
- ``size.md``: the same as a table, each mean also as its difference from the largest n's and
  how likely seed scatter alone is to give that difference (Welch's t-test over the two sizes'
  runs, ``scipy.stats.ttest_ind``; in ``size.csv`` as ``{measure}_p_vs_largest``);
- ``size_fit.csv``: per measure, the straight line y = y_∞ + c/√n through every run
  (``scipy.stats.linregress``): y_∞ and c with their standard errors, R², and what a box of
  2,000 disks reads off the largest n's value by the line, c·(1/√2000 − 1/√n_max);
- ``figures/size.png``: the four measures against n (log axis), every run a dot, the means with
  ±1 sample std, the line dashed.

The box grows with n at a fixed aspect ratio (200 × 160 mm at 19,186 disks), so the share of
disks near a wall falls as 1/√n: the means are what a smaller box gives; the line is the simplest
model of a wall layer of fixed width, and its R² says how well it holds.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from . import io
from . import stats as run_stats
from .errors import PostprocError
from .runs import collect_good
from .stats import welch_p

#: the packing's measures, and how many disks rattle (column, symbol, decimals)
MEASURES = run_stats.MEASURES + (("rattler_fraction", "rattler fraction", 4),)


def gather(dirs, b: float, mu: float) -> pd.DataFrame:
    """The analysed runs at (b, μ) below ``dirs``, one row per (n, seed, engine_variant)."""
    runs = collect_good(dirs)
    sel = np.isclose(runs["b"].astype(float), b) & np.isclose(runs["mu"].astype(float), mu)
    runs = runs[sel]
    if runs.empty:
        raise PostprocError(f"no run at b = {b:g}, mu = {mu:g} below {', '.join(map(str, dirs))}")
    runs = runs.drop_duplicates(subset=["n", "seed", "engine_variant"], keep="first")
    return runs.sort_values(["n", "seed"]).reset_index(drop=True)


def by_size(runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    n_max = runs["n"].max()
    largest = runs[runs["n"] == n_max]
    for n, g in runs.groupby("n"):
        row = {"n": int(n), "n_runs": len(g)}
        for col, _, _ in MEASURES:
            v = g[col].dropna().to_numpy(float)
            std = float(np.std(v, ddof=1)) if len(v) > 1 else math.nan
            row[f"{col}_mean"] = float(np.mean(v)) if len(v) else math.nan
            row[f"{col}_std"] = std
            row[f"{col}_se"] = std / math.sqrt(len(v)) if len(v) > 1 else math.nan
            row[f"{col}_p_vs_largest"] = (math.nan if n == n_max
                                          else welch_p(v, largest[col].dropna()))
        rows.append(row)
    return pd.DataFrame(rows)


SMALL_BOX = 2000  #: the box size_fit.csv reports the line's shift for (results/seeds' size)


def wall_layer_fit(runs: pd.DataFrame) -> pd.DataFrame:
    """Per measure, y = y_inf + c/√n fitted through every run (needs ≥ 3 runs over ≥ 2 sizes)."""
    rows = []
    n_max = float(runs["n"].max())
    for col, label, _ in MEASURES:
        ok = runs.dropna(subset=[col])
        x, y = 1.0 / np.sqrt(ok["n"].to_numpy(float)), ok[col].to_numpy(float)
        if len(y) < 3 or len(np.unique(x)) < 2:
            continue
        f = stats.linregress(x, y)
        rows.append(dict(measure=col, label=label, n_runs=len(y), y_inf=f.intercept,
                         y_inf_se=f.intercept_stderr, c=f.slope, c_se=f.stderr, r2=f.rvalue ** 2,
                         shift_small_box=f.slope * (1 / math.sqrt(SMALL_BOX) - 1 / math.sqrt(n_max))))
    return pd.DataFrame(rows)


def markdown(table: pd.DataFrame, b: float, mu: float, fit: pd.DataFrame = None) -> str:
    ref = table.iloc[-1]
    lines = [f"# Box size at b = {b:g}, μ = {mu:g}", "",
             "Mean ± sample std over seeds (runs); in brackets the difference from the mean at "
             f"the largest n ({int(ref['n'])} disks) and, after p, how likely seed scatter alone is "
             "to give it (Welch's t-test; **bold**: p < 0.05).", "",
             "| disks | runs | " + " | ".join(label for _, label, _ in MEASURES) + " |",
             "|---|---|" + "---|" * len(MEASURES)]
    for _, r in table.iterrows():
        cells = []
        for col, _, _ in MEASURES:
            m, s = r[f"{col}_mean"], r[f"{col}_std"]
            d = m - ref[f"{col}_mean"]
            cell = f"{m:.4f}" + (f" ± {s:.4f}" if math.isfinite(s) else "")
            if r["n"] != ref["n"]:
                p = r[f"{col}_p_vs_largest"]
                cell += f" ({d:+.4f}" + (f", p {p:.3g})" if math.isfinite(p) else ")")
                if math.isfinite(p) and p < 0.05:
                    cell = f"**{cell}**"
            cells.append(cell)
        lines.append(f"| {int(r['n']):,} | {int(r['n_runs'])} | " + " | ".join(cells) + " |")
    if fit is not None and len(fit):
        n_max = int(table["n"].max())
        lines += ["", "A wall layer of fixed width: y = y_∞ + c/√n through every run "
                  "(`size_fit.csv`). The last column is what a box of "
                  f"{SMALL_BOX:,} disks reads off {n_max:,} disks by the line.", "",
                  f"| measure | runs | y_∞ | c | R² | {SMALL_BOX:,} disks − {n_max:,} disks |",
                  "|---|---|---|---|---|---|"]
        for _, f in fit.iterrows():
            lines.append(f"| {f['label']} | {int(f['n_runs'])} | {f['y_inf']:.4f} ± {f['y_inf_se']:.4f} | "
                         f"{f['c']:+.3f} ± {f['c_se']:.3f} | {f['r2']:.2f} | {f['shift_small_box']:+.4f} |")
    return "\n".join(lines) + "\n"


def figure(runs: pd.DataFrame, table: pd.DataFrame, b: float, mu: float, stem, fit: pd.DataFrame = None) -> list:
    from . import figures

    plt = figures.plt
    fig, axes = plt.subplots(2, 2, figsize=(8.5, 6.2), sharex=True)
    for ax, (col, label, _) in zip(axes.flat, MEASURES[:4]):
        ax.plot(runs["n"], runs[col], "o", ms=4, color="0.6", label="runs")
        ax.errorbar(table["n"], table[f"{col}_mean"], yerr=table[f"{col}_std"].fillna(0),
                    fmt="s-", color="C0", ms=5, capsize=3, label="mean ± 1 std over seeds")
        line = fit[fit["measure"] == col] if fit is not None and len(fit) else []
        if len(line):
            f = line.iloc[0]
            nn = np.geomspace(table["n"].min(), table["n"].max(), 100)
            ax.plot(nn, f["y_inf"] + f["c"] / np.sqrt(nn), "--", color="C1", lw=1,
                    label=f"y∞ + c/√n (R² {f['r2']:.2f})")
        ax.legend(fontsize=7, loc="best")
        ax.set_xscale("log")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("number of disks n")
    fig.suptitle(f"box size: b = {b:g}, μ = {mu:g}", fontsize=11)
    fig.tight_layout()
    return figures.save(fig, stem, ("png",))


def size_study(out_dir, dirs, b: float = 0.05, mu: float = 0.36) -> pd.DataFrame:
    out = Path(out_dir)
    runs = gather(dirs, b, mu)
    table = by_size(runs)
    fit = wall_layer_fit(runs)
    io.write_csv(out / io.SIZE_CSV, table)
    io.write_csv(out / io.SIZE_FIT_CSV, fit)
    io.write_text(out / io.SIZE_MD, markdown(table, b, mu, fit))
    figure(runs, table, b, mu, out / io.FIGURES_DIR / "size", fit)
    return table
