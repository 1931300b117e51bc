"""Matplotlib figures for one run and for a sweep (Agg backend, no display).

Every function takes already computed data (see :mod:`postproc.packing` and
:mod:`postproc.packing_sweep`) and writes files atomically; none computes a
measure itself except for evaluating fitted curves.  Figures with nothing
to show are still written, with a note in the plot.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless machines and CI: never open a window

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.collections import EllipseCollection, LineCollection  # noqa: E402

from . import io  # noqa: E402
from .measures import k_isotropic_theory  # noqa: E402

DPI = 120
SIGMA_LABEL = r"$\sigma_v$ [N/m]"
ERRORBAR_NOTE = "error bars: ±1 sample std over seeds"


def save(fig, stem: str | Path, formats=("png",)) -> list[Path]:
    """Save ``fig`` as ``stem.<fmt>`` for each format (atomic), then close it."""
    stem = Path(stem)
    written = []
    for fmt in formats:
        path = stem.with_suffix("." + fmt)
        io.atomic_write(path, lambda fh, f=fmt: fig.savefig(fh, format=f, dpi=DPI),
                        binary=True)
        written.append(path)
    plt.close(fig)
    return written


def _note(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            fontsize=10, color="0.4", wrap=True)


def _mirror(theta_deg, values):
    """Angles in [0,180) -> closed curve over [0,360] (a normal and its
    opposite are the same contact direction)."""
    theta = np.radians(np.concatenate([theta_deg, np.asarray(theta_deg) + 180.0]))
    values = np.concatenate([values, values])
    return np.append(theta, theta[0] + 2 * np.pi), np.append(values, values[0])


def _colours(values, cmap="viridis"):
    values = list(values)
    if len(values) <= 1:
        return {v: "C0" for v in values}
    cm = plt.get_cmap(cmap)
    return {v: cm(0.9 * k / (len(values) - 1)) for k, v in enumerate(values)}


def _finite(a) -> bool:
    return bool(np.isfinite(np.asarray(a, dtype=float)).any())


# --------------------------------------------------------------------------
# one run
# --------------------------------------------------------------------------

def run_fabric_polar(analysis: dict, stem, formats=("png",)):
    """Polar diagram of the contact-normal density (1 = isotropic)."""
    fig = plt.figure(figsize=(4.6, 4.6))
    ax = fig.add_subplot(projection="polar")
    hist = analysis["fabric_hist"]
    theta, rel = np.asarray(hist["theta_deg"]), np.asarray(hist["relative_density"], float)
    if _finite(rel):
        t, r = _mirror(theta, rel)
        ax.plot(t, r, "o-", ms=3, label="contacts")
        a_c, th_c = analysis["fabric_anisotropy"], analysis["fabric_direction_deg"]
        if _finite([a_c, th_c]):
            tt = np.linspace(0, 2 * np.pi, 361)
            ax.plot(tt, 1 + a_c * np.cos(2 * (tt - np.radians(th_c))), "k--", lw=1,
                    label=rf"$1+a_c\cos 2(\theta-\theta_c)$, $a_c$={a_c:.3f}, "
                          rf"$\theta_c$={th_c:.0f}°")
        ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.22), fontsize=8)
    else:
        _note(ax, "no force-carrying particle contacts")
    ax.set_title("contact normals P(θ)/P_iso", fontsize=10)
    fig.tight_layout()
    return save(fig, stem, formats)


def _fn_angular_axes(ax, series, note_if_empty=True):
    """series: list of (label, theta_deg, fn_ratio, A, colour)."""
    drawn = False
    tt = np.linspace(0, 180, 181)
    for label, theta, ratio, A, colour in series:
        ratio = np.asarray(ratio, dtype=float)
        if not _finite(ratio):
            continue
        ax.plot(theta, ratio, "o", ms=3, color=colour, label=label)
        if _finite([A]):
            ax.plot(tt, 1 - A * np.cos(np.radians(2 * tt)), "-", color=colour, lw=1)
        drawn = True
    ax.set_xlabel("contact direction θ [deg]")
    ax.set_ylabel(r"$\langle f_n\rangle_\theta / \langle f_n\rangle$ [–]")
    ax.set_xlim(0, 180)
    ax.set_xticks(range(0, 181, 30))
    if drawn:
        ax.legend(fontsize=8)
    elif note_if_empty:
        _note(ax, "no force-carrying particle contacts")


def run_fn_angular(analysis: dict, stem, formats=("png",)):
    """Mean normal force by direction, with the fit 1 - A cos 2θ."""
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    d = analysis["fn_angular"]
    A, se, r2 = analysis["A"], analysis["A_stderr"], analysis["A_r2"]
    label = "data (3° bins)"
    if _finite([A]):
        label += f"; fit 1−A cos2θ: A = {A:.3f} ± {se:.3f}, R² = {r2:.3f}"
    _fn_angular_axes(ax, [(label, d["theta_deg"], d["fn_ratio"], A, "C0")])
    fig.tight_layout()
    return save(fig, stem, formats)


def _pfn_axes(ax_log, ax_lin, series):
    """series: list of (label, bin_centres, density, colour)."""
    drawn = False
    for label, x, p, colour in series:
        x, p = np.asarray(x, float), np.asarray(p, float)
        if len(x) == 0:
            continue
        pos = p > 0
        ax_log.semilogy(x[pos], p[pos], "o-", ms=2.5, lw=1, color=colour, label=label)
        low = x <= 1.0
        ax_lin.plot(x[low], p[low], "o-", ms=2.5, lw=1, color=colour, label=label)
        drawn = True
    ax_log.set_title("tail (log scale)", fontsize=10)
    ax_lin.set_title(r"below the mean ($f_n<\langle f_n\rangle$)", fontsize=10)
    for ax in (ax_log, ax_lin):
        ax.set_xlabel(r"$f_n/\langle f_n\rangle$ [–]")
        ax.set_ylabel(r"P($f_n/\langle f_n\rangle$) [–]")
        if drawn:
            ax.legend(fontsize=8)
        else:
            _note(ax, "no force-carrying particle contacts")
    ax_lin.set_xlim(0, 1)
    if drawn:
        ax_lin.set_ylim(bottom=0)


def run_pfn(analysis: dict, stem, formats=("png",)):
    """Probability density of normal forces: log tail and linear weak part."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8))
    d = analysis["pfn"]
    label = f"weak fraction (f<0.2⟨f⟩) = {analysis['weak_contact_fraction']:.3f}" \
        if _finite([analysis["weak_contact_fraction"]]) else "data"
    _pfn_axes(a1, a2, [(label, d["bin_centres"], d["density"], "C0")])
    fig.tight_layout()
    return save(fig, stem, formats)


