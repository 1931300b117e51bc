"""The angle of repose of a heap (scenario ``repose``): from ``particles.csv`` and
``summary.json`` only.

Definitions (they make the numbers in ``analysis.json``; SI units, angles in degrees):

* **The heap's disks** are every disk but the base's (``summary.json`` ``base_ids``) and the
  caught ones (``caught_ids``: blocked after leaving the base; not part of the heap).
* **Heights** are measured from the base's mean top, the mean of y + r over its disks [m].
* **The free surface** is sampled in columns of width d_max (``summary.json``) along x from the
  heap's left edge: in each column the heap disk with the highest top (y + r) among those whose
  centre lies in it gives one surface point, (x, top) at that disk's centre. A column of one
  largest diameter holds about one surface disk, so each point is one disk of the surface, and the
  points are tops of disks: a line through them is parallel to the surface whatever the disks' sizes.
* **Crest and toe excluded**: the crest is the highest surface point; the fit uses the points to
  its right (towards the toe) whose height lies between FIT_LOW and FIT_HIGH (15 % and 85 %) of the
  crest's, up to where the slope ends: the first point below FIT_LOW, or the first empty column.
  Beyond it lie only the tail and disks that rolled out alone; one of those stacked on another far
  out on the base would otherwise be a point of the fit, and pull the line flat. Near the crest
  the surface is rounded, or flat where the top of the column survived the collapse (a truncated
  heap); near the toe it thins out to a tail of disks one or two diameters
  high rolled out on the base. Neither is the slope at repose, and both would flatten the fit.
  Cutting by height rather than by a fixed distance holds for heaps of any size and for both
  truncated and triangular heaps.
* **The angle**: an ordinary least-squares line h = a + s x through the fitted points
  (scipy.stats.linregress), ``repose_angle_deg`` = atan(-s) (positive for a surface that descends
  from crest to toe) and its standard error ``repose_angle_stderr_deg`` = se(s)/(1 + s^2),
  propagated through the arctangent, in degrees. Fewer than MIN_POINTS points give NaN.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy import stats

from . import io  # first: postproc.io puts rollpack's folder on sys.path
from .errors import PostprocError
from rollpack.surface import highest_in_columns  # after postproc.io; numpy only, no simulation

#: the fitted part of the surface, as fractions of the crest's height above the base
FIT_LOW, FIT_HIGH = 0.15, 0.85
#: fewest points a slope is fitted to (two give no standard error)
MIN_POINTS = 3
FIGURE = "heap"
#: keys every heap's analysis.json holds
KEYS = ("repose_angle_deg", "repose_angle_stderr_deg", "repose_fit_points", "surface")


def free_surface(x, y, r, bin_width: float, x0: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Surface points (x [m], top y + r [m]) of disks at centres (x, y) with radii r [m]: the highest
    top in each column of `bin_width` [m] from x0 (default the disks' left edge), at that disk's
    centre, ordered by x (rollpack.surface.highest_in_columns)."""
    x, y, r = (np.asarray(a, dtype=float) for a in (x, y, r))
    if len(x) == 0:
        return np.zeros(0), np.zeros(0)
    x0 = float(np.min(x - r)) if x0 is None else x0
    top = y + r
    _, first = highest_in_columns(x, top, bin_width, x0)
    return x[first], top[first]


