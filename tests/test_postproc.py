"""Tests of postproc/ on synthetic data whose answers are known."""

import json
import math
import re
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial import cKDTree

import synthetic
from postproc import (PostprocError, aggregate, analyze, comparison, io, measures, packing, packing_sweep, paper,
                      stats)
from postproc import runs as run_table
from postproc.__main__ import main

ROOT = Path(__file__).resolve().parent.parent

SMALL = {"nx": 10, "ny": 10}  # keeps each synthetic run at 100 particles


# --------------------------------------------------------------------------
# normal-force anisotropy A
# --------------------------------------------------------------------------

@pytest.mark.parametrize("A", [0.0, 0.15, 0.4, -0.25])
@pytest.mark.parametrize("seed", [1, 2])
def test_fit_recovers_force_anisotropy(A, seed):
    rng = np.random.default_rng(seed)
    theta, fn = synthetic.cos2_forces(20000, A, rng, mean=37.0)
    binned = measures.fn_angular(theta, fn)
    assert len(binned["theta_deg"]) == 60
    assert np.allclose(np.diff(binned["theta_deg"]), 3.0)
    fit = measures.fit_cos2(binned["theta_deg"], binned["fn_ratio"])
    assert 0 < fit["A_stderr"] < 0.03
    assert abs(fit["A"] - A) < 3 * fit["A_stderr"]


def test_fit_exact_without_noise():
    theta = np.arange(1.5, 180, 3.0)
    fit = measures.fit_cos2(theta, 1 - 0.3 * np.cos(np.radians(2 * theta)))
    assert fit["A"] == pytest.approx(0.3, abs=1e-12)
    assert fit["A_stderr"] == pytest.approx(0.0, abs=1e-12)
    assert fit["A_r2"] == pytest.approx(1.0)


def test_fit_skips_empty_bins_and_degenerates_to_nan():
    theta = np.arange(1.5, 180, 3.0)
    y = 1 - 0.2 * np.cos(np.radians(2 * theta))
    y[::3] = np.nan
    assert measures.fit_cos2(theta, y)["A"] == pytest.approx(0.2)
    assert math.isnan(measures.fit_cos2(theta, np.full_like(theta, np.nan))["A"])
    empty = measures.fn_angular([], [])
    assert np.isnan(empty["fn_ratio"]).all()


# --------------------------------------------------------------------------
# packing: volume fraction and coordination
# --------------------------------------------------------------------------

def test_periodic_hexagonal_lattice():
    particles, contacts, width, height = synthetic.periodic_hex_network(12, 10, 2e-3)
    nu = measures.volume_fraction(particles["radius"], width, height)
    assert nu == pytest.approx(math.pi / (2 * math.sqrt(3)), rel=1e-12)
    c = measures.coordination(particles["id"], contacts["id1"], contacts["id2"])
    assert c["coordination_number"] == pytest.approx(6.0)
    assert c["coordination_number_all"] == pytest.approx(6.0)
    assert c["rattler_fraction"] == 0.0
    # Three directions 60 deg apart: the fabric tensor is isotropic.
    a_c, _ = measures.fabric_anisotropy(contacts["angle_deg"])
    assert a_c == pytest.approx(0.0, abs=1e-12)


def test_finite_hexagonal_patch_interior_has_six_contacts():
    r = 1e-3
    xy = synthetic.finite_hex_positions(9, 8, r)
    pairs = np.array(sorted(cKDTree(xy).query_pairs(2 * r * (1 + 1e-9))))
    degree = np.bincount(pairs.ravel(), minlength=len(xy))
    interior = ((xy[:, 0] > 2.5 * r) & (xy[:, 0] < xy[:, 0].max() - 1.5 * r)
                & (xy[:, 1] > 2 * r) & (xy[:, 1] < xy[:, 1].max() - r))
    assert interior.sum() > 20
    assert (degree[interior] == 6).all()
    # Boundary particles have fewer contacts, none fewer than 2: no rattler.
    c = measures.coordination(np.arange(len(xy)), pairs[:, 0], pairs[:, 1])
    assert c["rattler_fraction"] == 0.0
    assert 4.5 < c["coordination_number"] < 6.0


def test_rattlers_removed_iteratively():
    ids, id1, id2, expected = synthetic.network_with_rattlers()
    c = measures.coordination(ids, id1, id2)
    for key in ("coordination_number", "coordination_number_all", "rattler_fraction"):
        assert c[key] == pytest.approx(expected[key]), key
    assert c["n_rattlers"] == expected["n_rattlers"]


def test_rattler_edge_cases():
    # A ring keeps everyone (degree 2); a single pair is two rattlers.
    ring = np.arange(5)
    c = measures.coordination(ring, ring, np.roll(ring, 1))
    assert c["coordination_number"] == 2.0 and c["rattler_fraction"] == 0.0
    c = measures.coordination([7, 9], [7], [9])
    assert math.isnan(c["coordination_number"])
    assert c["coordination_number_all"] == 1.0 and c["rattler_fraction"] == 1.0
    c = measures.coordination([1, 2, 3], [], [])
    assert c["rattler_fraction"] == 1.0


def test_volume_fraction_single_disk():
    assert measures.volume_fraction([0.5], 2.0, 1.0) == pytest.approx(math.pi / 8)


# --------------------------------------------------------------------------
# fabric
# --------------------------------------------------------------------------

def test_isotropic_fabric():
    assert measures.fabric_anisotropy(np.linspace(0, 180, 720, endpoint=False))[0] \
        == pytest.approx(0.0, abs=1e-12)
    rng = np.random.default_rng(3)
    a_c, _ = measures.fabric_anisotropy(rng.uniform(0, 180, 40000))
    assert a_c < 0.03
    hist = measures.angular_histogram(rng.uniform(0, 180, 40000))
    assert np.allclose(hist["relative_density"], 1.0, atol=0.15)
    assert hist["relative_density"].mean() == pytest.approx(1.0)


@pytest.mark.parametrize("a_c,theta_c", [(0.4, 30.0), (0.25, 90.0), (0.6, 170.0)])
def test_anisotropic_fabric(a_c, theta_c):
    rng = np.random.default_rng(4)
    angles = synthetic.anisotropic_angles(60000, a_c, theta_c, rng)
    got, direction = measures.fabric_anisotropy(angles)
    assert got == pytest.approx(a_c, abs=0.03)
    # distance on the 180-deg circle
    assert abs((direction - theta_c + 90) % 180 - 90) < 3.0
    assert 0 <= direction < 180


def test_fabric_limits():
    a_c, direction = measures.fabric_anisotropy(np.full(10, 90.0))
    assert a_c == pytest.approx(2.0) and direction == pytest.approx(90.0)
    assert math.isnan(measures.fabric_anisotropy([])[0])