def run_history(history: pd.DataFrame, stem, formats=("png",)):
    """ν, Z, σ_v and kinetic energy against time, phases shaded."""
    panels = [("volume_fraction", "ν [–]", False),
              ("coordination_number", "Z [–]", False),
              ("sigma_v", SIGMA_LABEL, False),
              ("kinetic_energy", "kinetic energy [J]", True)]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 8), sharex=True)
    t = history["time"].to_numpy(float)
    # Contiguous stretches of one phase; a phase may come back later.
    seg = (history["phase"] != history["phase"].shift()).cumsum()
    spans = history.groupby(seg).agg(phase=("phase", "first"),
                                     t0=("time", "min"), t1=("time", "max"))
    # Stretch each span to the next one's start so the shading has no gaps.
    if len(spans):
        spans["t1"] = spans["t0"].shift(-1).fillna(spans["t1"].iloc[-1])
    names = list(dict.fromkeys(spans["phase"]))
    colour = {p: plt.get_cmap("Pastel1")(k % 9) for k, p in enumerate(names)}
    for ax, (col, label, log) in zip(axes, panels):
        for _, s in spans.iterrows():
            ax.axvspan(s.t0, s.t1, color=colour[s.phase], alpha=0.6, lw=0)
        y = history[col].to_numpy(float)
        if log and (y > 0).any():
            ax.set_yscale("log", nonpositive="mask")
        if _finite(y):
            ax.plot(t, y, "k-", lw=1)
        elif len(t):
            _note(ax, "no data")
        ax.set_ylabel(label)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colour[p], alpha=0.6) for p in names]
    if handles:
        axes[0].legend(handles, names, fontsize=8, ncol=min(4, len(names)),
                       loc="lower center", bbox_to_anchor=(0.5, 1.0), title="phase")
    axes[-1].set_xlabel("time [s]")
    if len(t) == 0:
        _note(axes[0], "history.csv has no rows")
    fig.tight_layout()
    return save(fig, stem, formats)


