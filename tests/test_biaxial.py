"""scenario=biaxial: a sample made by any method, consolidated to sigma_confining
without gravity, then sheared by the top wall at a constant axial strain rate with the side walls
servoed to sigma_confining. What each sample measures (strains, principal stresses, the stress
ratio, the inertial number) on snapshots of known walls; the strength postproc.biaxial reads from a
synthetic history of known peak, critical state and dilatancy; the parameters and their refusals;
the phases on the stand-in and resumed mid-shear; and small native runs: a frictionless sample is
weak (its sin(phi) near the small value of frictionless disks) and friction makes it stronger,
the side walls hold sigma_confining, and a run killed mid-shear resumes byte for byte."""
import math
import os

import numpy as np
import pandas as pd
import pytest

import runs
import synthetic
from postproc import biaxial as pb
from rollpack import params, protocol, scenarios
from rollpack.scenarios import biaxial, packing, phases
from rollpack.runfolder import RunFolder
from rollpack.snapshot import CONTACT_COLUMNS, Snapshot
from runs import standin_params as run_params, straight_run as straight, summary as read_summary

EXPORTS = ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "consolidated/particles.csv",
           "consolidated/contacts.csv", "consolidated/walls.csv", "deposited/particles.csv")


# ------------------------------------------------------------------ the parameters


def test_bad_biaxial_parameters_are_refused_naming_them():
    for name, bad, why in (("strain_rate", 0, "must be > 0"), ("strain_rate", -1.0, "must be > 0"),
                           ("sigma_confining", 0, "must be > 0"), ("axial_strain_max", 0, r"must lie in \(0, 0.9\)"),
                           ("axial_strain_max", 0.95, r"must lie in \(0, 0.9\)")):
        with pytest.raises(params.ParameterError, match=rf"{name}={bad!r} {why}"):
            params.validate({"scenario": "biaxial", name: bad})
    # too fast to be quasi-static: I = rate*d_mean*sqrt(rho/sigma_3) above 1e-3
    with pytest.raises(params.ParameterError, match=r"strain_rate=10.0 shears at an inertial number 0.0015 > 0.001"):
        params.validate(dict(scenario="biaxial", strain_rate=10.0))
    with pytest.raises(params.ParameterError, match=r"takes 6 s to reach axial_strain_max=0.3, beyond max_phase_time"):
        params.validate(dict(scenario="biaxial", strain_rate=0.05))
    # the packing study reads none of them
    with pytest.raises(params.ParameterError, match=r"strain_rate=2.0 is not read by scenario=packing"):
        params.validate(dict(strain_rate=2.0))
    assert params.row_name(dict(scenario="biaxial", b=0.1, method="isotropic")) == \
        "b=0.1_mu=0.36_n=19186_seed=1_method=isotropic_scenario=biaxial"


def test_the_preparation_is_the_methods_then_consolidation_and_shear():
    phases = lambda **kw: [ph.name for ph in biaxial.biaxial_phases(params.validate(dict(scenario="biaxial", **kw)))]  # noqa: E731
    assert phases() == ["deposition", "deposition_equilibrium", "consolidation", "shear"]
    assert phases(method="isotropic") == ["isotropic", "consolidation", "shear"]
    assert phases(method="pluviation") == ["pluviation", "deposition_equilibrium", "consolidation", "shear"]
    assert not biaxial.SHEAR.needs_steady and biaxial.CONSOLIDATION.needs_steady
    assert scenarios.get("biaxial") is biaxial.BIAXIAL


# ------------------------------------------------------------------ what a sample measures


class FakeRun:
    def __init__(self, p, ref):
        self.p, self.state = p, dict(phase="shear", shear_reference=ref)


def box(width, height, f_top, f_side):
    """A snapshot of one disk in a box of the given size whose walls carry the given forces [N]."""
    one = dict(id=np.array([0]), x=np.array([width / 2]), y=np.array([height / 2]), radius=np.array([1e-4]),
               mass=np.array([1.0]), inertia=np.array([1.0]), angle=np.zeros(1), vx=np.zeros(1), vy=np.zeros(1),
               omega=np.zeros(1), fx=np.zeros(1), fy=np.zeros(1), torque=np.zeros(1), blocked=np.zeros(1, bool))
    wall = lambda pos, fx=0.0, fy=0.0: dict(position=pos, velocity=0.0, fx=fx, fy=fy)  # noqa: E731
    walls = dict(bottom=wall(0.0, fy=-f_top), top=wall(height, fy=f_top), left=wall(0.0, fx=-f_side),
                 right=wall(width, fx=f_side))
    return Snapshot(iter=1, time=0.0, bodies=one, walls=walls,
                    contacts={k: np.zeros(0, dtype=object if k in ("kind", "wall") else float) for k in CONTACT_COLUMNS},
                    gravity=0.0)


