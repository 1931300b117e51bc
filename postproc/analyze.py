"""Analyse one run folder: ``analysis.json`` and ``figures/*.png``.

``analysis.json`` holds the contract keys :data:`ANALYSIS_KEYS` (SI units,
stresses in N/m, angles in deg; NaN is written as ``null``) plus the binned
data needed by the sweep aggregate (``fn_angular``, ``fabric_hist``,
``pfn``), provenance copied from ``summary.json`` (``b``, ``mu``, ``n``,
``seed``, ``converged``, ``scenario``, ``method``) and the simulation's own values under
``simulation`` for cross-checking.  See :mod:`postproc.measures` for the
definitions.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import biaxial, io, measures
from .errors import PostprocError

ANALYSIS_FILE = "analysis.json"
FIGURES_DIR = "figures"
#: scenario=biaxial: the shear's curves (postproc.biaxial.shear_table)
SHEAR_CSV = "shear.csv"
DEPOSITED_DIR = "deposited"

#: Bumped whenever the content of analysis.json changes, so that a sweep
#: aggregate recomputes results written by an older postproc.
ANALYSIS_VERSION = 1

#: Keys every analysis.json has (the contract with the rest of rollpack).
ANALYSIS_KEYS = (
    "volume_fraction", "coordination_number", "coordination_number_all",
    "rattler_fraction", "fabric_anisotropy", "fabric_direction_deg",
    "sigma_v", "sigma_h", "K", "A", "A_stderr", "A_r2",
    "weak_contact_fraction", "n_contacts", "n_particles",
)
#: Binned data stored for the aggregate.
BINNED_KEYS = ("fn_angular", "fabric_hist", "pfn")
#: Figures of one run, written as figures/<name>.png.
# Names differ from the sweep figures so that a sweep folder which is itself a
# run folder does not get its figures overwritten.
RUN_FIGURES = ("contact_fabric", "fn_vs_theta", "fn_distribution", "history", "packing")

_PROVENANCE = ("b", "mu", "n", "seed")
#: A summary.json without ``scenario`` or ``method`` was written before they were parameters,
#: when every run was the study's packing prepared by deposition.
DEFAULT_KIND = {"scenario": "packing", "method": "deposition"}
_SIMULATION = ("volume_fraction", "coordination_number", "sigma_v", "sigma_h", "K")


def _converged(value):
    if isinstance(value, str):
        return value.strip().lower() in ("1", "true", "yes")
    return None if value is None else bool(value)


def _sheared(summary: dict) -> bool:
    """The final state of a biaxial test (its intermediate states were never sheared)."""
    return summary.get("scenario") == "biaxial" and summary.get("state", "final") == "final"


def run_kind(summary: dict) -> dict:
    """``{"scenario": ..., "method": ...}`` of the run whose summary.json is ``summary``."""
    return {k: str(summary.get(k) or v) for k, v in DEFAULT_KIND.items()}


def compute(run: io.RunData) -> tuple[dict, np.ndarray]:
    """All measures of one run.

    Returns the analysis dict and the ids of the backbone (non-rattler)
    particles (used by the packing figure).
    """
    s = run.summary
    width, height = s["width"], s["height"]
    pc = measures.force_carrying_particle_contacts(run.contacts)
    angle, fn = pc["angle_deg"].to_numpy(), pc["fn"].to_numpy()
    pids = run.particles["id"].to_numpy()

    coord = measures.coordination(pids, pc["id1"].to_numpy(), pc["id2"].to_numpy())
    wc = run.contacts[(run.contacts["kind"] == "wall") & (run.contacts["fn"] > 0)]
    a_c, theta_c = measures.fabric_anisotropy(angle)
    stresses = measures.wall_stresses(run.walls, width, height)
    fn_ang = measures.fn_angular(angle, fn)
    fit = measures.fit_cos2(fn_ang["theta_deg"], fn_ang["fn_ratio"])
    hist = measures.angular_histogram(angle)
    pfn = measures.pfn(fn)

    analysis = {
        "volume_fraction": measures.volume_fraction(run.particles["radius"], width, height),
        "coordination_number": coord["coordination_number"],
        "coordination_number_all": coord["coordination_number_all"],
        "rattler_fraction": coord["rattler_fraction"],
        "fabric_anisotropy": a_c,
        "fabric_direction_deg": theta_c,
        "sigma_v": stresses["sigma_v"],
        "sigma_h": stresses["sigma_h"],
        "K": stresses["K"],
        "A": fit["A"],
        "A_stderr": fit["A_stderr"],
        "A_r2": fit["A_r2"],
        "weak_contact_fraction": measures.weak_contact_fraction(fn),
        "n_contacts": int(len(pc)),
        "n_particles": int(len(pids)),
        # extras
        "n_rattlers": coord["n_rattlers"],
        "n_backbone_contacts": coord["n_backbone_contacts"],
        "n_wall_contacts": int(len(wc)),
        "coordination_number_with_walls": measures.coordination_with_walls(
            pids, pc["id1"].to_numpy(), pc["id2"].to_numpy(),
            np.where(np.isin(wc["id1"], pids), wc["id1"], wc["id2"])),
        "mean_fn": fn_ang["mean_fn"],
        "width": width,
        "height": height,
        **{k: io.as_float(s.get(k)) for k in _PROVENANCE},
        **run_kind(s),
        "converged": _converged(s.get("converged")),
        # runs from before the engine seam were all YADE's
        "engine": str(s.get("engine") or "yade"),
        # the native engine's arithmetic for rotations (quaternion: YADE's, bit for bit; angle)
        "engine_variant": (f"native ({s.get('native_rotation', 'quaternion')})"
                           if s.get("engine") == "native" else str(s.get("engine") or "yade")),
        "simulation": {k: io.as_float(s.get(k)) for k in _SIMULATION},
        "fn_angular": {"theta_deg": fn_ang["theta_deg"], "fn_ratio": fn_ang["fn_ratio"],
                       "count": fn_ang["count"]},
        "fabric_hist": hist,
        "pfn": pfn,
        "postproc_version": ANALYSIS_VERSION,
    }
    if _sheared(s):  # the strength, from the shear's history
        analysis.update(biaxial.strength(biaxial.shear_rows(run.history)))
    return analysis, pids[coord["backbone"]]


def write_run_figures(run: io.RunData, analysis: dict, backbone_ids,
                      formats=("png",)) -> list[Path]:
    """Write the per-run figures into ``<run>/figures/``."""
    from . import figures  # matplotlib is only imported when figures are wanted

    out = run.path / FIGURES_DIR
    pc = measures.force_carrying_particle_contacts(run.contacts)
    written = []
    written += figures.run_fabric_polar(analysis, out / "contact_fabric", formats)
    written += figures.run_fn_angular(analysis, out / "fn_vs_theta", formats)
    written += figures.run_pfn(analysis, out / "fn_distribution", formats)
    written += figures.run_history(run.history, out / "history", formats)
    written += figures.run_packing(run.particles, pc, backbone_ids, run.walls,
                                   out / "packing", formats)
    if _sheared(run.summary):
        written += figures.run_shear(biaxial.shear_rows(run.history), analysis, out / "shear", formats)
    return written


def analyze_run(run_dir, figures: bool = True, deposited: bool = True) -> dict:
    """Analyse ``run_dir`` (and its ``deposited/`` state if present and asked).

    Writes ``analysis.json`` (and figures) in each analysed folder and
    returns the analysis of ``run_dir``; the deposited one is stored under
    the key ``deposited`` of the returned dict only (not in the file).
    """
    if _scenario(run_dir) == "repose":  # a heap, not a packing in a box: its angle of repose
        from . import repose
        return repose.analyze_run(run_dir, figures=figures)
    if _scenario(run_dir) == "avalanche":  # a tilted layer: its avalanche and rest angles
        from . import avalanche
        return avalanche.analyze_run(run_dir, figures=figures)
    run = io.read_run(run_dir)
    analysis, backbone = compute(run)
    if _sheared(run.summary):
        io.write_csv(run.path / SHEAR_CSV, biaxial.shear_table(biaxial.shear_rows(run.history)))
    io.write_json(run.path / ANALYSIS_FILE, analysis)
    if figures:
        write_run_figures(run, analysis, backbone)
    result = dict(analysis)
    dep = Path(run_dir) / DEPOSITED_DIR
    if deposited and (dep / io.SUMMARY).is_file():
        result["deposited"] = analyze_run(dep, figures=figures, deposited=False)
    return result


def _scenario(run_dir) -> str:
    """The scenario summary.json names (packing when it names none or cannot be read: the packing's
    reading then says what is wrong)."""
    try:
        return str(io.read_json(Path(run_dir) / io.SUMMARY).get("scenario") or "packing")
    except PostprocError:
        return "packing"


def is_fresh(run_dir) -> bool:
    """True if ``analysis.json`` is newer than every input and complete."""
    path = Path(run_dir) / ANALYSIS_FILE
    try:
        if path.stat().st_mtime <= io.inputs_mtime(run_dir):
            return False
        data = io.read_json(path)
    except (OSError, PostprocError):
        return False
    return (data.get("postproc_version") == ANALYSIS_VERSION
            and all(k in data for k in ANALYSIS_KEYS + BINNED_KEYS))


def load_analysis(run_dir) -> dict:
    """Read ``analysis.json`` with ``null`` turned back into NaN."""
    data = io.read_json(Path(run_dir) / ANALYSIS_FILE)
    for key in ANALYSIS_KEYS:
        if data.get(key) is None:
            data[key] = math.nan
    return data


def load_or_analyze(run_dir, force: bool = False, figures: bool = True) -> dict:
    """Reuse a fresh ``analysis.json``, else analyse the run (no deposited/).

    With ``figures`` the run is also re-analysed when a run figure is missing.
    A published run (``analysis.json`` without the exports) cannot be
    re-analysed: its analysis is read as it is, and refused if an older
    post-processing version wrote it.
    """
    if not (Path(run_dir) / io.CONTACTS).exists() and (Path(run_dir) / ANALYSIS_FILE).exists():
        data = load_analysis(run_dir)
        if data.get("postproc_version") != ANALYSIS_VERSION:
            raise PostprocError(
                f"{Path(run_dir) / ANALYSIS_FILE}: written by post-processing version "
                f"{data.get('postproc_version')!r}, this is {ANALYSIS_VERSION!r}, and the run's "
                f"exports are not here to analyse it again")
        return data
    fig_dir = Path(run_dir) / FIGURES_DIR
    have_figures = not figures or all((fig_dir / f"{name}.png").exists()
                                      for name in RUN_FIGURES)
    if not force and have_figures and is_fresh(run_dir):
        return load_analysis(run_dir)
    analyze_run(run_dir, figures=figures, deposited=False)
    return load_analysis(run_dir)
