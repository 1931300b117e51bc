"""One packing in its box (scenario ``packing``, and a biaxial test's packing, ``biaxial``):
``analysis.json`` and ``figures/*.png``.

``analysis.json`` holds the contract keys :data:`ANALYSIS_KEYS` (SI units,
stresses in N/m, angles in deg; NaN is written as ``null``) plus the binned
data needed by the sweep aggregate (``fn_angular``, ``fabric_hist``,
``pfn``), provenance copied from ``summary.json`` (``b``, ``mu``, ``n``,
``seed``, ``converged``, ``scenario``, ``method``) and the simulation's own values under
``simulation`` for cross-checking. A biaxial test's final state adds its strength
(:mod:`postproc.biaxial`) and writes its shear curves to ``shear.csv``. See
:mod:`postproc.measures` for the definitions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import biaxial, io, measures, recorded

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
_SIMULATION = ("volume_fraction", "coordination_number", "sigma_v", "sigma_h", "K")


def _converged(value):
    if isinstance(value, str):
        return value.strip().lower() in ("1", "true", "yes")
    return None if value is None else bool(value)


def _sheared(summary: dict, shear: bool) -> bool:
    """The final state of a biaxial test (its intermediate states were never sheared)."""
    return shear and summary.get("state", "final") == "final"


def compute(run: io.RunData, shear: bool = False) -> tuple[dict, np.ndarray]:
    """All measures of one run; with ``shear`` (a biaxial test), the strength from its final
    state's shear history too.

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
        **recorded.run_kind(s),
        "converged": _converged(s.get("converged")),
        "engine": str(recorded.get(s, "engine")),
        # the native engine's arithmetic for rotations (quaternion: YADE's, bit for bit; angle)
        "engine_variant": (f"native ({recorded.get(s, 'native_rotation')})"
                           if s.get("engine") == "native" else str(recorded.get(s, "engine"))),
        "simulation": {k: io.as_float(s.get(k)) for k in _SIMULATION},
        "fn_angular": {"theta_deg": fn_ang["theta_deg"], "fn_ratio": fn_ang["fn_ratio"],
                       "count": fn_ang["count"]},
        "fabric_hist": hist,
        "pfn": pfn,
        "postproc_version": io.ANALYSIS_VERSION,
    }
    if _sheared(s, shear):  # the strength, from the shear's history
        analysis.update(biaxial.strength(biaxial.shear_rows(run.history)))
    return analysis, pids[coord["backbone"]]


def write_run_figures(run: io.RunData, analysis: dict, backbone_ids,
                      formats=("png",), shear: bool = False) -> list[Path]:
    """Write the per-run figures into ``<run>/figures/``."""
    from . import figures  # matplotlib is only imported when figures are wanted

    out = run.path / io.FIGURES_DIR
    pc = measures.force_carrying_particle_contacts(run.contacts)
    written = []
    written += figures.run_fabric_polar(analysis, out / "contact_fabric", formats)
    written += figures.run_fn_angular(analysis, out / "fn_vs_theta", formats)
    written += figures.run_pfn(analysis, out / "fn_distribution", formats)
    written += figures.run_history(run.history, out / "history", formats)
    written += figures.run_packing(run.particles, pc, backbone_ids, run.walls,
                                   out / "packing", formats)
    if _sheared(run.summary, shear):
        written += figures.run_shear(biaxial.shear_rows(run.history), analysis, out / "shear", formats)
    return written


def analyze_run(run_dir, figures: bool = True, deposited: bool = True, shear: bool = False) -> dict:
    """Analyse ``run_dir`` (and its ``deposited/`` state if present and asked); ``shear``: a
    biaxial test, whose final state is sheared.

    Writes ``analysis.json`` (and figures) in each analysed folder and
    returns the analysis of ``run_dir``; the deposited one is stored under
    the key ``deposited`` of the returned dict only (not in the file).
    """
    run = io.read_run(run_dir)
    analysis, backbone = compute(run, shear)
    if _sheared(run.summary, shear):
        io.write_csv(run.path / io.SHEAR_CSV, biaxial.shear_table(biaxial.shear_rows(run.history)))
    io.write_json(run.path / io.ANALYSIS, analysis)
    if figures:
        write_run_figures(run, analysis, backbone, shear=shear)
    result = dict(analysis)
    dep = Path(run_dir) / io.DEPOSITED_DIR
    if deposited and (dep / io.SUMMARY).is_file():
        result["deposited"] = analyze_run(dep, figures=figures, deposited=False, shear=shear)
    return result


def analyze_test(run_dir, figures: bool = True, deposited: bool = True) -> dict:
    """A biaxial test: :func:`analyze_run` with its final state sheared."""
    return analyze_run(run_dir, figures=figures, deposited=deposited, shear=True)


def is_fresh(run_dir) -> bool:
    """True if ``analysis.json`` is newer than every input and complete."""
    return io.analysis_is_fresh(run_dir, ANALYSIS_KEYS + BINNED_KEYS)


def describe(a: dict) -> str:
    """One line of what the analysis found, for the command line."""
    return (f"nu={io.as_text(a['volume_fraction'])} Z={io.as_text(a['coordination_number'])} "
            f"K={io.as_text(a['K'])} A={io.as_text(a['A'])} a_c={io.as_text(a['fabric_anisotropy'])}"
            + (" (+deposited)" if "deposited" in a else ""))
