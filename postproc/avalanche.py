"""The avalanche angle of a tilted box (scenario ``avalanche``): from ``history.csv``,
``particles.csv`` and ``summary.json`` only.

Definitions (they make the numbers in ``analysis.json``; angles in degrees, SI units otherwise):

* **The tilt** of a history sample is ``tilt_deg``: the angle of the box's gravity from its -y
  axis, towards +x (the box's floor descends towards +x).
* **The surface's angle** of a sample is ``surface_angle_deg``, the run's own coarse estimate
  (rollpack.scenarios.avalanche.surface_angle: the angle to the horizontal of the line through the mean
  surface heights of two windows clear of the walls). While the layer holds, it follows the tilt;
  when the layer avalanches, disks run down the slope and it falls.
* **The avalanche angle** ``avalanche_angle_deg`` is the steepest surface angle of the ``tilt``
  phase's samples: the steepest the surface stood before it avalanched (the maximum angle of
  stability). ``avalanche_tilt_deg`` is the box's tilt at that sample, and
  ``avalanche_trigger_deg`` the tilt the phase ended at (the angle had fallen by
  ``avalanche_drop``, summary.json). Creep before the avalanche shows as an avalanche angle below
  its tilt.
* **The rest angle**: the layer at rest after the avalanche, in the box's frame: the free surface
  (postproc.repose.free_surface: the highest top per column of d_max) without the points within
  WALL_MARGIN of the box's width from either wall (where the walls, not the slope, hold the
  surface), fitted by an ordinary least-squares line y = a + s x (scipy.stats.linregress). A
  surface that rises towards +x by atan(s) in a box tilted by t slopes at t - atan(s) to the
  horizontal: ``rest_angle_deg``, with ``rest_angle_stderr_deg`` = se(s)/(1 + s^2) in degrees.
  The layer before the tilt (``layer/``) gives, the same way, ``initial_surface_deg``: about 0.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from . import io
from .errors import PostprocError
from .repose import BASE, FREE, MIN_POINTS, draw_disks, free_surface

#: the part of the box's width left out of the rest-angle fit next to each wall
WALL_MARGIN = 0.1
FIGURE = "avalanche"
#: keys every tilted box's analysis.json holds
KEYS = ("avalanche_angle_deg", "rest_angle_deg", "rest_angle_stderr_deg", "surface")


def onset(history: pd.DataFrame, drop: float) -> dict:
    """The avalanche angle, the tilt it stood at and the trigger (module docstring), from the tilt
    phase's samples of `history` (columns phase, time, tilt_deg, surface_angle_deg [deg]); whether
    the surface's angle fell by `drop` [deg] (the run avalanched before the phase timed out)."""
    tilt = history[history["phase"] == "tilt"]
    a = pd.to_numeric(tilt["surface_angle_deg"], errors="coerce").to_numpy(float)
    if tilt.empty or not np.isfinite(a).any():
        return dict(avalanche_angle_deg=math.nan, avalanche_tilt_deg=math.nan, avalanche_trigger_deg=math.nan,
                    onset_time=math.nan, trigger_time=math.nan, avalanched=False)
    k = int(np.nanargmax(a))
    return dict(avalanche_angle_deg=float(a[k]), avalanche_tilt_deg=float(tilt["tilt_deg"].iloc[k]),
                avalanche_trigger_deg=float(tilt["tilt_deg"].iloc[-1]), onset_time=float(tilt["time"].iloc[k]),
                trigger_time=float(tilt["time"].iloc[-1]), avalanched=bool(a[k] - a[-1] > drop))