def test_a_sample_reads_strains_principal_stresses_and_the_inertial_number_off_the_walls():
    p = params.validate(dict(scenario="biaxial"))
    ref = dict(width=0.05, height=0.04, time=0.0)
    # squeezed 10 % along y, widened 2 % along x; sigma_1 = 3e5 N/m on the top, sigma_3 = 1e5 on the sides
    w, h = 0.05 * 1.02, 0.04 * 0.9
    m = biaxial.shear_sample(FakeRun(p, ref), box(w, h, 3e5 * w, 1e5 * h))
    assert m["axial_strain"] == pytest.approx(0.1) and m["lateral_strain"] == pytest.approx(-0.02)
    assert m["volumetric_strain"] == pytest.approx(1 - 1.02 * 0.9)
    assert (m["sigma_1"], m["sigma_3"]) == pytest.approx((3e5, 1e5))
    assert m["stress_ratio"] == pytest.approx(0.5)  # sin(phi) = (3 - 1)/(3 + 1)
    d = 0.5 * (p["d_min"] + p["d_max"])
    assert m["inertial_number"] == pytest.approx(p["strain_rate"] * d * math.sqrt(p["areal_density"] / 2e5))


# ------------------------------------------------------------------ the strength, from a synthetic history


def synthetic_shear(peak=0.45, cs=0.30, at=0.05, psi_deg=10.0, end=0.3, n=301, noise=0.0):
    """A stress ratio rising to `peak` at axial strain `at` and relaxing to `cs`; a sample dilating
    at the dilatancy angle `psi_deg` around the peak."""
    ea = np.linspace(0.0, end, n)
    ratio = np.where(ea < at, peak * ea / at, cs + (peak - cs) * np.exp(-(ea - at) / 0.02))
    ratio = ratio + noise * np.random.default_rng(1).standard_normal(n)
    el = -0.5 * ea  # widening: gamma = eps_a - eps_l = 1.5 eps_a
    gamma = ea - el
    ev = -math.sin(math.radians(psi_deg)) * gamma  # dilating: eps_v falls as gamma grows
    s3 = np.full(n, 1e5)
    s1 = s3 * (1 + ratio) / (1 - ratio)
    return pd.DataFrame(dict(axial_strain=ea, lateral_strain=el, volumetric_strain=ev, sigma_1=s1, sigma_3=s3,
                             stress_ratio=ratio, volume_fraction=0.8 - 0.1 * ev, coordination_number=3.0,
                             inertial_number=1e-4))


def test_the_strength_of_a_known_history_is_recovered():
    h = synthetic_shear()
    got = pb.strength(pb.shear_rows(pd.concat([pd.DataFrame(dict(axial_strain=[np.nan] * 3)), h])))
    assert got["n_shear_samples"] == len(h)
    # the peak, smoothed over PEAK_WINDOW: a little below the sharp 0.45, at the right strain
    assert 0.40 < got["sin_phi_peak"] <= 0.45 and got["axial_strain_peak"] == pytest.approx(0.05, abs=0.01)
    assert got["sin_phi_cs"] == pytest.approx(0.30, abs=1e-4)  # relaxed long before the window
    assert got["phi_cs_deg"] == pytest.approx(math.degrees(math.asin(got["sin_phi_cs"])))
    assert got["cs_window"] == pytest.approx([0.2, 0.3])
    assert got["dilatancy_angle_peak_deg"] == pytest.approx(10.0, abs=1e-6)
    assert got["volume_fraction_cs"] == pytest.approx(float(h.loc[h["axial_strain"] >= 0.2, "volume_fraction"].mean()))
    # noise of 0.03 per sample barely moves the critical state's mean
    noisy = pb.strength(synthetic_shear(noise=0.03))
    assert noisy["sin_phi_cs"] == pytest.approx(0.30, abs=0.01) and noisy["sin_phi_cs_std"] == pytest.approx(0.03, rel=0.2)


def test_no_shear_gives_nan_not_an_error():
    got = pb.strength(pb.shear_rows(pd.DataFrame(dict(time=[0.0, 1.0]))))
    assert got["n_shear_samples"] == 0 and math.isnan(got["sin_phi_cs"])