def run_packing(particles: pd.DataFrame, contacts: pd.DataFrame, backbone_ids,
                walls: pd.DataFrame, stem, formats=("png",)):
    """Disks (rattlers in grey) and force chains, line width ∝ fn/<fn>."""
    fig, ax = plt.subplots(figsize=(6, 6))
    xy = particles[["x", "y"]].to_numpy(float)
    r = particles["radius"].to_numpy(float)
    is_bb = particles["id"].isin(backbone_ids).to_numpy()
    face = np.where(is_bb[:, None], [[0.75, 0.82, 0.95, 1]], [[0.85, 0.85, 0.85, 1]])
    ax.add_collection(EllipseCollection(2 * r, 2 * r, np.zeros_like(r), units="xy",
                                        offsets=xy, offset_transform=ax.transData,
                                        facecolors=face, edgecolors="0.5",
                                        linewidths=0.2))
    if len(contacts):
        pos = particles.set_index("id")[["x", "y"]]
        p1 = pos.loc[contacts["id1"]].to_numpy(float)
        p2 = pos.loc[contacts["id2"]].to_numpy(float)
        f = contacts["fn"].to_numpy(float)
        ax.add_collection(LineCollection(np.stack([p1, p2], axis=1), colors="firebrick",
                                         linewidths=1.5 * f / f.mean()))
    pos_w = dict(zip(walls["name"], walls["position"]))
    for name in ("left", "right"):
        if name in pos_w:
            ax.axvline(pos_w[name], color="k", lw=1)
    for name in ("bottom", "top"):
        if name in pos_w:
            ax.axhline(pos_w[name], color="k", lw=1)
    if len(xy):
        pad = r.max()
        ax.set_xlim(min(xy[:, 0].min() - pad, pos_w.get("left", np.inf)),
                    max(xy[:, 0].max() + pad, pos_w.get("right", -np.inf)))
        ax.set_ylim(min(xy[:, 1].min() - pad, pos_w.get("bottom", np.inf)),
                    max(xy[:, 1].max() + pad, pos_w.get("top", -np.inf)))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("packing and normal-force chains (grey: rattlers)", fontsize=10)
    fig.tight_layout()
    return save(fig, stem, formats)


# --------------------------------------------------------------------------
# sweep
# --------------------------------------------------------------------------

