"""The benchmark's own arithmetic and its refusals (no timing here: benchmarks are
measured by `make bench`, never asserted)."""
import importlib.util
import os
import subprocess

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(ROOT, "bench", "bench.py")


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("rollpack_bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("p", [0.25, 0.19, 1.0, -0.5])
def test_power_fit_recovers_a_known_law(bench, p):
    ns = [500, 1000, 5000]
    value, p_fit = bench.power_fit(ns, [0.3 * n ** p for n in ns], 19186)
    assert p_fit == pytest.approx(p, rel=1e-9)
    assert value == pytest.approx(0.3 * 19186 ** p, rel=1e-9)


def test_power_fit_with_noise_stays_between_neighbours(bench):
    rng = np.random.default_rng(0)
    ns = np.array([500, 1000, 2000, 5000])
    vals = 0.1 * ns ** 0.2 * (1 + 0.01 * rng.standard_normal(4))
    value, p = bench.power_fit(ns, vals, 3000)
    assert vals[2] < value < vals[3]
    assert abs(p - 0.2) < 0.05


@pytest.mark.parametrize("args, words", [(["--partial-only"], "--full"),
                                         (["--sizes", "0"], "positive"),
                                         (["--reps", "0"], "positive")])
def test_bad_arguments_are_refused_before_any_run(args, words, tmp_path):
    r = subprocess.run(["/usr/bin/python3", BENCH, *args], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert words in r.stderr