# ------------------------------------------------------------------ the phases, on the stand-in


def test_a_standin_biaxial_runs_and_resumes_mid_shear_to_the_straight_run(tmp_path, monkeypatch):
    from test_phases import crash_then_resume, same_exports
    s = straight(tmp_path / "straight", scenario="biaxial", n=biaxial.SMALLEST.n)
    assert s["converged"] and set(s["phases"]) == {"deposition", "deposition_equilibrium", "consolidation", "shear"}
    h = pd.read_csv(tmp_path / "straight" / "history.csv")
    shear = h[h["phase"] == "shear"]
    assert shear["axial_strain"].iloc[-1] >= 0.3 and h.loc[h["phase"] != "shear", "axial_strain"].isna().all()
    crash_at = int((h["phase"] != "shear").sum()) + 20
    state = crash_then_resume(tmp_path / "crashed", monkeypatch, crash_at, scenario="biaxial", n=biaxial.SMALLEST.n)
    assert state["phase"] == "shear" and state["entered"]
    assert same_exports(tmp_path / "straight", tmp_path / "crashed", EXPORTS) == []
    # the sample is the packing study's own deposited state, so its strength and the study's K belong together
    straight(tmp_path / "packing", n=biaxial.SMALLEST.n)
    files = ("deposited/particles.csv", "deposited/contacts.csv", "deposited/walls.csv")
    assert same_exports(tmp_path / "packing", tmp_path / "straight", files) == []


# ------------------------------------------------------------------ small native runs