def fit_slope(xs, hs, low: float = FIT_LOW, high: float = FIT_HIGH, bin_width: float | None = None) -> dict:
    """The line through the surface points (xs, hs) [m], hs heights above the base, between crest and
    toe: the points right of the crest (the highest) with low*h_crest <= h <= high*h_crest, up to the
    first point right of the crest below low*h_crest or, given the columns' `bin_width` [m], the first
    gap of an empty column (xs spaced more than 2 bin widths). Returns the angle and its standard
    error [deg], the slope, its standard error, r^2, the points used (mask) and the crest."""
    xs, hs = np.asarray(xs, dtype=float), np.asarray(hs, dtype=float)
    nan = dict(angle_deg=math.nan, angle_stderr_deg=math.nan, slope=math.nan, slope_stderr=math.nan,
               intercept=math.nan, r2=math.nan, used=np.zeros(len(xs), dtype=bool), crest_x=math.nan,
               crest_height=math.nan)
    if len(xs) == 0:
        return nan
    k = int(np.argmax(hs))
    crest_x, crest_h = float(xs[k]), float(hs[k])
    # the slope ends at the first point after the crest below the window, or at an empty column
    end = len(xs)
    for j in range(k + 1, len(xs)):
        if hs[j] < low * crest_h or (bin_width is not None and xs[j] - xs[j - 1] > 2.0 * bin_width):
            end = j
            break
    right = np.zeros(len(xs), dtype=bool)
    right[k + 1:end] = True
    used = right & (hs >= low * crest_h) & (hs <= high * crest_h)
    out = dict(nan, used=used, crest_x=crest_x, crest_height=crest_h)
    if np.count_nonzero(used) < MIN_POINTS or np.ptp(xs[used]) == 0:
        return out
    fit = stats.linregress(xs[used], hs[used])
    s = float(fit.slope)
    out.update(slope=s, slope_stderr=float(fit.stderr), intercept=float(fit.intercept), r2=float(fit.rvalue ** 2),
               angle_deg=math.degrees(math.atan(-s)),
               angle_stderr_deg=math.degrees(float(fit.stderr) / (1.0 + s * s)))
    return out


def heap_disks(particles, summary: dict):
    """(the heap's disks, the base's disks) of particles.csv, as DataFrames (module docstring)."""
    if "base_ids" not in summary:
        raise PostprocError("summary.json: missing key base_ids (not a repose run?)")
    base = particles["id"].isin(summary["base_ids"])
    caught = particles["id"].isin(summary.get("caught_ids") or [])
    return particles[~base & ~caught], particles[base]


def compute(particles, summary: dict) -> dict:
    """analysis.json of a heap: the angle and how it was measured (module docstring)."""
    heap, base = heap_disks(particles, summary)
    if len(base) == 0 or len(heap) == 0:
        raise PostprocError("particles.csv: no base disks or no heap disks (base_ids of summary.json)")
    d_max = io.as_float(summary.get("d_max"))
    if not (math.isfinite(d_max) and d_max > 0):
        raise PostprocError(f"summary.json: key d_max must be a positive number (got {summary.get('d_max')!r})")
    base_top = float(np.mean(base["y"] + base["radius"]))
    xs, tops = free_surface(heap["x"], heap["y"], heap["radius"], d_max)
    fit = fit_slope(xs, tops - base_top, bin_width=d_max)
    toe = float(np.max(heap["x"] + heap["radius"]))
    return {
        "scenario": "repose",
        "repose_angle_deg": fit["angle_deg"],
        "repose_angle_stderr_deg": fit["angle_stderr_deg"],
        "repose_fit_points": int(np.count_nonzero(fit["used"])),
        "repose_fit_r2": fit["r2"],
        "repose_slope": fit["slope"],
        "repose_slope_stderr": fit["slope_stderr"],
        "repose_fit_window": [FIT_LOW, FIT_HIGH],
        "surface_bin_width": d_max,
        "crest_x": fit["crest_x"],
        "crest_height": fit["crest_height"],
        "toe_x": toe,
        "base_top_y": base_top,
        "heap_height": float(np.max(heap["y"] + heap["radius"])) - base_top,
        "n_heap": int(len(heap)),
        "n_base": int(len(base)),
        "n_caught": int(len(summary.get("caught_ids") or [])),
        # a heap whose toe reached the base's end, or that lost disks over it, was not held by it
        "heap_held": bool(summary.get("heap_held", True)),
        "surface": {"x": xs, "height": tops - base_top, "used": fit["used"].astype(int)},
        "fit_intercept": fit["intercept"],
        **{k: io.as_float(summary.get(k)) for k in ("b", "mu", "n", "seed")},
        "converged": summary.get("converged"),
        "engine": str(summary.get("engine") or ""),
    }