def surface_fit(x, top, x_lo: float, x_hi: float) -> dict:
    """The line through the surface points (x, top) [m] with x_lo <= x <= x_hi: its slope, the slope's
    angle atan(s) [deg], their standard errors, r^2 and the points used (mask)."""
    x, top = np.asarray(x, dtype=float), np.asarray(top, dtype=float)
    used = (x >= x_lo) & (x <= x_hi)
    out = dict(slope=math.nan, slope_stderr=math.nan, intercept=math.nan, angle_deg=math.nan,
               angle_stderr_deg=math.nan, r2=math.nan, used=used)
    if np.count_nonzero(used) < MIN_POINTS or np.ptp(x[used]) == 0:
        return out
    fit = stats.linregress(x[used], top[used])
    s = float(fit.slope)
    out.update(slope=s, slope_stderr=float(fit.stderr), intercept=float(fit.intercept), r2=float(fit.rvalue ** 2),
               angle_deg=math.degrees(math.atan(s)), angle_stderr_deg=math.degrees(float(fit.stderr) / (1.0 + s * s)))
    return out


def layer_disks(particles: pd.DataFrame, summary: dict) -> pd.DataFrame:
    if "base_ids" not in summary:
        raise PostprocError("summary.json: missing key base_ids (not an avalanche run?)")
    return particles[~particles["id"].isin(summary["base_ids"])]


def _surface(particles, summary) -> tuple[np.ndarray, np.ndarray, dict]:
    d_max = io.as_float(summary.get("d_max"))
    width = io.as_float(summary.get("box_width"))
    if not (math.isfinite(d_max) and d_max > 0 and math.isfinite(width) and width > 0):
        raise PostprocError("summary.json: keys d_max and box_width must be positive numbers")
    layer = layer_disks(particles, summary)
    xs, tops = free_surface(layer["x"], layer["y"], layer["radius"], d_max, x0=0.0)
    fit = surface_fit(xs, tops, WALL_MARGIN * width, (1 - WALL_MARGIN) * width)
    return xs, tops, fit


def compute(particles: pd.DataFrame, summary: dict, history: pd.DataFrame,
            initial: pd.DataFrame | None = None) -> dict:
    """analysis.json of a tilted box (module docstring); `initial`: layer/particles.csv, if there."""
    for k in ("n_layer", "avalanche_drop"):
        if not math.isfinite(io.as_float(summary.get(k))):
            raise PostprocError(f"summary.json: missing or non-numeric key {k} (not an avalanche run?)")
    for c in ("phase", "time", "tilt_deg", "surface_angle_deg"):
        if c not in history.columns:
            raise PostprocError(f"history.csv: missing column {c} (not an avalanche run?)")
    o = onset(history, float(summary["avalanche_drop"]))
    xs, tops, fit = _surface(particles, summary)
    tilt = io.as_float(summary.get("tilt_deg"))
    rest = tilt - fit["angle_deg"]
    out = {
        "scenario": "avalanche",
        **o,
        "rest_angle_deg": rest,
        "rest_angle_stderr_deg": fit["angle_stderr_deg"],
        "rest_fit_points": int(np.count_nonzero(fit["used"])),
        "rest_fit_r2": fit["r2"],
        "final_tilt_deg": tilt,
        "surface_slope_box_deg": fit["angle_deg"],
        "avalanche_drop_deg": o["avalanche_angle_deg"] - rest,
        "wall_margin": WALL_MARGIN,
        "surface_bin_width": io.as_float(summary.get("d_max")),
        "surface": {"x": xs, "top": tops, "used": fit["used"].astype(int)},
        "fit_intercept": fit["intercept"],
        "fit_slope": fit["slope"],
        "layer_height": io.as_float(summary.get("layer_height")),
        "box_width": io.as_float(summary.get("box_width")),
        "base_top_y": io.as_float(summary.get("base_top_y")),
        "n_layer": int(summary["n_layer"]),
        **{k: io.as_float(summary.get(k)) for k in ("b", "mu", "n", "seed", "tilt_rate")},
        "converged": summary.get("converged"),
        "engine": str(summary.get("engine") or ""),
    }
    if initial is not None:
        out["initial_surface_deg"] = _surface(initial, summary)[2]["angle_deg"]
    return out