# --------------------------------------------------------------------------
# stresses, K and P(fn)
# --------------------------------------------------------------------------

def _walls(top=100.0, left=-30.0, right=34.0):
    rows = [("bottom", 0.0, 0.0, -120.0), ("left", -0.1, left, 0.0),
            ("right", 0.1, right, 0.0)]
    if top is not None:
        rows.append(("top", 0.5, 0.0, top))
    return pd.DataFrame(rows, columns=["name", "position", "fx", "fy"])


def test_k_from_wall_forces():
    s = measures.wall_stresses(_walls(), width=0.2, height=0.5)
    assert s["sigma_v"] == pytest.approx(100.0 / 0.2)
    assert s["sigma_h"] == pytest.approx(32.0 / 0.5)
    assert s["K"] == pytest.approx(64.0 / 500.0)


def test_k_without_top_force_is_nan():
    for walls in (_walls(top=0.0), _walls(top=None)):
        s = measures.wall_stresses(walls, width=0.2, height=0.5)
        assert s["sigma_v"] == 0.0 and math.isnan(s["K"])


def test_k_theory():
    assert measures.k_isotropic_theory(0.0) == 1.0
    assert measures.k_isotropic_theory(0.4) == pytest.approx(0.8 / 1.2)
    assert np.all(np.diff(measures.k_isotropic_theory(np.linspace(0, 1, 5))) < 0)


def test_pfn_density_and_weak_fraction():
    rng = np.random.default_rng(5)
    fn = rng.exponential(3.0, 5000)
    p = measures.pfn(fn)
    assert np.sum(p["density"]) * p["bin_width"] == pytest.approx(1.0)
    assert p["bin_centres"][0] == pytest.approx(p["bin_width"] / 2)
    assert p["bin_centres"][-1] + p["bin_width"] / 2 > fn.max() / fn.mean()
    # exponential: P(f < 0.2) = 1 - exp(-0.2)
    assert measures.weak_contact_fraction(fn) == pytest.approx(1 - math.exp(-0.2), abs=0.02)
    assert measures.weak_contact_fraction([1.0, 1.0, 0.1, 2.9]) == 0.25
    assert math.isnan(measures.weak_contact_fraction([]))


# --------------------------------------------------------------------------
# analyze
# --------------------------------------------------------------------------

def test_analyze_run_folder(tmp_path):
    run = tmp_path / "run"
    exp = synthetic.write_run(run, b=0.05, mu=0.36, seed=2, deposited=True, **SMALL)
    result = analyze.analyze_run(run)
    raw = (run / "analysis.json").read_text()
    data = json.loads(raw, parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    for key in packing.ANALYSIS_KEYS + packing.BINNED_KEYS:
        assert key in data, key
    assert data["volume_fraction"] == pytest.approx(exp["nu"])
    assert data["K"] == pytest.approx(exp["K"])
    assert data["sigma_v"] == pytest.approx(exp["sigma_v"])
    assert data["n_particles"] == exp["n_particles"] == 100
    assert data["b"] == 0.05 and data["mu"] == 0.36 and data["converged"] is True
    assert len(data["fn_angular"]["theta_deg"]) == 60
    assert data["n_contacts"] == len(pd.read_csv(run / "contacts.csv").query("kind == 'particle'"))
    for name in packing.RUN_FIGURES:
        assert (run / "figures" / f"{name}.png").stat().st_size > 1000, name
    # deposited state: no top-wall force -> K is NaN (null in the file)
    dep = json.loads((run / "deposited" / "analysis.json").read_text())
    assert dep["K"] is None and dep["sigma_v"] == 0.0
    assert math.isnan(result["deposited"]["K"])
    assert (run / "deposited" / "figures" / "history.png").exists()
    assert not [p for p in run.rglob("*.tmp")]


def test_angle_computed_from_normals(tmp_path):
    kw = dict(b=0.15, mu=0.7, seed=3, **SMALL)
    synthetic.write_run(tmp_path / "with", **kw)
    synthetic.write_run(tmp_path / "without", angle_column=False, **kw)
    assert "angle_deg" not in pd.read_csv(tmp_path / "without" / "contacts.csv").columns
    a = analyze.analyze_run(tmp_path / "with", figures=False)
    b = analyze.analyze_run(tmp_path / "without", figures=False)
    for key in ("A", "fabric_anisotropy", "fabric_direction_deg"):
        assert b[key] == pytest.approx(a[key], abs=1e-9)


def test_cli_help_and_analyze(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, "-m", "postproc", "--help"], cwd=ROOT,
                         capture_output=True, text=True, env=env)
    assert out.returncode == 0 and "aggregate" in out.stdout
    synthetic.write_run(tmp_path / "r", **SMALL)
    out = subprocess.run([sys.executable, "-m", "postproc", "analyze", str(tmp_path / "r"),
                          "--no-figures"], cwd=ROOT, capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "r" / "analysis.json").exists()
    assert not (tmp_path / "r" / "figures").exists()
    out = subprocess.run([sys.executable, "-m", "postproc", "analyze", str(tmp_path / "nope")],
                         cwd=ROOT, capture_output=True, text=True, env=env)
    assert out.returncode == 2
    assert out.stderr.startswith("postproc: error:") and "nope" in out.stderr


# --------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------

def _error(run) -> str:
    with pytest.raises(PostprocError) as info:
        analyze.analyze_run(run, figures=False)
    return str(info.value)


def test_missing_file_named(tmp_path):
    synthetic.write_run(tmp_path, **SMALL)
    (tmp_path / "contacts.csv").unlink()
    msg = _error(tmp_path)
    assert "contacts.csv" in msg and "not found" in msg


def test_missing_column_named(tmp_path):
    synthetic.write_run(tmp_path, **SMALL)
    c = pd.read_csv(tmp_path / "contacts.csv").drop(columns=["fn"])
    c.to_csv(tmp_path / "contacts.csv", index=False)
    msg = _error(tmp_path)
    assert "contacts.csv" in msg and "fn" in msg


def test_missing_angle_and_normal_named(tmp_path):
    synthetic.write_run(tmp_path, **SMALL)
    c = pd.read_csv(tmp_path / "contacts.csv").drop(columns=["angle_deg", "nx"])
    c.to_csv(tmp_path / "contacts.csv", index=False)
    assert "angle_deg" in _error(tmp_path)


@pytest.mark.parametrize("mutate,words", [
    (lambda d: (d / "particles.csv").write_text("id,x,y,radius\n1,0,0,abc\n"),
     ["particles.csv", "radius", "abc"]),
    (lambda d: (d / "walls.csv").write_text(""), ["walls.csv", "empty"]),
    (lambda d: (d / "summary.json").write_text("{not json"), ["summary.json", "JSON"]),
    (lambda d: (d / "summary.json").write_text('{"width": 1}'), ["summary.json", "height"]),
    (lambda d: (d / "history.csv").write_text("time,phase\n0,x\n"),
     ["history.csv", "volume_fraction"]),
])
def test_bad_files_named(tmp_path, mutate, words):
    synthetic.write_run(tmp_path, **SMALL)
    mutate(tmp_path)
    msg = _error(tmp_path)
    for w in words:
        assert w in msg, (w, msg)