def analyze_run(run_dir, figures: bool = True, deposited: bool = False) -> dict:
    """``analysis.json`` (and ``figures/heap.png``) of a repose run folder; returns the analysis.
    ``deposited``: no state of a heap but its last is analysed."""
    run = Path(run_dir)
    summary = io.read_json(run / io.SUMMARY)
    particles = io.read_particles(run / io.PARTICLES)
    analysis = dict(compute(particles, summary), postproc_version=io.ANALYSIS_VERSION)
    io.write_json(run / io.ANALYSIS, analysis)
    if figures:
        heap_figure(particles, summary, analysis, run / io.FIGURES_DIR / FIGURE)
    return analysis


def is_fresh(run_dir) -> bool:
    """True if the heap's ``analysis.json`` is newer than its inputs and holds its angle."""
    return io.analysis_is_fresh(run_dir, KEYS)


def describe(a: dict) -> str:
    """One line of what the analysis found, for the command line."""
    return (f"repose angle {io.as_text(a['repose_angle_deg'])} +- {io.as_text(a['repose_angle_stderr_deg'])} deg "
            f"({a['repose_fit_points']} points)")


#: fill colours of draw_disks: the free disks, the base, the caught disks
FREE, BASE, CAUGHT = (0.75, 0.82, 0.95, 1), (0.35, 0.35, 0.35, 1), (0.9, 0.3, 0.3, 1)


def draw_disks(ax, groups) -> None:
    """Each (DataFrame of disks with x, y, radius [m], fill colour) of `groups` drawn to scale on `ax`."""
    from matplotlib.collections import EllipseCollection
    for df, colour in groups:
        if len(df):
            d = 2 * df["radius"].to_numpy(float)
            ax.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy",
                                                offsets=df[["x", "y"]].to_numpy(float), offset_transform=ax.transData,
                                                facecolors=[colour], edgecolors="0.5", linewidths=0.2))


def heap_figure(particles, summary: dict, analysis: dict, stem, formats=("png",)):
    """The heap (base dark, caught disks red), every surface point, the fitted ones and the line."""
    from .figures import plt, save
    heap, base = heap_disks(particles, summary)
    caught = particles[particles["id"].isin(summary.get("caught_ids") or [])]
    fig, ax = plt.subplots(figsize=(9, 4))
    draw_disks(ax, ((heap, FREE), (base, BASE), (caught, CAUGHT)))
    s = analysis["surface"]
    xs, hs, used = (np.asarray(s[k], dtype=float) for k in ("x", "height", "used"))
    base_top = analysis["base_top_y"]
    ax.plot(xs, hs + base_top, "k.", ms=3, label="surface (highest top per column of d_max)")
    ax.plot(xs[used > 0], hs[used > 0] + base_top, "o", color="darkorange", ms=4, mfc="none",
            label=f"fitted: {FIT_LOW:.0%}–{FIT_HIGH:.0%} of the crest's height")
    angle = analysis["repose_angle_deg"]
    if angle is not None and math.isfinite(angle):
        xf = np.array([xs[used > 0].min(), xs[used > 0].max()])
        ax.plot(xf, analysis["fit_intercept"] + analysis["repose_slope"] * xf + base_top, "-", color="firebrick",
                lw=1.5, label=f"θ = {angle:.2f} ± {analysis['repose_angle_stderr_deg']:.2f}° "
                              f"({analysis['repose_fit_points']} points)")
    ax.axhline(base_top, color="0.4", lw=0.5, ls=":")
    lo = particles["x"] - particles["radius"]
    hi = particles["x"] + particles["radius"]
    right = min(float(hi.max()), analysis["toe_x"] + 0.25 * (analysis["toe_x"] - float(lo.min())))
    ax.set_xlim(float(lo.min()), right)
    ax.set_ylim(0, float((particles["y"] + particles["radius"]).max()) * 1.15)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title(f"heap at rest: n = {analysis['n_heap']}, b = {analysis['b']:g}, μ = {analysis['mu']:g} "
                 f"({analysis['n_caught']} caught)", fontsize=9)
    fig.tight_layout()
    return save(fig, stem, formats)