def sweep_vs_b(groups: pd.DataFrame, quantity: str, ylabel: str, stem,
               formats=("png", "pdf"), theory=None, band=None, band_label=None):
    """``quantity`` against b, one curve per μ (mean ± std over seeds).

    ``groups`` has columns mu, b, <quantity>_mean, <quantity>_std. ``band``, grouped the same
    way (another sweep, e.g. the same points over seeds in smaller boxes), is drawn behind
    each μ as a shaded mean ± 1 std with a thin dashed mean, labelled ``band_label``.
    """
    fig, ax = plt.subplots(figsize=(5.5, 4))
    mean, std = f"{quantity}_mean", f"{quantity}_std"
    drawn = False
    mus = sorted(set(groups["mu"].unique()) if len(groups) else set())
    band_mus = sorted(band["mu"].unique()) if band is not None and len(band) else []
    colour = _colours(sorted(set(mus) | set(band_mus)), "plasma")
    for mu in band_mus:
        g = band[(band["mu"] == mu) & np.isfinite(band[mean])].sort_values("b")
        if g.empty:
            continue
        sd = g[std].fillna(0.0)
        ax.fill_between(g["b"], g[mean] - sd, g[mean] + sd, color=colour[mu], alpha=0.18, lw=0)
        ax.plot(g["b"], g[mean], "--", lw=0.8, color=colour[mu],
                label=None if mu in mus else f"μ = {mu:g} (reference only)")
    if band_mus and band_label:
        ax.fill_between([], [], [], color="0.5", alpha=0.25, lw=0, label=band_label)
    for mu in mus:
        g = groups[(groups["mu"] == mu) & np.isfinite(groups[mean])].sort_values("b")
        if g.empty:
            continue
        ax.errorbar(g["b"], g[mean], yerr=g[std].fillna(0.0), fmt="o-", ms=4,
                    capsize=3, color=colour[mu], label=f"μ = {mu:g}")
        drawn = True
    ax.set_xlabel("rolling resistance b = a/d_min [–]")
    ax.set_ylabel(ylabel)
    if drawn:
        ax.legend(fontsize=8, title=ERRORBAR_NOTE, title_fontsize=7)
    else:
        _note(ax, f"no finite {quantity} with known b and μ")
    fig.tight_layout()
    return save(fig, stem, formats)


def _scatter_by_mu(ax, ok: pd.DataFrame, x: str, y: str) -> None:
    """One marker per run, coloured by μ (grey where μ is unknown)."""
    mus = sorted(ok["mu"].dropna().unique())
    colour = _colours(mus, "plasma")
    for mu in mus:
        g = ok[ok["mu"] == mu]
        ax.plot(g[x], g[y], "o", ms=4, color=colour[mu], label=f"μ = {mu:g}")
    rest = ok[ok["mu"].isna()]
    if len(rest):
        ax.plot(rest[x], rest[y], "o", ms=4, color="0.5", label="μ unknown")


