"""A sweep of heaps (scenario=repose): the angle of repose against b for each μ; and a sweep of
tilted boxes (scenario=avalanche, :func:`aggregate_avalanches`): the avalanche and rest angles.

``aggregate`` hands a sweep whose runs are all heaps to :func:`aggregate_heaps`, which writes from
each run's analysis.json (postproc.repose's keys) alone:

* ``summary.csv``: one row per run (b, μ, seed, the angle and its fit's standard error, the points
  fitted, the heap's height, the disks caught past the base, whether the base held the heap);
* ``summary_grouped.csv``: the angle's mean, sample std and count per (μ, b), and the mean of the
  fits' own standard errors (how much of the scatter over seeds a single fit already explains);
* ``comparison.md``: the table, whether the angle grows with b at each μ (postproc.stats.trend),
  and the published value it can be set beside;
* ``figures/repose_vs_b.png``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from . import io, recorded
from .errors import PostprocError
from .stats import trend
#: per-run keys of postproc.repose carried into summary.csv
KEYS = ("repose_angle_deg", "repose_angle_stderr_deg", "repose_fit_points", "repose_fit_r2", "heap_height",
        "toe_x", "n_caught", "heap_held")
#: rigid disks, μ = 0.5, no rolling resistance: the angle of repose of a heap in a 2-D box (Deboeuf et al.,
#: Powders & Grains 2005), about 15°; their avalanche angle in a tilted box, about 21°, is not what a heap measures
PUBLISHED = {(0.5, 0.0): 15.0}


def heap_runs(runs: pd.DataFrame, analyses: dict) -> pd.DataFrame:
    rows = []
    for _, r in runs[runs["error"] == ""].iterrows():
        a = analyses.get(r["run"], {})
        rows.append({"run": r["run"], "b": r["b"], "mu": r["mu"], "seed": r["seed"], "n": r["n"],
                     # the local damping the heap came to rest under (a run parameter; the study's 0.2 if unrecorded)
                     "damping": r.get("damping", recorded.UNRECORDED["damping"]), **{k: a.get(k) for k in KEYS},
                     # where the base ends [m] (summary.json): a heap not held either reached it or only
                     # lost a few disks that rolled off it
                     "base_end_x": r.get("base_end_x")})
    t = pd.DataFrame(rows)
    for k in KEYS[:-1] + ("damping", "base_end_x"):
        t[k] = pd.to_numeric(t[k], errors="coerce")
    t["damping"] = t["damping"].fillna(recorded.UNRECORDED["damping"])
    return t


def _by(t: pd.DataFrame) -> list:
    """What a heap's angle is grouped by: (μ, b), and the damping too when the runs differ in it."""
    return ["mu", "b"] + (["damping"] if t["damping"].nunique() > 1 else [])


def grouped(t: pd.DataFrame) -> pd.DataFrame:
    by = _by(t)
    g = t.groupby(by)["repose_angle_deg"].agg(["mean", "std", "count"])
    g.columns = [f"repose_angle_deg_{c}" for c in g.columns]
    g["repose_angle_stderr_deg_mean"] = t.groupby(by)["repose_angle_stderr_deg"].mean()
    g["n_caught_mean"] = t.groupby(by)["n_caught"].mean()
    g = g.reset_index()
    if "damping" not in g:
        g["damping"] = t["damping"].iloc[0]
    return g


def damping_fits(t: pd.DataFrame) -> pd.DataFrame:
    """Per (μ, b) run at several dampings: the least-squares line of every run's angle against the
    damping (scipy.stats.linregress): its slope [deg per unit damping] and its intercept, the angle
    extrapolated to no damping [deg], each with its standard error."""
    from scipy import stats
    rows = []
    for (mu, b), d in t.dropna(subset=["repose_angle_deg"]).groupby(["mu", "b"]):
        if d["damping"].nunique() < 2:
            continue
        f = stats.linregress(d["damping"], d["repose_angle_deg"])
        rows.append(dict(mu=mu, b=b, runs=len(d), slope=f.slope, slope_stderr=f.stderr, angle_undamped=f.intercept,
                         angle_undamped_stderr=f.intercept_stderr))
    return pd.DataFrame(rows)