def test_unknown_particle_in_contacts(tmp_path):
    synthetic.write_run(tmp_path, **SMALL)
    p = pd.read_csv(tmp_path / "particles.csv")
    p.iloc[1:].to_csv(tmp_path / "particles.csv", index=False)
    c = pd.read_csv(tmp_path / "contacts.csv")
    if not ((c["kind"] == "particle") & c[["id1", "id2"]].isin([p["id"].iloc[0]]).any(axis=1)).any():
        pytest.skip("first particle has no contact in this synthetic run")
    assert "particles.csv" in _error(tmp_path)


def test_cli_error_exit_code(tmp_path, capsys):
    synthetic.write_run(tmp_path, **SMALL)
    (tmp_path / "walls.csv").unlink()
    assert main(["analyze", str(tmp_path), "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("postproc: error:") and "walls.csv" in err


# --------------------------------------------------------------------------
# aggregate
# --------------------------------------------------------------------------

def _sweep_outputs_exist(sweep):
    assert (sweep / "summary.csv").exists() and (sweep / "comparison.md").exists()
    for name in packing_sweep.SWEEP_FIGURES:
        for fmt in ("png", "pdf"):
            assert (sweep / "figures" / f"{name}.{fmt}").stat().st_size > 500, (name, fmt)


def test_aggregate_sweep(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    runs = synthetic.write_sweep(sweep, bs=(0.0, 0.05, 0.15), mus=(0.08, 0.36, 0.70),
                                 extra_seeds={(0.36, 0.05): (1,), (0.08, 0.15): (1,)},
                                 **SMALL)
    synthetic.write_run(sweep / "mu0.36/b0.15/seed0/deposited", b=0.15, mu=0.36,
                        top_force=False, **SMALL)
    assert main(["aggregate", str(sweep), "--no-run-figures"]) == 0
    _sweep_outputs_exist(sweep)
    table = pd.read_csv(sweep / "summary.csv")
    assert len(table) == len(runs) == 11
    assert sorted(table["run"]) == sorted(runs)
    for col in ("run", "b", "mu", "seed", "n", "volume_fraction", "coordination_number",
                "coordination_number_all", "rattler_fraction", "K", "A", "A_stderr",
                "fabric_anisotropy", "fabric_direction_deg", "weak_contact_fraction",
                "converged"):
        assert col in table.columns, col
    row = table.set_index("run").loc["mu0.36/b0.15/seed0"]
    assert row["K"] == pytest.approx(runs["mu0.36/b0.15/seed0"]["K"])
    assert math.isfinite(row["deposited_volume_fraction"])
    grouped = pd.read_csv(sweep / "summary_grouped.csv")
    assert len(grouped) == 9 and grouped["n_runs"].max() == 2
    md = (sweep / "comparison.md").read_text()
    for text in ("0.83", "3.9", "1.391", "0.997", "0.989", "ν falls as b grows"):
        assert text in md
    # built into the synthetic model: ν falls with b, by 0.0054 at μ = 0.08 and 0.024, 0.047 at μ = 0.36, 0.70
    # against a seed scatter of 0.002; over three b the fall at μ = 0.08 is within two standard errors
    # of zero, and a flat line is not called a fall
    assert re.search(r"\| ν falls as b grows \| not resolved at μ = 0\.08 \(slope within 2 se of 0\) \| "
                     r"slope d/db per μ \(± se\): μ=0\.08: -[^,]*, μ=0\.36: -[^,]*, μ=0\.7: -", md), md

    # second pass reuses analysis.json; touching an input forces a recompute
    target = sweep / "mu0.08/b0/seed0"
    before = {p: (p / "analysis.json").stat().st_mtime_ns for p in (target, sweep / "mu0.7/b0/seed0")}
    os.utime(target / "walls.csv", ns=(before[target] + 10**9,) * 2)
    assert main(["aggregate", str(sweep), "--no-run-figures"]) == 0
    assert (target / "analysis.json").stat().st_mtime_ns != before[target]
    other = sweep / "mu0.7/b0/seed0"
    assert (other / "analysis.json").stat().st_mtime_ns == before[other]
    assert not [p for p in sweep.rglob("*.tmp")]


@pytest.mark.parametrize("layout", ["one_run", "one_point_two_seeds", "one_mu"])
def test_aggregate_degenerate(tmp_path, layout):
    sweep = tmp_path / "s"
    if layout == "one_run":
        synthetic.write_run(sweep, b=0.05, mu=0.36, **SMALL)  # sweep dir is the run
        analyze.analyze_run(sweep)
        n = 1
    elif layout == "one_point_two_seeds":
        n = len(synthetic.write_sweep(sweep, bs=(0.1,), mus=(0.08,), seeds=(0, 1), **SMALL))
    else:
        n = len(synthetic.write_sweep(sweep, bs=(0.0, 0.1), mus=(0.5,), **SMALL))
    res = aggregate.aggregate(sweep, run_figures=False)
    assert res["n_runs"] == n
    _sweep_outputs_exist(sweep)
    assert len(pd.read_csv(sweep / "summary.csv")) == n
    assert "n/a" in (sweep / "comparison.md").read_text()
    if layout == "one_run":  # run and sweep figures share figures/ without clash
        for name in packing.RUN_FIGURES:
            assert (sweep / "figures" / f"{name}.png").exists()


def test_aggregate_with_run_figures(tmp_path):
    synthetic.write_sweep(tmp_path, bs=(0.0,), mus=(0.36,), **SMALL)
    aggregate.aggregate(tmp_path)
    for name in packing.RUN_FIGURES:
        assert (tmp_path / "mu0.36/b0/seed0/figures" / f"{name}.png").exists()


def test_aggregate_skips_bad_run(tmp_path, capsys):
    synthetic.write_sweep(tmp_path, bs=(0.0, 0.1), mus=(0.36,), **SMALL)
    (tmp_path / "mu0.36/b0.1/seed0/walls.csv").unlink()
    res = aggregate.aggregate(tmp_path, run_figures=False)
    assert res["n_runs"] == 1 and res["n_skipped"] == 1
    table = pd.read_csv(tmp_path / "summary.csv", keep_default_na=False)
    assert len(table) == 2
    assert "walls.csv" in table.set_index("run").loc["mu0.36/b0.1/seed0", "error"]
    assert "walls.csv" in capsys.readouterr().err
    assert "Skipped runs" in (tmp_path / "comparison.md").read_text()
    with pytest.raises(PostprocError, match="walls.csv"):
        aggregate.aggregate(tmp_path, run_figures=False, strict=True)


def test_aggregate_without_runs(tmp_path):
    with pytest.raises(PostprocError, match="no run folder"):
        aggregate.aggregate(tmp_path)
    assert main(["aggregate", str(tmp_path / "missing")]) == 2


def test_find_runs_ignores_deposited_and_figures(tmp_path):
    synthetic.write_run(tmp_path / "a", deposited=True, **SMALL)
    synthetic.write_run(tmp_path / "figures" / "x", **SMALL)
    assert [p.name for p in run_table.find_runs(tmp_path)] == ["a"]


def test_fabric_pair_choice_falls_back_to_nearest():
    runs = pd.DataFrame({"mu": [0.1, 0.1, 0.4, 0.4], "b": [0.0, 0.2, 0.0, 0.1]})
    assert packing_sweep.choose_fabric_pairs(runs) == [(0.1, 0.0), (0.4, 0.0), (0.4, 0.1)]
    assert packing_sweep.reference_mu(runs) == 0.4


def test_trend_checks():
    b = [0.0, 0.05, 0.1, 0.15, 0.2]
    groups = pd.DataFrame({"mu": [0.08] * 5 + [0.36] * 5, "b": b * 2,
                           "volume_fraction_mean": [0.83, 0.8295, 0.829, 0.8285, 0.828, 0.83, 0.82, 0.81, 0.80, 0.79],
                           # not monotonic at μ = 0.36, yet a clear fall
                           "coordination_number_mean": [3.9, 3.85, 3.8, 3.75, 3.7, 3.9, 3.6, 3.65, 3.4, 3.45],
                           "K_mean": [0.8] * 5 + [0.70, 0.72, 0.74, 0.76, 0.78],
                           "A_mean": [0.1, 0.15, 0.2, 0.25, 0.3] * 2,
                           # up and down again: no trend either way
                           "fabric_anisotropy_mean": [0.1, 0.12, 0.1, 0.12, 0.1] * 2})
    result = {c: r for c, r, _ in paper.trends(groups, pd.DataFrame(
        {"mu": [], "volume_fraction": [], "coordination_number": []}))}
    assert result["ν falls as b grows"] == "yes"
    assert result["Z falls as b grows"] == "yes"  # slope of a fit, not monotonicity
    assert result["K falls as b grows"] == "no"  # it rises at μ = 0.36
    assert result["A grows with b"] == "yes"
    assert result["effect of b small at μ=0.08, larger at higher μ"] == "yes"
    assert result["ν against Z collapses onto one curve"].startswith("n/a")
    # a flat line is neither a rise nor a fall
    verdict, detail = stats.trend(groups, "fabric_anisotropy", +1)
    assert verdict == "not resolved at μ = 0.08, 0.36 (slope within 2 se of 0)", detail
    assert stats.trend(groups[groups["mu"] == 0.08], "K", -1)[0].startswith("not resolved at μ = 0.08")


def test_k_a_fit_recovers_line():
    A = np.linspace(0.05, 0.4, 8)
    runs = pd.DataFrame({"A": A, "K": 0.997 - 1.391 * A})
    alpha, beta, r2, _ = paper.k_a_fit(runs)
    assert (alpha, beta, r2) == pytest.approx((1.391, 0.997, 1.0))


def test_k_a_fit_errors_predict_the_spread_of_the_fit_over_noisy_samples():
    """Refit 2,000 noisy samples of the paper's line: the scatter of α and β over them is what
    one sample's standard errors say it is."""
    rng = np.random.default_rng(11)
    A = np.linspace(0.1, 0.4, 7)
    fits, errs = [], []
    for _ in range(2000):
        runs = pd.DataFrame({"A": A, "K": 0.997 - 1.391 * A + rng.normal(0, 0.01, A.size)})
        fits.append(paper.k_a_fit(runs)[:2])
        errs.append(paper.k_a_fit_errors(runs))
    fits, errs = np.array(fits), np.array(errs)
    assert np.std(fits[:, 0]) == pytest.approx(np.sqrt(np.mean(errs[:, 0] ** 2)), rel=0.08)
    assert np.std(fits[:, 1]) == pytest.approx(np.sqrt(np.mean(errs[:, 1] ** 2)), rel=0.08)
    assert paper.k_a_fit_errors(pd.DataFrame({"A": [0.1, 0.2], "K": [0.8, 0.7]})) is None


def test_atomic_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "x.json"
    io.write_json(target, {"a": float("nan"), "b": np.float64(2.0), "c": np.arange(2)})
    assert json.loads(target.read_text()) == {"a": None, "b": 2.0, "c": [0, 1]}

    def boom(fh):
        fh.write("partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        io.atomic_write(target, boom)
    assert json.loads(target.read_text())["b"] == 2.0
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_compare_engines_reports_differences_in_standard_errors(tmp_path):
    from postproc.compare_engines import compare
    Ks = [0.50, 0.52, 0.55, 0.53]
    for seed, K in enumerate(Ks):
        synthetic.write_run(tmp_path / f"yade-{seed}", b=0.05, mu=0.36, seed=seed, K=K, engine="yade")
        synthetic.write_run(tmp_path / f"native-{seed}", b=0.05, mu=0.36, seed=seed, K=K + 0.1, engine="native")
    rows, table = compare(tmp_path)
    k = next(r for r in rows if r["measure"] == "K")
    se = np.std(Ks, ddof=1) / np.sqrt(len(Ks))
    assert {k["a"], k["b_engine"]} == {"native (quaternion)", "yade"}
    assert k["a_n"] == k["b_n"] == 4
    sign = 1 if k["a"].startswith("native") else -1
    assert k["difference"] == pytest.approx(sign * 0.1, rel=1e-9)
    assert k["z"] == pytest.approx(sign * 0.1 / (np.sqrt(2) * se), rel=1e-9)
    assert "| K |" in table


def test_publish_keeps_only_small_files_and_redraws_the_same_tables(tmp_path, capsys):
    sweep, docs = tmp_path / "runs", tmp_path / "docs"
    runs = synthetic.write_sweep(sweep, bs=(0.0, 0.15), mus=(0.08, 0.36), **SMALL)
    synthetic.write_run(sweep / "mu0.36/b0.15/seed0/deposited", b=0.15, mu=0.36,
                        top_force=False, **SMALL)
    (sweep / "unfinished").mkdir()  # a row still running: a checkpoint and no summary.json
    (sweep / "unfinished" / "checkpoint").write_text("x")
    assert main(["publish", str(sweep), str(docs)]) == 0
    files = sorted(p.relative_to(docs).as_posix() for p in docs.rglob("*") if p.is_file())
    per_run = [f for f in files if "/" in f and not f.startswith("figures/")]
    assert sorted({f.rsplit("/", 1)[1] for f in per_run}) == ["analysis.json", "summary.json"]
    assert len([f for f in per_run if f.endswith("/summary.json")]) == len(runs) + 1  # + deposited
    assert "mu0.36/b0.15/seed0/deposited/analysis.json" in files
    assert not any(f.startswith("unfinished") or f.endswith(".pdf") for f in files)
    for name in packing_sweep.SWEEP_FIGURES:
        assert f"figures/{name}.png" in files
    # aggregating the published analyses alone gives the sweep's own tables
    assert main(["aggregate", str(sweep), "--no-run-figures"]) == 0
    for table in ("summary.csv", "summary_grouped.csv"):
        pd.testing.assert_frame_equal(pd.read_csv(docs / table), pd.read_csv(sweep / table))
    assert (docs / "comparison.md").read_text() == (sweep / "comparison.md").read_text()
    # a published run is never deleted, and an outdated analysis is refused, not reused
    import shutil
    shutil.rmtree(sweep / "mu0.08/b0/seed0")
    assert main(["publish", str(sweep), str(docs)]) == 0
    assert "mu0.08/b0/seed0 is published but not in" in capsys.readouterr().err
    assert len(pd.read_csv(docs / "summary.csv")) == len(runs)
    a = json.loads((docs / "mu0.08/b0/seed0/analysis.json").read_text())
    a["postproc_version"] = -1
    (docs / "mu0.08/b0/seed0/analysis.json").write_text(json.dumps(a))
    with pytest.raises(PostprocError, match="exports are not here"):
        aggregate.aggregate(docs, run_figures=False, strict=True)


def test_size_study_groups_by_number_of_disks_and_counts_a_run_once(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for nx in (8, 10, 12):
        for seed in (0, 1):
            synthetic.write_run(a / f"n{nx}/s{seed}", b=0.05, mu=0.36, seed=seed, nx=nx, ny=nx)
    synthetic.write_run(a / "other", b=0.1, mu=0.36, nx=8, ny=8)  # another (b, mu): left out
    synthetic.write_run(b / "big", b=0.05, mu=0.36, seed=0, nx=14, ny=14)
    import shutil
    shutil.copytree(a / "n8/s0", b / "copy-of-n8-s0")  # the same run found twice
    assert main(["size", str(tmp_path / "out"), str(a), str(b)]) == 0
    table = pd.read_csv(tmp_path / "out" / "size.csv")
    assert list(table["n"]) == [64, 100, 144, 196]
    assert list(table["n_runs"]) == [2, 2, 2, 1]
    for nx, n in ((8, 64), (12, 144)):
        nus = [analyze.load_analysis(a / f"n{nx}/s{s}")["volume_fraction"] for s in (0, 1)]
        row = table.set_index("n").loc[n]
        assert row["volume_fraction_mean"] == pytest.approx(np.mean(nus))
        assert row["volume_fraction_std"] == pytest.approx(np.std(nus, ddof=1))
    assert (tmp_path / "out" / "figures" / "size.png").stat().st_size > 0
    md = (tmp_path / "out" / "size.md").read_text()
    assert "| 196 | 1 |" in md and "| 64 | 2 |" in md
    assert main(["size", str(tmp_path / "out"), str(a), "--b", "0.3"]) == 2


def test_size_fit_recovers_a_wall_layer_law(tmp_path):
    """Runs built with ν = 0.80 − 0.3/√n: the line through them gives back ν_∞ and c, and the
    shift a 2,000-disk box reads off the largest box is c·(1/√2000 − 1/√n_max)."""
    from postproc.size import wall_layer_fit, gather
    for nx in (8, 10, 12, 14):
        for seed in (0, 1):
            n = nx * nx
            synthetic.write_run(tmp_path / f"n{nx}/s{seed}", b=0.05, mu=0.36, seed=seed, nx=nx, ny=nx,
                                nu=0.80 - 0.3 / math.sqrt(n))
    runs = gather([tmp_path], 0.05, 0.36)
    fit = wall_layer_fit(runs).set_index("measure").loc["volume_fraction"]
    assert fit["y_inf"] == pytest.approx(0.80, abs=0.01)
    assert fit["c"] == pytest.approx(-0.3, abs=0.06)
    assert fit["r2"] > 0.9
    assert fit["shift_small_box"] == pytest.approx(fit["c"] * (1 / math.sqrt(2000) - 1 / 14))
    assert main(["size", str(tmp_path / "out"), str(tmp_path)]) == 0
    assert "y_∞ + c/√n" in (tmp_path / "out" / "size.md").read_text()
    assert len(pd.read_csv(tmp_path / "out" / "size_fit.csv")) == 5


def test_size_table_tests_each_size_against_the_largest():
    """A measure shifted far beyond its scatter at the small size reads p < 0.01; one whose runs
    are the same values as the largest size's reads p = 1 (t = 0); the largest size has none."""
    from postproc.size import MEASURES, by_size
    rng = np.random.default_rng(5)
    big = rng.normal(0.0, 0.002, 4)
    rows = []
    for n, shift, same in ((1000, 0.05, big[::-1]), (19186, 0.0, big)):
        for k in range(4):
            row = {col: 0.5 + rng.normal(0, 0.01) for col, *_ in MEASURES}
            row.update(n=n, volume_fraction=0.80 + big[k] + shift, K=0.6 + same[k])
            rows.append(row)
    table = by_size(pd.DataFrame(rows)).set_index("n")
    assert table.loc[1000, "volume_fraction_p_vs_largest"] < 0.01
    assert table.loc[1000, "K_p_vs_largest"] == pytest.approx(1.0)
    assert math.isnan(table.loc[19186, "volume_fraction_p_vs_largest"])


def test_systematic_shift_is_a_sign_test_over_the_points():
    """Six points all above the reference: two-sided sign test p = 2/2^6; three above and
    three below: p = 1."""
    lines = comparison.systematic_shift_markdown(
        {"K": [0.01, 0.02, 0.005, 0.03, 0.01, 0.001], "A": [0.1, -0.1, 0.2, -0.2, 0.05, -0.05]},
        (("K", 3, "K"), ("A", 3, "A")))
    rows = {l.split(" | ")[0].strip("| "): l.split(" | ") for l in lines if l.startswith("| K") or l.startswith("| A")}
    assert rows["K"][5] == "6 of 6" and float(rows["K"][6].strip(" |")) == pytest.approx(2 / 2 ** 6, abs=5e-4)
    assert rows["A"][5] == "3 of 6" and float(rows["A"][6].strip(" |")) == pytest.approx(1.0)
    assert comparison.systematic_shift_markdown({"K": [0.01]}, (("K", 3, "K"),)) == []


def test_pfn_relative_std_of_an_exponential_is_one():
    rng = np.random.default_rng(3)
    f = rng.exponential(2.5, 200_000)
    assert measures.pfn_relative_std(measures.pfn(f)) == pytest.approx(1.0, abs=0.01)
    g = rng.normal(1.0, 0.3, 200_000).clip(0)
    assert measures.pfn_relative_std(measures.pfn(g)) == pytest.approx(np.std(g / g.mean()), abs=0.01)


def test_comparison_with_the_paper_figures_and_a_seed_scatter(tmp_path):
    sweep, seeds = tmp_path / "full", tmp_path / "seeds"
    synthetic.write_sweep(sweep, bs=(0.0, 0.15), mus=(0.08, 0.36), **SMALL)
    synthetic.write_sweep(seeds, bs=(0.0, 0.15), mus=(0.08, 0.36), seeds=(0, 1, 2), **SMALL)
    assert main(["aggregate", str(sweep), "--no-run-figures", "--reference", str(seeds)]) == 0
    md = (sweep / "comparison.md").read_text()
    for fig in range(3, 11):
        assert f"| Fig. {fig} |" in md
    for check in ("fabric direction along a principal stress", "P(f_n) widens with b at μ > 0.08",
                  "isotropic relation K = (1 − A/2)/(1 + A/2) holds", "(figures/A_vs_b.png)"):
        assert check in md
    assert "## Against the seed scatter (seeds: 100 disks, ±1 std over 3 seeds)" in md
    section = md.split("## Against the seed scatter")[1].split("## Per-")[0]
    rows = [l.split(" | ") for l in section.splitlines() if l.startswith("| 0.")]
    assert len(rows) == 4
    # the synthetic model gives each point one value whatever the seed, up to its random forces:
    # ours falls inside the reference's scatter
    z = np.array([float(r[i].strip(" |")) for r in rows for i in (4, 7, 10, 13)])
    assert np.all(np.abs(z[np.isfinite(z)]) < 3)
    assert not (seeds / "summary.csv").exists()  # the reference is read, never written


def test_choices_sets_each_protocol_variant_beside_the_defaults(tmp_path):
    def run(path, nu, seed, **protocol):
        synthetic.write_run(path, b=0.05, mu=0.36, seed=seed, nu=nu, **SMALL)
        s = json.loads((path / "summary.json").read_text())
        s.update(dict(servo_speed=0.05, dt=5e-7, equilibrium="whole_force"), **protocol)
        (path / "summary.json").write_text(json.dumps(s))
    for seed in (0, 1, 2):
        run(tmp_path / "base" / f"s{seed}", 0.80, seed)
        run(tmp_path / "slow" / f"s{seed}", 0.78, seed, servo_speed=0.01)
        run(tmp_path / "none" / f"s{seed}", 0.80, seed, equilibrium="none")
    assert main(["choices", str(tmp_path / "out"), str(tmp_path / "base"), str(tmp_path / "slow"),
                 str(tmp_path / "none")]) == 0
    t = pd.read_csv(tmp_path / "out" / "choices.csv").set_index("variant")
    assert list(t.index) == ["defaults", "equilibrium=none", "servo_speed=0.01"]
    assert (t["n_runs"] == 3).all()
    nu = {v: np.mean([analyze.load_analysis(tmp_path / d / f"s{s}")["volume_fraction"]
                      for s in (0, 1, 2)]) for v, d in (("defaults", "base"), ("servo_speed=0.01", "slow"))}
    assert t.loc["servo_speed=0.01", "volume_fraction_diff"] == pytest.approx(nu["servo_speed=0.01"] - nu["defaults"])
    assert t.loc["servo_speed=0.01", "volume_fraction_diff"] == pytest.approx(-0.02, abs=0.005)
    assert math.isnan(t.loc["defaults"].get("volume_fraction_diff", math.nan))
    md = (tmp_path / "out" / "choices.md").read_text()
    assert "| servo_speed=0.01 | 3 |" in md and "σ, p " in md
    assert t.loc["servo_speed=0.01", "volume_fraction_test"] == "paired"  # same seeds: the same placements


def test_a_choice_is_judged_seed_by_seed_when_the_seeds_match():
    """Runs of one seed share a placement, so most of their scatter is common: a small shift
    that every seed shows is significant paired and lost among independent samples."""
    from postproc.choices import shift
    base = pd.DataFrame(dict(seed=[1, 2, 3], K=[0.50, 0.60, 0.70]))
    variant = pd.DataFrame(dict(seed=[1, 2, 3], K=[0.52, 0.61, 0.72]))
    r = shift(variant, base, "K")
    d = np.array([0.02, 0.01, 0.02])
    assert r["test"] == "paired"
    assert r["diff"] == pytest.approx(d.mean())
    assert r["se_diff"] == pytest.approx(d.std(ddof=1) / math.sqrt(3))
    assert r["z"] == pytest.approx(d.mean() / (d.std(ddof=1) / math.sqrt(3)))
    assert r["p"] < 0.05
    other = variant.assign(seed=[4, 5, 6])  # the same values from other placements
    w = shift(other, base, "K")
    assert w["test"] == "welch" and w["diff"] == pytest.approx(r["diff"])
    assert w["se_diff"] == pytest.approx(math.hypot(base["K"].std() / math.sqrt(3), other["K"].std() / math.sqrt(3)))
    assert w["p"] > 0.5
    assert math.isnan(shift(variant.iloc[:1], base, "K")["p"])  # one run: no test
    more = pd.concat([base, pd.DataFrame(dict(seed=[7], K=[0.9]))])  # defaults ran one seed more
    assert shift(variant, more, "K") == pytest.approx(r)  # paired over the variant's seeds


def test_k_a_fit_subsets_fit_each_mu_on_its_own_line():
    """Two μ on lines of different slope, and one point too few for a line: each μ's fit finds its
    own line, the fit over all runs neither, and a μ with 2 runs is left out."""
    A = np.linspace(0.1, 0.4, 5)
    runs = pd.concat([pd.DataFrame({"mu": 0.36, "A": A, "K": 0.9 - 1.0 * A}),
                      pd.DataFrame({"mu": 0.7, "A": A, "K": 1.1 - 2.0 * A}),
                      pd.DataFrame({"mu": 0.08, "A": [0.1, 0.2], "K": [0.8, 0.7]})])
    fits = {label: (n, a, b, rr) for label, n, a, _, b, _, rr in paper.k_a_fit_subsets(runs)}
    assert set(fits) == {"all runs", "μ = 0.36", "μ = 0.7", "μ ≥ 0.36"}
    assert fits["μ = 0.36"] == pytest.approx((5, 1.0, 0.9, 1.0))
    assert fits["μ = 0.7"] == pytest.approx((5, 2.0, 1.1, 1.0))
    assert fits["μ ≥ 0.36"][0] == 10 and fits["μ ≥ 0.36"][3] < 0.9
    assert fits["all runs"][0] == 12


# --------------------------------------------------------------------------
# scenario and method; summary.json's other keys
# --------------------------------------------------------------------------

def _set_summary(path, drop=(), **keys):
    """Rewrite a synthetic run's summary.json with ``keys`` added and ``drop`` removed."""
    s = json.loads((path / "summary.json").read_text())
    s.update(keys)
    for k in drop:
        s.pop(k, None)
    (path / "summary.json").write_text(json.dumps(s))


def _methods_sweep(root):
    """(0.05, 0.36) by deposition over two seeds, one written before scenario and method were
    parameters, and by pluviation over two seeds with K 0.1 lower."""
    for seed in (0, 1):
        dep, rain = root / f"deposition/seed{seed}", root / f"pluviation/seed{seed}"
        synthetic.write_run(dep, b=0.05, mu=0.36, seed=seed, K=0.5, **SMALL)
        synthetic.write_run(rain, b=0.05, mu=0.36, seed=seed, K=0.4, engine=("yade", "native")[seed], **SMALL)
        if seed:
            _set_summary(dep, scenario="packing", method="deposition")
        _set_summary(rain, scenario="packing", method="pluviation", pluviation_rate=150.0)


def test_runs_carry_their_scenario_and_method_and_are_grouped_by_them(tmp_path):
    _methods_sweep(tmp_path)
    assert main(["aggregate", str(tmp_path), "--no-run-figures"]) == 0
    table = pd.read_csv(tmp_path / "summary.csv").set_index("run")
    assert list(table.columns[:4]) == ["scenario", "method", "b", "mu"]
    assert table.loc["deposition/seed0", "method"] == "deposition"  # the summary predates the key
    assert set(table["scenario"]) == {"packing"}
    assert table.loc["pluviation/seed1", "method"] == "pluviation"
    g = pd.read_csv(tmp_path / "summary_grouped.csv")
    assert list(g.columns[:4]) == ["scenario", "method", "mu", "b"]
    g = g.set_index("method")
    assert sorted(g.index) == ["deposition", "pluviation"] and (g["n_runs"] == 2).all()
    assert g.loc["deposition", "K_mean"] == pytest.approx(0.5, rel=1e-9)
    assert g.loc["pluviation", "K_mean"] == pytest.approx(0.4, rel=1e-9)
    assert "| method | μ | b | runs |" in (tmp_path / "comparison.md").read_text()
    assert analyze.load_analysis(tmp_path / "pluviation/seed0")["method"] == "pluviation"


def test_one_method_keeps_the_tables_of_mu_and_b(tmp_path):
    synthetic.write_sweep(tmp_path, bs=(0.0, 0.15), mus=(0.08, 0.36), seeds=(0, 1), **SMALL)
    runs, _ = run_table.collect(tmp_path, run_figures=False)
    keyed = stats.group_means(runs)
    before = stats.group_means(runs.drop(columns=["scenario", "method"]))  # a table without them
    pd.testing.assert_frame_equal(keyed, before)
    assert list(keyed.columns[:4]) == ["scenario", "method", "mu", "b"]
    assert keyed[["mu", "b"]].values.tolist() == [[0.08, 0.0], [0.08, 0.15], [0.36, 0.0], [0.36, 0.15]]
    assert "| μ | b | runs |" in comparison.comparison_markdown(runs, keyed, [])


def test_summary_keys_postproc_does_not_know_are_columns_not_dropped(tmp_path):
    for seed in (0, 1):
        synthetic.write_run(tmp_path / f"s{seed}", b=0.05, mu=0.36, seed=seed, **SMALL)
    _set_summary(tmp_path / "s0", zeta_steps=12000, alpha_note="new", beta_flag=False, dt=5e-7, K=99.0,
                 phases={"deposition": {"steps": 3}}, revisions=["a", "b"], gamma_missing=None)
    _set_summary(tmp_path / "s1", zeta_steps=9000, dt=1e-6, drop=("generator",))
    assert main(["aggregate", str(tmp_path), "--no-run-figures"]) == 0
    t = pd.read_csv(tmp_path / "summary.csv", dtype=str, keep_default_na=False).set_index("run")
    known = [c for c in run_table.SUMMARY_COLUMNS if c != "run"]
    assert list(t.columns[:len(known)]) == known and t.columns[-1] == "error"
    extra = list(t.columns[len(known):-1])
    assert extra == sorted(extra)
    for k in ("zeta_steps", "alpha_note", "beta_flag", "dt", "generator", "gamma_missing", "width", "height"):
        assert k in extra, k
    assert "phases" not in t.columns and "revisions" not in t.columns  # not scalars
    assert t.loc["s0", "zeta_steps"] == "12000" and t.loc["s1", "zeta_steps"] == "9000"  # whole numbers stay whole
    assert (t.loc["s0", "alpha_note"], t.loc["s1", "alpha_note"]) == ("new", "")
    assert (t.loc["s0", "beta_flag"], t.loc["s0", "generator"], t.loc["s1", "generator"]) == (
        "False", "tests/synthetic.py", "")
    assert float(t.loc["s1", "dt"]) == 1e-6 and t.loc["s0", "gamma_missing"] == ""
    # a known column is the analysis' (K from the walls), the simulation's own value is sim_K
    assert float(t.loc["s0", "K"]) < 1 and float(t.loc["s0", "sim_K"]) == 99.0
    assert "| μ | b | runs |" in (tmp_path / "comparison.md").read_text()


def test_compare_engines_has_a_method_column_only_with_two_methods(tmp_path):
    from postproc.compare_engines import compare
    _methods_sweep(tmp_path / "two")
    for seed in (0, 1):
        _set_summary(tmp_path / f"two/deposition/seed{seed}", engine=("yade", "native")[seed])
    rows, table = compare(tmp_path / "two")
    assert table.splitlines()[0].startswith("| method | b | μ | measure |")
    assert {r["method"] for r in rows} == {"deposition", "pluviation"}
    assert all(line.split(" | ")[0] in ("| deposition", "| pluviation") for line in table.splitlines()[2:])
    import shutil
    shutil.rmtree(tmp_path / "two/pluviation")
    rows, table = compare(tmp_path / "two")
    assert table.splitlines()[0].startswith("| b | μ | measure | A | B |")
    assert table.splitlines()[1] == "|---|---|---|---|---|---|---|---|---|"
    assert {r["method"] for r in rows} == {"deposition"}


# --------------------------------------------------------------------------
# the free surface (rollpack.surface, numpy only) and what old exports lack
# --------------------------------------------------------------------------

def test_the_free_surface_is_the_highest_top_of_each_column_cut_from_its_origin():
    from rollpack.surface import highest_in_columns
    x = np.array([0.2, 0.7, 0.9, 1.5, 3.1])
    top = np.array([1.0, 2.0, 2.0, 5.0, 0.5])
    cols, first = highest_in_columns(x, top, 1.0, 0.0)
    # column 2 is empty and left out; in column 0 the higher of three tops, the first of two equal ones
    assert cols.tolist() == [0, 1, 3] and first.tolist() == [1, 3, 4]
    # the same disks, columns cut half a width further on: each disk its own column
    cols, first = highest_in_columns(x, top, 1.0, 0.5)
    assert cols.tolist() == [-1, 0, 1, 2] and first.tolist() == [0, 1, 3, 4]
    assert highest_in_columns([], [], 1.0, 0.0)[0].size == 0


def test_a_heaps_surface_points_lie_on_its_slope_whatever_the_disks_below():
    from postproc import repose
    # a staircase of equal disks, one column per disk, rising 0.5 radius a column, over a filled base
    r = 1e-3
    xs = (np.arange(20) + 0.5) * 2 * r
    tops = 0.5 * r * np.arange(20) + 10 * r
    x = np.concatenate([xs, xs, xs])
    y = np.concatenate([tops - r, tops - 3 * r, np.full(20, r)])
    px, ptop = repose.free_surface(x, y, np.full(x.size, r), 2 * r)
    assert np.allclose(px, xs) and np.allclose(ptop, tops)
    assert math.isclose(np.polyfit(px, ptop, 1)[0], 0.25)


#: the study's runs (their protocol is the choices study's baseline)
STUDY_RUNS = ROOT / "results/seeds"


def test_the_study_protocol_is_what_the_studys_runs_recorded():
    from postproc import recorded
    summaries = [json.loads(p.read_text()) for p in sorted(STUDY_RUNS.glob("*/summary.json"))]
    assert len(summaries) >= 21
    for key, value in recorded.STUDY_PROTOCOL.items():
        seen = {recorded.get(s, key) for s in summaries}
        assert seen == {value}, f"{key}: the study's runs recorded {seen}, postproc takes {value!r}"
    # what old exports lack is said once: a run without the key ran with the value given there
    assert recorded.get({}, "equilibrium") == "whole_force" and recorded.get({"damping": 0.02}, "damping") == 0.02
    with pytest.raises(KeyError):
        recorded.get({}, "no_such_parameter")


# --------------------------------------------------------------------------
# the table of kinds: the one place a scenario's name is looked up
# --------------------------------------------------------------------------

def _heap_run(folder, r=5e-4):
    """A heap of 12 disks stepping down to the right on a base of 30, exported as a run writes it."""
    folder.mkdir(parents=True)
    base_x = (np.arange(30) + 0.5) * 2 * r
    heap_x = np.concatenate([base_x[:k] for k in range(12, 0, -3)])
    heap_y = np.concatenate([np.full(k, (2 * j + 3) * r) for j, k in enumerate(range(12, 0, -3))])
    x, y = np.concatenate([heap_x, base_x]), np.concatenate([heap_y, np.full(30, r)])
    pd.DataFrame(dict(id=np.arange(len(x)), x=x, y=y, radius=r)).to_csv(folder / "particles.csv", index=False)
    (folder / "contacts.csv").write_text("id1,id2,kind,fn\n")  # a run's exports, not a published run
    n = len(heap_x)
    (folder / "summary.json").write_text(json.dumps(dict(
        scenario="repose", state="final", d_max=2 * r, b=0.0, mu=0.5, n=n, seed=1, converged=True,
        base_ids=list(range(n, len(x))), caught_ids=[])))
    return folder


def test_each_kind_reuses_its_fresh_analysis_and_redoes_a_stale_one(tmp_path):
    from postproc import kinds
    packing_run = tmp_path / "packing"
    synthetic.write_run(packing_run, **SMALL)
    heap = _heap_run(tmp_path / "heap")
    for run, scenario in ((packing_run, "packing"), (heap, "repose")):
        assert analyze.kind_of(run) is kinds.KINDS[scenario]
        assert not analyze.is_fresh(run)  # nothing analysed yet
        analyze.analyze_run(run, figures=False)
        assert analyze.is_fresh(run)
        earlier = (run / "summary.json").stat().st_mtime - 10
        os.utime(run / "analysis.json", (earlier, earlier))  # the run exported again after its analysis
        assert not analyze.is_fresh(run)
    assert analyze.load_or_analyze(heap, figures=False)["repose_fit_points"] >= 3  # analysed again
    assert analyze.is_fresh(heap)


def test_a_scenario_post_processing_does_not_know_is_refused_naming_it(tmp_path):
    run = tmp_path / "run"
    synthetic.write_run(run, **SMALL)
    s = json.loads((run / "summary.json").read_text())
    (run / "summary.json").write_text(json.dumps({**s, "scenario": "hopper"}))
    with pytest.raises(PostprocError, match="scenario 'hopper' is not one post-processing knows .*packing"):
        analyze.analyze_run(run)


def test_a_new_kind_is_one_entry_of_the_table(tmp_path, monkeypatch):
    """analyze and aggregate find a scenario's analysis, freshness and report in the table alone."""
    from postproc import kinds

    def analyze_hopper(run_dir, figures=True, deposited=True):
        a = {"scenario": "hopper", "flow_rate": 0.25, "postproc_version": io.ANALYSIS_VERSION}
        io.write_json(Path(run_dir) / io.ANALYSIS, a)
        return a

    def aggregate_hopper(sweep, runs, analyses, formats=("png",)):
        io.write_text(sweep / io.COMPARISON_MD, "".join(f"{r}: {a['flow_rate']}\n" for r, a in sorted(analyses.items())))
        return {"n_runs": len(analyses), "n_skipped": 0}

    monkeypatch.setitem(kinds.KINDS, "hopper", kinds.Kind(
        analyze=analyze_hopper, is_fresh=lambda d: io.analysis_is_fresh(d, ("flow_rate",)),
        aggregate=aggregate_hopper, describe=lambda a: f"flow rate {a['flow_rate']}"))
    for name in ("a", "b"):
        synthetic.write_run(tmp_path / name, **SMALL)
        s = json.loads((tmp_path / name / "summary.json").read_text())
        (tmp_path / name / "summary.json").write_text(json.dumps({**s, "scenario": "hopper"}))
    assert main(["analyze", str(tmp_path / "a")]) == 0
    assert main(["aggregate", str(tmp_path)]) == 0
    assert (tmp_path / "comparison.md").read_text() == "a: 0.25\nb: 0.25\n"
    assert not (tmp_path / "summary_grouped.csv").exists()  # no packing report was drawn