def sweep_nu_vs_z(runs: pd.DataFrame, fit: dict, stem, formats=("png", "pdf")):
    """ν against Z for all runs, coloured by μ, with one quadratic fit."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ok = runs[np.isfinite(runs["volume_fraction"]) & np.isfinite(runs["coordination_number"])]
    if ok.empty:
        _note(ax, "no run with finite ν and Z")
    else:
        _scatter_by_mu(ax, ok, "coordination_number", "volume_fraction")
        if _finite(fit["coef"]):
            z = np.linspace(ok["coordination_number"].min(),
                            ok["coordination_number"].max(), 100)
            ax.plot(z, np.polyval(fit["coef"], z), "k--", lw=1,
                    label=f"quadratic fit, R² = {fit['r2']:.3f}")
        ax.legend(fontsize=8)
    ax.set_xlabel("coordination number Z (no rattlers) [–]")
    ax.set_ylabel("volume fraction ν [–]")
    fig.tight_layout()
    return save(fig, stem, formats)


def sweep_fabric_polar(curves: list, stem, formats=("png", "pdf")):
    """curves: list of (label, theta_deg, relative_density)."""
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="polar")
    drawn = False
    for k, (label, theta, rel) in enumerate(curves):
        rel = np.asarray(rel, float)
        if not _finite(rel):
            continue
        t, r = _mirror(np.asarray(theta, float), rel)
        ax.plot(t, r, "-", lw=1.5, color=f"C{k}", label=label)
        drawn = True
    if drawn:
        ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.25), fontsize=8, ncol=1)
    else:
        _note(ax, "no fabric data")
    ax.set_title("contact-normal density P(θ)/P_iso [–]", fontsize=10)
    fig.tight_layout()
    return save(fig, stem, formats)


def sweep_fn_angular(series: list, mu: float, stem, formats=("png", "pdf")):
    """series: list of (b, theta_deg, fn_ratio, A) at one μ."""
    fig, ax = plt.subplots(figsize=(6, 4.2))
    colour = _colours([s[0] for s in series])
    _fn_angular_axes(ax, [(f"b = {b:g}, A = {A:.3f}" if _finite([A]) else f"b = {b:g}",
                           th, ra, A, colour[b]) for b, th, ra, A in series])
    ax.set_title("normal force by direction" +
                 (f", μ = {mu:g} (lines: 1 − A cos 2θ)" if _finite([mu]) else ""),
                 fontsize=10)
    fig.tight_layout()
    return save(fig, stem, formats)


def sweep_k_vs_a(runs: pd.DataFrame, fit: dict, stem, formats=("png", "pdf"), paper=None):
    """K against A for all runs with the linear fit and the isotropic theory; ``paper`` =
    (alpha, beta) adds the study's own fit line."""
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ok = runs[np.isfinite(runs["A"]) & np.isfinite(runs["K"])]
    if ok.empty:
        _note(ax, "no run with finite K and A")
    else:
        _scatter_by_mu(ax, ok, "A", "K")
        lo, hi = min(0.0, ok["A"].min()), max(ok["A"].max(), 0.1)
        a = np.linspace(lo, hi, 100)
        ax.plot(a, k_isotropic_theory(a), "k:", lw=1.2,
                label="theory K = (1 − A/2)/(1 + A/2)")
        if _finite(fit["coef"]):
            alpha, beta = -fit["coef"][0], fit["coef"][1]
            ax.plot(a, beta - alpha * a, "k--", lw=1,
                    label=f"fit K = −αA + β")
            ax.text(0.97, 0.97, f"α = {alpha:.3f}\nβ = {beta:.3f}\nR² = {fit['r2']:.3f}",
                    transform=ax.transAxes, ha="right", va="top", fontsize=9,
                    bbox=dict(fc="white", ec="0.7"))
        else:
            ax.text(0.97, 0.97, "fit needs ≥ 2 distinct A", transform=ax.transAxes,
                    ha="right", va="top", fontsize=9, color="0.4")
        if paper is not None:
            ax.plot(a, paper[1] - paper[0] * a, "-.", color="C3", lw=1,
                    label=f"paper: K = −{paper[0]:g}A + {paper[1]:g}")
        ax.legend(fontsize=8, loc="lower left")
    ax.set_xlabel("normal-force anisotropy A [–]")
    ax.set_ylabel("K = σ_h/σ_v [–]")
    fig.tight_layout()
    return save(fig, stem, formats)