def markdown(t: pd.DataFrame, g: pd.DataFrame) -> str:
    n = t["n"].dropna().unique()
    varied = "damping" in _by(t)
    dampings = ", ".join(f"{d:g}" for d in sorted(t["damping"].unique()))
    lines = ["# Heaps: the angle of repose against rolling resistance" + (" and damping" if varied else ""), "",
             f"{len(t)} runs" + (f" of {int(n[0]):,} disks" if len(n) == 1 else "") + f", local damping {dampings}; "
             "the angle is the slope of a line fitted to the heap's free surface between 15 % and 85 % of its height "
             "(postproc.repose); mean ± sample std over seeds, and the mean of the single fits' standard errors.", "",
             "| μ | b |" + (" damping |" if varied else "") + " runs | angle [°] | fit se [°] | caught |",
             "|---|---|" + ("---|" if varied else "") + "---|---|---|---|"]
    for _, r in g.sort_values(_by(t)).iterrows():
        sd = r["repose_angle_deg_std"]
        lines.append(f"| {r['mu']:g} | {r['b']:g} |" + (f" {r['damping']:g} |" if varied else "")
                     + f" {int(r['repose_angle_deg_count'])} | {r['repose_angle_deg_mean']:.1f}"
                     + (f" ± {sd:.1f}" if np.isfinite(sd) else "") + f" | {r['repose_angle_stderr_deg_mean']:.1f} | "
                     f"{r['n_caught_mean']:.1f} |")
    if varied:
        fits = damping_fits(t)
        lines += ["", "## How the angle depends on the damping", "",
                  "Every run's angle against the damping it came to rest under, a least-squares line per (μ, b): "
                  "its slope, and its intercept (the angle extrapolated to no damping), ± standard errors.", "",
                  "| μ | b | runs | slope [° per unit damping] | angle at no damping [°] |", "|---|---|---|---|---|"]
        for _, r in fits.iterrows():
            lines.append(f"| {r['mu']:g} | {r['b']:g} | {int(r['runs'])} | {r['slope']:+.1f} ± {r['slope_stderr']:.1f} "
                         f"| {r['angle_undamped']:.1f} ± {r['angle_undamped_stderr']:.1f} |")
    else:
        verdict, detail = trend(g.rename(columns={"repose_angle_deg_mean": "angle_mean"}), "angle", +1)
        lines += ["", "## Does the angle grow with b?", "", f"{verdict} — {detail}"]
    lines += ["", "## Published values", ""]
    for (mu, b), deg in PUBLISHED.items():
        m = g[np.isclose(g["mu"], mu) & np.isclose(g["b"], b)]
        ours = ("; ".join((f"damping {r['damping']:g}: " if varied else "") + f"{r['repose_angle_deg_mean']:.1f}°"
                          + (f" ± {r['repose_angle_deg_std']:.1f}°" if np.isfinite(r["repose_angle_deg_std"]) else "")
                          for _, r in m.iterrows()) if len(m) else "not run")
        lines.append(f"* μ = {mu:g}, b = {b:g} (rigid disks, no rolling resistance): about {deg:g}° for a heap "
                     f"(Deboeuf et al., Powders & Grains 2005); ours {ours}.")
    held = t["heap_held"].astype(str).str.lower().isin(("true", "1"))
    # a heap that stands short of the base's end is measured whole even if a few disks rolled off
    # (they are caught and left out of the fit); one whose toe reached the end could have spread further
    reached = ~held & ~(t["toe_x"] < t["base_end_x"])
    runaway = ~held & ~reached
    if reached.any():
        lines += ["", f"{int(reached.sum())} heaps reached the base's end: their angles are lower bounds."]
    if runaway.any():
        lost = t.loc[runaway, "n_caught"].astype(int)
        span = f"{lost.min()}" if lost.min() == lost.max() else f"{lost.min()}–{lost.max()}"
        lines += ["", f"{int(runaway.sum())} heaps stood short of the base's end but lost "
                  f"{span} disks that rolled off it (caught, and not part of the "
                  "heap or its fit): their angles are those of the heap that stands."]
    return "\n".join(lines) + "\n"


def _write(sweep: Path, runs: pd.DataFrame, t: pd.DataFrame, g: pd.DataFrame, md: str, figs: list) -> dict:
    """summary.csv, summary_grouped.csv and comparison.md of a sweep of angles; aggregate's result."""
    io.write_csv(sweep / io.SUMMARY_CSV, t)
    io.write_csv(sweep / io.GROUPED_CSV, g)
    io.write_text(sweep / io.COMPARISON_MD, md)
    return {"runs": t, "groups": g, "figures": figs, "n_runs": len(t), "n_skipped": int((runs["error"] != "").sum())}


def aggregate_heaps(sweep: Path, runs: pd.DataFrame, analyses: dict, formats=("png",)) -> dict:
    t = heap_runs(runs, analyses)
    if t.empty:
        raise PostprocError(f"{sweep}: no heap could be analysed")
    g = grouped(t)
    from . import figures
    if "damping" in _by(t):
        figs = figures.repose_vs_damping(t, damping_fits(t), PUBLISHED, sweep / io.FIGURES_DIR / "repose_vs_damping", formats)
    else:
        figs = figures.repose_vs_b(g, PUBLISHED, sweep / io.FIGURES_DIR / "repose_vs_b", formats)
    return _write(sweep, runs, t, g, markdown(t, g), figs)