def analyze_run(run_dir, figures: bool = True, deposited: bool = False) -> dict:
    """``analysis.json`` (and ``figures/avalanche.png``) of an avalanche run folder; returns it.
    ``deposited``: the layer before the tilt (layer/) is read for its surface, never analysed alone."""
    run = Path(run_dir)
    summary = io.read_json(run / io.SUMMARY)
    particles = io.read_particles(run / io.PARTICLES)
    history = pd.read_csv(run / io.HISTORY)
    layer = run / io.LAYER_DIR / io.PARTICLES
    initial = io.read_particles(layer) if layer.exists() else None
    analysis = dict(compute(particles, summary, history, initial), postproc_version=io.ANALYSIS_VERSION)
    io.write_json(run / io.ANALYSIS, analysis)
    if figures:
        avalanche_figure(particles, summary, history, analysis, run / io.FIGURES_DIR / FIGURE)
    return analysis


def is_fresh(run_dir) -> bool:
    """True if the tilted box's ``analysis.json`` is newer than its inputs and holds its angles."""
    return io.analysis_is_fresh(run_dir, KEYS)


def describe(a: dict) -> str:
    """One line of what the analysis found, for the command line."""
    return (f"avalanche angle {io.as_text(a['avalanche_angle_deg'])} deg, rest angle "
            f"{io.as_text(a['rest_angle_deg'])} +- {io.as_text(a['rest_angle_stderr_deg'])} deg")


def avalanche_figure(particles, summary: dict, history: pd.DataFrame, analysis: dict, stem, formats=("png",)):
    """Left: the layer at rest after the avalanche, in the box's frame, with its surface points, the
    fitted ones and the line. Right: the surface's angle against the tilt, and the avalanche angle."""
    from .figures import plt, save
    layer = layer_disks(particles, summary)
    base = particles[particles["id"].isin(summary["base_ids"])]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 3.8), gridspec_kw=dict(width_ratios=[2.2, 1]))
    draw_disks(ax, ((layer, FREE), (base, BASE)))
    s = analysis["surface"]
    xs, tops, used = (np.asarray(s[k], dtype=float) for k in ("x", "top", "used"))
    ax.plot(xs, tops, "k.", ms=3, label="surface (highest top per column of d_max)")
    ax.plot(xs[used > 0], tops[used > 0], "o", color="darkorange", ms=4, mfc="none", label="fitted")
    rest = analysis["rest_angle_deg"]
    if rest is not None and math.isfinite(rest):
        xf = np.array([xs[used > 0].min(), xs[used > 0].max()])
        ax.plot(xf, analysis["fit_intercept"] + analysis["fit_slope"] * xf, "-", color="firebrick", lw=1.5,
                label=f"rest angle {rest:.2f} ± {analysis['rest_angle_stderr_deg']:.2f}° to the horizontal")
    width = analysis["box_width"]
    ax.set_xlim(0, width)
    ax.set_ylim(0, float((particles["y"] + particles["radius"]).max()) * 1.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x along the box's floor [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"after the avalanche, box tilted {analysis['final_tilt_deg']:.2f}°: n = {analysis['n_layer']}, "
                 f"b = {analysis['b']:g}, μ = {analysis['mu']:g}", fontsize=9)
    tilt = history[history["phase"] != "fill"]
    ax2.plot(tilt["tilt_deg"], tilt["surface_angle_deg"], ".", color="0.3", ms=1.5, label="surface (run's estimate)")
    top = float(np.nanmax(tilt["tilt_deg"])) if len(tilt) else 1.0
    ax2.plot([0, top], [0, top], ":", color="0.6", lw=0.8, label="surface turning with the box")
    a = analysis["avalanche_angle_deg"]
    if a is not None and math.isfinite(a):
        ax2.axhline(a, color="darkorange", lw=1, label=f"avalanche angle {a:.2f}°")
    if rest is not None and math.isfinite(rest):
        ax2.axhline(rest, color="firebrick", lw=1, ls="--", label=f"rest angle {rest:.2f}°")
    ax2.set_xlabel("tilt of the box [deg]")
    ax2.set_ylabel("surface angle to the horizontal [deg]")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, stem, formats)