def sweep_pfn(series: list, mu: float, stem, formats=("png", "pdf")):
    """series: list of (b, bin_centres, density) at one μ."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    colour = _colours([s[0] for s in series])
    _pfn_axes(a1, a2, [(f"b = {b:g}", x, p, colour[b]) for b, x, p in series])
    if _finite([mu]):
        fig.suptitle(f"normal-force distribution, μ = {mu:g}", fontsize=10)
    fig.tight_layout()
    return save(fig, stem, formats)




# -- the study under several packing methods (postproc.methods)

_METHOD_STYLE = ("o-", "s--", "^-.", "D:")


def methods_vs_b(groups: pd.DataFrame, quantity: str, symbol: str, order, stem, formats=("png",)):
    """``quantity`` against b, one panel per μ, one line per method (mean ± std over seeds)."""
    mus = sorted(groups["mu"].unique())
    fig, axes = plt.subplots(1, len(mus), figsize=(3.6 * len(mus), 3.4), sharey=True, squeeze=False)
    colour = _colours(list(range(len(order))), "viridis")
    for ax, mu in zip(axes[0], mus):
        for k, m in enumerate(order):
            g = groups[(groups["method"] == m) & (groups["mu"] == mu)].sort_values("b")
            if g.empty:
                continue
            ax.errorbar(g["b"], g[f"{quantity}_mean"], yerr=g[f"{quantity}_std"].fillna(0.0),
                        fmt=_METHOD_STYLE[k % len(_METHOD_STYLE)], ms=4, capsize=3, color=colour[k], label=m)
        ax.set_title(f"μ = {mu:g}", fontsize=9)
        ax.set_xlabel("b [–]")
    axes[0][0].set_ylabel(symbol)
    # one legend for every method, though a panel may lack one of them
    handles = {}
    for ax in axes[0]:
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    axes[0][0].legend(handles.values(), handles.keys(), fontsize=7, title=ERRORBAR_NOTE, title_fontsize=6)
    fig.tight_layout()
    return save(fig, stem, formats)


def methods_scatter(runs: pd.DataFrame, x: str, y: str, order, coefs: dict, xlabel: str, ylabel: str, stem,
                    formats=("png",)):
    """``y`` against ``x`` for every run, coloured by method, with each method's fitted polynomial
    (``coefs[method]``, highest power first)."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    colour = _colours(list(range(len(order))), "viridis")
    for k, m in enumerate(order):
        r = runs[(runs["method"] == m) & np.isfinite(runs[x]) & np.isfinite(runs[y])]
        if r.empty:
            continue
        ax.plot(r[x], r[y], _METHOD_STYLE[k % len(_METHOD_STYLE)][0], ms=4, color=colour[k], alpha=0.7, label=m)
        if _finite(coefs.get(m, [np.nan])):
            xs = np.linspace(r[x].min(), r[x].max(), 100)
            ax.plot(xs, np.polyval(coefs[m], xs), "-", lw=1, color=colour[k])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save(fig, stem, formats)


def rate_study(rates: pd.DataFrame, measures, stem, formats=("png",)):
    """Each measure against the pluviation rate (mean ± std over seeds); deposition, the rate too high
    to resolve, as a line."""
    fig, axes = plt.subplots(1, len(measures), figsize=(3.0 * len(measures), 3.2), squeeze=False)
    finite = rates[np.isfinite(rates["pluviation_rate"])]
    dep = rates[~np.isfinite(rates["pluviation_rate"])]
    for ax, (col, sym) in zip(axes[0], measures):
        ax.errorbar(finite["pluviation_rate"], finite[f"{col}_mean"], yerr=finite[f"{col}_std"].fillna(0.0),
                    fmt="o-", ms=4, capsize=3, label="pluviation")
        if len(dep):
            m, sd = dep[f"{col}_mean"].iloc[0], dep[f"{col}_std"].fillna(0.0).iloc[0]
            ax.axhline(m, color="k", lw=1, ls="--", label="deposition")
            ax.axhspan(m - sd, m + sd, color="0.5", alpha=0.2, lw=0)
        ax.set_xscale("log")
        ax.set_xlabel("rate [kg/(m·s)]")
        ax.set_title(sym, fontsize=9)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return save(fig, stem, formats)