@pytest.fixture(scope="module")
def native_shear(tmp_path_factory):
    """150 disks, b = 0: frictionless and with mu = 0.5, sheared to 30 %; the frictionless one also
    killed mid-shear (a checkpoint after every sample) and resumed."""
    d = tmp_path_factory.mktemp("biaxial")
    out = {k: str(d / k) for k in ("mu0", "mu0.5", "killed")}
    kw = dict(scenario="biaxial", b=0.0)
    procs = dict(mu0=runs.start(out["mu0"], mu=0.0, **kw), killed=runs.start(
        out["killed"], env=dict(ROLLPACK_KILL_AT="phase:shear"), mu=0.0, checkpoint_interval=1e-9, **kw))
    assert runs.wait_all(procs) == dict(mu0=0, killed=-9)
    procs = {"killed": runs.start(out["killed"], mu=0.0, **kw), "mu0.5": runs.start(out["mu0.5"], mu=0.5, **kw)}
    assert runs.wait_all(procs) == {"killed": 0, "mu0.5": 0}
    for k in out:
        r = runs.subprocess.run([runs.PY, "-m", "postproc", "analyze", out[k], "--no-deposited"], cwd=runs.ROOT,
                                capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    return out


def test_frictionless_disks_are_weak_and_friction_makes_them_stronger(native_shear):
    a0, a5 = (runs.summary(native_shear[k]) | pd.read_json(os.path.join(native_shear[k], "analysis.json"),
                                                           typ="series").to_dict() for k in ("mu0", "mu0.5"))
    # frictionless disks: sin(phi) about 0.1 (no friction, no rolling resistance: only geometry resists)
    assert 0.0 < a0["sin_phi_cs"] < 0.2
    assert a5["sin_phi_cs"] > a0["sin_phi_cs"] + 0.1
    for a in (a0, a5):
        assert a["converged"] and a["inertial_number_max"] <= 1e-3
        # the side walls held sigma_confining (the servo lags by about 1 %, force chains make it jump)
        assert a["sigma_3_mean"] == pytest.approx(1e5, rel=0.05)


def test_the_shear_curves_are_written_with_units(native_shear):
    t = pd.read_csv(os.path.join(native_shear["mu0.5"], "shear.csv"))
    assert {"axial_strain", "volumetric_strain", "sigma_1_N_per_m", "sigma_3_N_per_m", "stress_ratio",
            "volume_fraction", "coordination_number"} <= set(t.columns)
    assert t["axial_strain"].iloc[-1] >= 0.3 and os.path.getsize(os.path.join(native_shear["mu0.5"], "figures",
                                                                                "shear.png")) > 0


def test_native_shear_killed_mid_phase_resumes_byte_for_byte(native_shear):
    from test_phases import same_exports
    assert same_exports(native_shear["mu0"], native_shear["killed"], EXPORTS) == []


# ------------------------------------------------------------------ a sweep of them, and Jaky's rule


def biaxial_run(path, b, mu, seed, sin_cs, K=None):
    """A synthetic run folder of a biaxial test whose shear relaxes to sin(phi) = `sin_cs`."""
    import json
    import synthetic
    synthetic.write_run(path, b=b, mu=mu, seed=seed, nx=10, ny=10, **({} if K is None else dict(K=K)))
    s = json.loads((path / "summary.json").read_text())
    s.update(scenario="biaxial", method="deposition", state="final")
    (path / "summary.json").write_text(json.dumps(s))
    h = synthetic_shear(peak=sin_cs + 0.1, cs=sin_cs)
    before = pd.read_csv(path / "history.csv")  # the preparation's samples, then the shear's
    h = h.assign(step=before["step"].max() + 1 + np.arange(len(h)), time=before["time"].max() + 1e-3 * (1 + np.arange(len(h))),
                 phase="shear", sigma_v=h["sigma_1"], sigma_h=h["sigma_3"], kinetic_energy=0.0, unbalanced_force=0.0,
                 top_y=before["top_y"].iloc[-1])
    pd.concat([before, h], ignore_index=True).to_csv(path / "history.csv", index=False)


def test_a_biaxial_sweep_reports_strength_against_b_and_jaky_against_the_packing_k(tmp_path):
    from postproc.__main__ import main as postproc_main
    sweep, ref = tmp_path / "biaxial", tmp_path / "packing"
    for b in (0.0, 0.05, 0.1):
        for seed in (1, 2):
            biaxial_run(sweep / f"b={b}_s={seed}", b, 0.36, seed, sin_cs=0.30 + b + 0.001 * seed)
            synthetic.write_run(ref / f"b={b}_s={seed}", b=b, mu=0.36, seed=seed, nx=10, ny=10,
                                K=0.75 - b + 0.002 * seed)
    assert postproc_main(["aggregate", str(sweep), "--no-run-figures", "--reference", str(ref)]) == 0
    g = pd.read_csv(sweep / "summary_grouped.csv").sort_values("b")
    np.testing.assert_allclose(g["sin_phi_cs_mean"], [0.3015, 0.3515, 0.4015], atol=1e-4)
    j = pd.read_csv(sweep / "jaky.csv").sort_values("b")
    # K - (1 - sin phi_cs) = (0.753 - b) - (1 - 0.3015 - b) = 0.0545 at every b
    np.testing.assert_allclose(j["K_minus_K0_cs"], 0.0545, atol=2e-4)
    md = (sweep / "comparison.md").read_text()
    assert "| sin φ at critical state grows with b | yes |" in md and "Jaky" in md
    # sin_cs = 0.30 + b (+ the seeds' 0.0015): it grows by +1.00 per unit b between consecutive b
    assert "| 0.36 | +1.00 (0→0.05), +1.00 (0.05→0.1) |" in md and "Estrada" in md
    assert (sweep / "figures" / "jaky.png").stat().st_size > 0


def test_jaky_takes_the_full_size_k_too_and_only_for_biaxial_sweeps(tmp_path):
    """--full-size: a packing sweep of one seed a point, its K beside the same K0 (no z without a
    scatter); a packing sweep refuses the option, naming it."""
    from postproc.__main__ import main as postproc_main
    sweep, ref, full = tmp_path / "biaxial", tmp_path / "packing", tmp_path / "paper"
    for b in (0.0, 0.05):
        for seed in (1, 2):
            biaxial_run(sweep / f"b={b}_s={seed}", b, 0.36, seed, sin_cs=0.30 + b)
            synthetic.write_run(ref / f"b={b}_s={seed}", b=b, mu=0.36, seed=seed, nx=10, ny=10, K=0.75 - b)
        synthetic.write_run(full / f"b={b}", b=b, mu=0.36, seed=1, nx=10, ny=10, K=0.72 - b)
    assert postproc_main(["aggregate", str(sweep), "--no-run-figures", "--reference", str(ref),
                          "--full-size", str(full)]) == 0
    j = pd.read_csv(sweep / "jaky_full_size.csv").sort_values("b")
    # (0.72 - b) - (1 - (0.30 + b)) = 0.02 at every b, and no standard error from one seed
    np.testing.assert_allclose(j["K_minus_K0_cs"], 0.02, atol=2e-4)
    assert j["z_cs"].isna().all() and (j["K_runs"] == 1).all()
    md = (sweep / "comparison.md").read_text()
    assert "## K at full size against Jaky's K₀ (paper)" in md
    assert postproc_main(["aggregate", str(ref), "--no-run-figures", "--full-size", str(full)]) == 2