#: per-run keys of postproc.avalanche carried into a tilted-box sweep's summary.csv
AVALANCHE_KEYS = ("avalanche_angle_deg", "avalanche_tilt_deg", "avalanche_trigger_deg", "rest_angle_deg",
                  "rest_angle_stderr_deg", "rest_fit_points", "avalanche_drop_deg", "initial_surface_deg",
                  "layer_height", "box_width", "tilt_rate", "avalanched")
#: rigid disks, μ = 0.5, no rolling resistance, in a tilted 2-D box (Deboeuf et al., Powders & Grains 2005):
#: avalanche angle about 21°
PUBLISHED_AVALANCHE = {(0.5, 0.0): 21.0}


def avalanche_runs(runs: pd.DataFrame, analyses: dict) -> pd.DataFrame:
    rows = []
    for _, r in runs[runs["error"] == ""].iterrows():
        a = analyses.get(r["run"], {})
        rows.append({"run": r["run"], "b": r["b"], "mu": r["mu"], "seed": r["seed"], "n": r["n"],
                     **{k: a.get(k) for k in AVALANCHE_KEYS}})
    t = pd.DataFrame(rows)
    for k in AVALANCHE_KEYS[:-1]:
        t[k] = pd.to_numeric(t[k], errors="coerce")
    return t


def avalanche_grouped(t: pd.DataFrame) -> pd.DataFrame:
    g = t.groupby(["mu", "b"])[["avalanche_angle_deg", "rest_angle_deg", "avalanche_drop_deg"]].agg(
        ["mean", "std", "count"])
    g.columns = [f"{q}_{c}" for q, c in g.columns]
    g["rest_angle_stderr_deg_mean"] = t.groupby(["mu", "b"])["rest_angle_stderr_deg"].mean()
    return g.reset_index()


def _pm(mean, sd, fmt=".1f") -> str:
    return f"{mean:{fmt}}" + (f" ± {sd:{fmt}}" if np.isfinite(sd) else "")


def avalanche_markdown(t: pd.DataFrame, g: pd.DataFrame) -> str:
    n = t["n"].dropna().unique()
    lines = ["# Tilted boxes: the avalanche angle and the angle at rest after it, against rolling resistance", "",
             f"{len(t)} runs" + (f" of {int(n[0]):,} disks" if len(n) == 1 else "") + "; the avalanche angle is the "
             "steepest the layer's surface stood while the box tilted, the rest angle the slope of a line fitted to "
             "its surface after the avalanche, clear of the walls (postproc.avalanche); mean ± sample std over seeds.",
             "", "| μ | b | runs | avalanche angle [°] | rest angle [°] | drop [°] | rest fit se [°] |",
             "|---|---|---|---|---|---|---|"]
    for _, r in g.sort_values(["mu", "b"]).iterrows():
        lines.append(f"| {r['mu']:g} | {r['b']:g} | {int(r['avalanche_angle_deg_count'])} | "
                     f"{_pm(r['avalanche_angle_deg_mean'], r['avalanche_angle_deg_std'])} | "
                     f"{_pm(r['rest_angle_deg_mean'], r['rest_angle_deg_std'])} | "
                     f"{_pm(r['avalanche_drop_deg_mean'], r['avalanche_drop_deg_std'])} | "
                     f"{r['rest_angle_stderr_deg_mean']:.1f} |")
    verdict, detail = trend(g.rename(columns={"avalanche_angle_deg_mean": "angle_mean"}), "angle", +1)
    lines += ["", "## Does the avalanche angle grow with b?", "", f"{verdict} — {detail}", "", "## Published values", ""]
    for (mu, b), deg in PUBLISHED_AVALANCHE.items():
        m = g[np.isclose(g["mu"], mu) & np.isclose(g["b"], b)]
        ours = (_pm(m["avalanche_angle_deg_mean"].iloc[0], m["avalanche_angle_deg_std"].iloc[0]) + "°"
                if len(m) else "not run")
        lines.append(f"* μ = {mu:g}, b = {b:g} (rigid disks, no rolling resistance): an avalanche angle of about "
                     f"{deg:g}° in a tilted box (Deboeuf et al., Powders & Grains 2005); ours {ours}.")
    failed = ~t["avalanched"].astype(str).str.lower().isin(("true", "1"))
    if failed.any():
        lines += ["", f"{int(failed.sum())} layers did not avalanche before their tilt phase timed out: their "
                  "avalanche angles are lower bounds."]
    return "\n".join(lines) + "\n"


def aggregate_avalanches(sweep: Path, runs: pd.DataFrame, analyses: dict, formats=("png",)) -> dict:
    t = avalanche_runs(runs, analyses)
    if t.empty:
        raise PostprocError(f"{sweep}: no tilted box could be analysed")
    g = avalanche_grouped(t)
    from . import figures
    figs = figures.avalanche_vs_b(g, PUBLISHED_AVALANCHE, sweep / io.FIGURES_DIR / "avalanche_vs_b", formats)
    return _write(sweep, runs, t, g, avalanche_markdown(t, g), figs)