def run_shear(shear: pd.DataFrame, analysis: dict, stem, formats=("png",)):
    """A biaxial test against axial strain: stress ratio (with its peak and the critical-state
    window and mean), volumetric strain, ν and Z."""
    fig, axes = plt.subplots(2, 2, figsize=(8, 6), sharex=True)
    ea = shear["axial_strain"]
    lo, hi = analysis.get("cs_window", [np.nan, np.nan])
    panels = (("stress_ratio", "(σ₁ − σ₃)/(σ₁ + σ₃) [–]"), ("volumetric_strain", "ε_v (compression > 0) [–]"),
              ("volume_fraction", "ν [–]"), ("coordination_number", "Z = 2M/N [–]"))
    for ax, (col, label) in zip(axes.flat, panels):
        ax.plot(ea, shear[col], "-", lw=1)
        ax.set_ylabel(label)
        if np.isfinite(lo):
            ax.axvspan(lo, hi, color="0.5", alpha=0.15, lw=0)
    ax = axes[0][0]
    if np.isfinite(analysis.get("sin_phi_peak", np.nan)):
        ax.plot([analysis["axial_strain_peak"]], [analysis["sin_phi_peak"]], "rv",
                label=f"peak (smoothed) sin φ = {analysis['sin_phi_peak']:.3f}")
        ax.hlines(analysis["sin_phi_cs"], lo, hi, colors="k", label=f"critical state sin φ = {analysis['sin_phi_cs']:.3f}")
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel("axial strain ε_a [–]")
    fig.tight_layout()
    return save(fig, stem, formats)


# -- biaxial sweeps (postproc.strength)


def strength_vs_b(groups: pd.DataFrame, stem, formats=("png",)):
    """sin φ at peak and at the critical state against b, one line per μ (mean ± std over seeds)."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    mus = sorted(groups["mu"].unique())
    colour = _colours(mus, "plasma")
    for ax, (col, title) in zip(axes, (("sin_phi_peak", "peak"), ("sin_phi_cs", "critical state"))):
        for mu in mus:
            g = groups[groups["mu"] == mu].sort_values("b")
            ax.errorbar(g["b"], g[f"{col}_mean"], yerr=g[f"{col}_std"].fillna(0.0), fmt="o-", ms=4, capsize=3,
                        color=colour[mu], label=f"μ = {mu:g}")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("rolling resistance b [–]")
    axes[0].set_ylabel("sin φ = (σ₁ − σ₃)/(σ₁ + σ₃) [–]")
    axes[0].legend(fontsize=7, title=ERRORBAR_NOTE, title_fontsize=6)
    fig.tight_layout()
    return save(fig, stem, formats)


def jaky(table: pd.DataFrame, stem, formats=("png",), full: pd.DataFrame | None = None):
    """The packing study's K against Jaky's 1 − sin φ (peak and critical state), coloured by μ; with
    ``full``, the full-size packings' K against the critical-state 1 − sin φ as well (squares)."""
    fig, ax = plt.subplots(figsize=(5, 4.5))
    mus = sorted(table["mu"].unique())
    colour = _colours(mus, "plasma")
    for mu in mus:
        g = table[table["mu"] == mu]
        ax.errorbar(g["K0_peak"], g["K"], yerr=g["K_std"].fillna(0.0), fmt="v", ms=5, color=colour[mu],
                    label=f"μ = {mu:g}, peak φ")
        ax.errorbar(g["K0_cs"], g["K"], yerr=g["K_std"].fillna(0.0), fmt="o", ms=5, mfc="none", color=colour[mu],
                    label=f"μ = {mu:g}, critical-state φ")
        if full is not None and len(full):
            f = full[np.isclose(full["mu"], mu)]
            if len(f):
                ax.plot(f["K0_cs"], f["K"], "s", ms=4, color=colour[mu], alpha=0.7,
                        label=f"μ = {mu:g}, critical-state φ, K at full size")
    ks = [table["K0_peak"], table["K0_cs"], table["K"]] + ([full["K"]] if full is not None and len(full) else [])
    lo = float(np.nanmin([k.min() for k in ks])) - 0.05
    hi = float(np.nanmax([k.max() for k in ks])) + 0.05
    ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="K = 1 − sin φ (Jaky)")
    ax.set_xlabel("1 − sin φ [–]")
    ax.set_ylabel("K = σ_h/σ_v of the packing study [–]")
    ax.legend(fontsize=6)
    fig.tight_layout()
    return save(fig, stem, formats)


