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


def test_report_from_given_measurements(bench, tmp_path, monkeypatch):
    """main() on stand-in measurements: every section is written, and the projection
    is the fitted law's own arithmetic (phase times exactly c * N**p)."""
    p_of = {"deposition": 0.25, "deposition_equilibrium": 0.0, "compression": 0.5, "compression_equilibrium": 0.0}
    folders = {}
    for n in (500, 1000, 5000):
        f = tmp_path / f"pack-n{n}"
        (f / "checkpoint").mkdir(parents=True)
        (f / "checkpoint" / "scene-000000000001.yade.gz").write_text("")
        (f / "checkpoint" / "state.json").write_text('{"scene": "scene-000000000001.yade.gz"}')
        phases = {ph: dict(steps=int(0.01 * n ** p / 1e-6), time=0.01 * n ** p, converged=True)
                  for ph, p in p_of.items()}
        s = dict(phases=phases, steps=sum(v["steps"] for v in phases.values()),
                 simulated_time=sum(v["time"] for v in phases.values()), wall_clock_seconds=100.0,
                 seconds_in_engine=90.0, seconds_outside_engine=1.0, seconds_in_kr_pass=40.0)
        (f / "summary.json").write_text(__import__("json").dumps(s))
        folders[n] = str(f)
    rate = {"exact": 10.0, "stock": 20.0, "none": 40.0}
    (tmp_path / "partial-n19186" / "checkpoint").mkdir(parents=True)
    (tmp_path / "partial-n19186" / "checkpoint" / "scene-000000000001.yade.gz").write_text("")
    (tmp_path / "partial-n19186" / "checkpoint" / "state.json").write_text('{"scene": "scene-000000000001.yade.gz"}')
    monkeypatch.setattr(bench, "HERE", str(tmp_path))
    monkeypatch.setattr(bench, "WORK", str(tmp_path))
    monkeypatch.setattr(bench, "packing", lambda n, dt: folders[n])
    monkeypatch.setattr(bench, "partial_run", lambda n, m, dt: dict(
        phase="deposition", steps=1000, simulated_time=1e-3, wall_seconds=200.0, seconds_in_engine=198.0,
        seconds_outside_engine=2.0, seconds_in_kr_pass=50.0, volume_fraction=0.5, coordination_number=1.0))
    monkeypatch.setattr(bench, "law_rates", lambda scene, steps, reps: (rate, 0.5, 1234))
    monkeypatch.setattr(bench, "step_rate", lambda mode, scene, steps, threads=1: dict(steps=steps, wall=1.0))
    monkeypatch.setattr(bench, "two_jobs_rate", lambda scene, steps: 2.0 * steps)

    monkeypatch.setattr(bench, "run_json", lambda script, *a: dict(loop=2.0, comprehension=1.0, contacts=10)
                        if "comprehension" in script else dict(rate=100.0))
    monkeypatch.setattr("sys.argv", ["bench.py", "--full", "19186"])
    bench.main()
    md = (tmp_path / "RESULTS.md").read_text()
    for head in ("## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "## 6."):
        assert head in md
    sim = sum(0.01 * 19186 ** p for p in p_of.values())
    steps = sim / 5e-7
    per_contact = (1 / rate["exact"] - 1 / rate["none"]) / 1234
    settled_rate = 1 / (1 / rate["exact"] + (1234 / 5000 * 19186 - 1234) * per_contact)
    hours = steps / settled_rate / (1 - 2.0 / 200.0) / 3600
    import pandas as pd
    res = pd.read_csv(tmp_path / "results.csv")
    proj = res[(res.section == "projection")].set_index("variant")["value"]
    assert proj["steps_per_run"] == pytest.approx(steps, rel=1e-9)
    assert proj["hours_per_run"] == pytest.approx(hours, rel=1e-9)
    assert f"{hours:.1f} h per run" in md
