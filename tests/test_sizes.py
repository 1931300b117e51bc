"""The size distribution: uniform in [d_min, d_max] (the study's) or bidisperse (d_min and d_max, a
number fraction small_fraction of them d_min), in the placement, the box, the base and a real run."""
import math
import os

import numpy as np
import pandas as pd
import pytest

import runs
from rollpack import assembly, params
from rollpack.placement import place_disks
from rollpack.scenarios import base, packing

D_MIN, D_MAX = 0.474e-3, 1.423e-3


@pytest.mark.parametrize("fraction", [0.2, 0.5, 0.8])
def test_a_bidisperse_placement_is_the_exact_mixture_without_overlaps(fraction):
    p = params.validate(dict(size_distribution="bidisperse", small_fraction=fraction, n=400))
    width, height = packing.box_geometry(p).values()
    x, y, r = place_disks(400, width, height, D_MIN, D_MAX, seed=5, small_fraction=fraction)
    small = int(round(fraction * 400))
    assert sorted(set(r)) == [D_MIN / 2, D_MAX / 2]
    assert np.count_nonzero(r == D_MIN / 2) == small and len(r) == 400
    assert np.all((x - r >= 0) & (x + r <= width) & (y - r >= 0) & (y + r <= height))
    gap = np.hypot(x[:, None] - x[None], y[:, None] - y[None]) - (r[:, None] + r[None])
    assert np.all(gap[~np.eye(len(r), dtype=bool)] >= 0)
    # the mean disk of the declaration is the mixture's, exactly where the count is
    if small == fraction * 400:
        assert np.mean(np.pi * r * r) == pytest.approx(assembly.disk_area_of(p), rel=1e-12)
        assert np.mean(2 * r) == pytest.approx(assembly.diameter_of(p), rel=1e-12)
    again = place_disks(400, width, height, D_MIN, D_MAX, seed=5, small_fraction=fraction)
    assert all(np.array_equal(a, b) for a, b in zip((x, y, r), again))  # the seed decides the positions


def test_a_bidisperse_box_is_filled_as_the_study_box_and_a_uniform_one_is_the_study_box():
    study = params.validate(dict(n=2000))
    assert assembly.box_of(study) == assembly.box_size(2000)
    w0, h0 = assembly.box_size(2000)
    filling0 = 2000 * assembly.mean_disk_area(D_MIN, D_MAX) / (w0 * h0)
    for d_min, d_max, f in ((D_MIN, D_MAX, 0.5), (1.0e-3, 1.4e-3, 0.5), (D_MIN, D_MAX, 0.1)):
        p = params.validate(dict(n=2000, size_distribution="bidisperse", d_min=d_min, d_max=d_max, small_fraction=f))
        w, h = assembly.box_of(p)
        assert w / h == pytest.approx(w0 / h0, rel=1e-12)
        assert 2000 * assembly.disk_area_of(p) / (w * h) == pytest.approx(filling0, rel=1e-12)


def test_the_rough_base_of_a_bidisperse_run_has_the_two_diameters():
    p = params.validate(dict(scenario="repose", size_distribution="bidisperse", small_fraction=0.5, n=200))
    x, r = base.base_row(p, 0.05)
    assert set(np.round(2 * r, 12)) == {round(D_MIN, 12), round(D_MAX, 12)}
    assert np.all(np.diff(x) > 0) and x[-1] + r[-1] >= 0.05


@pytest.mark.parametrize("bad,message", [
    (dict(size_distribution="tridisperse"), r"size_distribution='tridisperse' must be one of uniform, bidisperse"),
    (dict(size_distribution="bidisperse", small_fraction=0.0), r"small_fraction=0.0 must lie in \(0, 1\)"),
    (dict(size_distribution="bidisperse", small_fraction=1.5), r"small_fraction=1.5 must lie in \(0, 1\)"),
    (dict(small_fraction=0.3), r"small_fraction=0.3 is not read by size_distribution=uniform"),
])
def test_bad_size_parameters_are_refused_naming_them(bad, message):
    with pytest.raises(params.ParameterError, match=message):
        params.validate(bad)


def test_a_bidisperse_packing_runs_on_the_native_engine(tmp_path):
    out = str(tmp_path / "bi")
    r = runs.run(out, n=100, size_distribution="bidisperse", small_fraction=0.3, seed=2)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    s = runs.summary(out)
    assert s["converged"] and s["parameters"]["size_distribution"] == "bidisperse"
    parts = pd.read_csv(os.path.join(out, "particles.csv"))
    assert np.count_nonzero(np.isclose(parts["radius"], D_MIN / 2, rtol=0, atol=1e-15)) == 30
    assert np.count_nonzero(np.isclose(parts["radius"], D_MAX / 2, rtol=0, atol=1e-15)) == 70
    assert math.isclose(parts["mass"].sum(), 2400 * np.pi * (30 * (D_MIN / 2) ** 2 + 70 * (D_MAX / 2) ** 2),
                        rel_tol=1e-12)