def avalanche_vs_b(groups: pd.DataFrame, published: dict, stem, formats=("png",)):
    """The avalanche angle (filled) and the rest angle after it (open) against b, one colour per μ
    (mean ± std over seeds), with the published avalanche angle."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    mus = sorted(groups["mu"].unique())
    colour = _colours(mus, "plasma")
    for mu in mus:
        g = groups[groups["mu"] == mu].sort_values("b")
        ax.errorbar(g["b"], g["avalanche_angle_deg_mean"], yerr=g["avalanche_angle_deg_std"].fillna(0.0), fmt="o-",
                    ms=4, capsize=3, color=colour[mu], label=f"μ = {mu:g}, avalanche")
        ax.errorbar(g["b"], g["rest_angle_deg_mean"], yerr=g["rest_angle_deg_std"].fillna(0.0), fmt="o--", ms=4,
                    mfc="none", capsize=3, color=colour[mu], label=f"μ = {mu:g}, at rest after")
    for (mu, b), deg in published.items():
        ax.plot([b], [deg], "k*", ms=9, label=f"published avalanche angle, μ = {mu:g} (rigid disks)")
    ax.set_xlabel("rolling resistance b [–]")
    ax.set_ylabel("surface angle [°]")
    ax.legend(fontsize=6, title=ERRORBAR_NOTE, title_fontsize=6)
    fig.tight_layout()
    return save(fig, stem, formats)


def repose_vs_damping(runs: pd.DataFrame, fits: pd.DataFrame, published: dict, stem, formats=("png",)):
    """Every heap's angle of repose against the local damping it came to rest under, one colour per
    (μ, b), with each (μ, b)'s least-squares line extended to no damping and the published points."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    keys = sorted({(r.mu, r.b) for r in runs.itertuples()})
    colour = _colours(keys, "viridis")
    for mu, b in keys:
        d = runs[(runs["mu"] == mu) & (runs["b"] == b)]
        ax.plot(d["damping"], d["repose_angle_deg"], "o", ms=4, mfc="none", color=colour[(mu, b)],
                label=f"μ = {mu:g}, b = {b:g}")
        f = fits[(fits["mu"] == mu) & (fits["b"] == b)]
        if len(f):
            xs = np.array([0.0, float(d["damping"].max())])
            ax.plot(xs, f["angle_undamped"].iloc[0] + f["slope"].iloc[0] * xs, "-", lw=0.8, color=colour[(mu, b)])
    for (mu, b), deg in published.items():
        ax.plot([0.0], [deg], "k*", ms=9, label=f"published, μ = {mu:g}, b = {b:g} (rigid disks)")
    ax.set_xlabel("local damping the heap came to rest under [–]")
    ax.set_ylabel("angle of repose [°]")
    ax.set_xlim(left=-0.005)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, stem, formats)


def repose_vs_b(groups: pd.DataFrame, published: dict, stem, formats=("png",)):
    """The angle of repose against b, one line per μ (mean ± std over seeds), with published points."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    mus = sorted(groups["mu"].unique())
    colour = _colours(mus, "plasma")
    for mu in mus:
        g = groups[groups["mu"] == mu].sort_values("b")
        ax.errorbar(g["b"], g["repose_angle_deg_mean"], yerr=g["repose_angle_deg_std"].fillna(0.0), fmt="o-", ms=4,
                    capsize=3, color=colour[mu], label=f"μ = {mu:g}")
    for (mu, b), deg in published.items():
        ax.plot([b], [deg], "k*", ms=9, label=f"published, μ = {mu:g} (rigid disks)")
    ax.set_xlabel("rolling resistance b [–]")
    ax.set_ylabel("angle of repose [°]")
    ax.legend(fontsize=7, title=ERRORBAR_NOTE, title_fontsize=6)
    fig.tight_layout()
    return save(fig, stem, formats)
