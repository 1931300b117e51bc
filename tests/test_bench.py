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
    """main() on stand-in measurements chosen so that the projection can be worked out by
    hand (section 6), and checked against those numbers, not against bench's own formula.

    Real runs at N = 500, 1000, 5000; the study's size taken as N = 20000. Phase times:
    deposition 1e-5 * N s (an exact power law, p = 1: 0.2 s at 20000), compression
    5.657e-4 * N**0.5 s (p = 1/2: 0.08 s at 20000), both equilibria 0.04 s (p = 0).
    Total 0.36 s at dt = 5e-7 s: 720,000 steps.
    Law rates (every state): exact 10 steps/s (0.1 s a step), no moments 20 (0.05 s) with
    1000 contacts: 5e-5 s per contact per step. Settled at 20000 disks: 1000/5000 per disk,
    4000 contacts, 3000 more than the measured state: 0.1 + 3000 * 5e-5 = 0.25 s a step.
    The partial run spent 40 s of 200 outside the engine (20 %).
    Per run: 720,000 * 0.25 s / 0.8 = 225,000 s = 62.5 h."""
    c_comp = 0.08 / 20000 ** 0.5
    phase_time = {"deposition": lambda n: 1e-5 * n, "deposition_equilibrium": lambda n: 0.04,
                  "compression": lambda n: c_comp * n ** 0.5, "compression_equilibrium": lambda n: 0.04}
    folders = {}
    for n in (500, 1000, 5000):
        f = tmp_path / f"pack-n{n}"
        (f / "checkpoint").mkdir(parents=True)
        (f / "checkpoint" / "scene-000000000001.yade.gz").write_text("")
        (f / "checkpoint" / "state.json").write_text('{"scene": "scene-000000000001.yade.gz"}')
        phases = {ph: dict(steps=int(t(n) / 1e-6), time=t(n), converged=True) for ph, t in phase_time.items()}
        s = dict(phases=phases, steps=sum(v["steps"] for v in phases.values()),
                 simulated_time=sum(v["time"] for v in phases.values()), wall_clock_seconds=100.0,
                 seconds_in_engine=90.0, seconds_outside_engine=1.0, seconds_in_kr_pass=40.0)
        (f / "summary.json").write_text(__import__("json").dumps(s))
        folders[n] = str(f)
    rate = {"exact": 10.0, "stock": 16.0, "none": 20.0}
    (tmp_path / "partial-n20000" / "checkpoint").mkdir(parents=True)
    (tmp_path / "partial-n20000" / "checkpoint" / "scene-000000000001.yade.gz").write_text("")
    (tmp_path / "partial-n20000" / "checkpoint" / "state.json").write_text('{"scene": "scene-000000000001.yade.gz"}')
    monkeypatch.setattr(bench, "HERE", str(tmp_path))
    monkeypatch.setattr(bench, "WORK", str(tmp_path))
    monkeypatch.setattr(bench, "packing", lambda n, dt: folders[n])
    monkeypatch.setattr(bench, "partial_run", lambda n, m, dt: dict(
        phase="deposition", steps=1000, simulated_time=1e-3, wall_seconds=200.0, seconds_in_engine=160.0,
        seconds_outside_engine=40.0, seconds_in_kr_pass=50.0, volume_fraction=0.5, coordination_number=1.0))
    monkeypatch.setattr(bench, "law_rates", lambda scene, steps, reps: (rate, 0.5, 1000))
    monkeypatch.setattr(bench, "step_rate", lambda mode, scene, steps, threads=1: dict(steps=steps, wall=1.0))
    monkeypatch.setattr(bench, "two_jobs_rate", lambda scene, steps: 2.0 * steps)

    monkeypatch.setattr(bench, "run_json", lambda script, *a: dict(loop=2.0, comprehension=1.0, contacts=10)
                        if "comprehension" in script else dict(rate=100.0))
    monkeypatch.setattr("sys.argv", ["bench.py", "--full", "20000"])
    bench.main()
    md = (tmp_path / "RESULTS.md").read_text()
    for head in ("## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "## 6."):
        assert head in md
    # the fitted exponents and the phase times at N = 20000, as worked out above
    for row in ("| deposition | 1.00 | 0.200 |", "| deposition_equilibrium | 0.00 | 0.040 |",
                "| compression | 0.50 | 0.080 |", "| compression_equilibrium | 0.00 | 0.040 |"):
        assert row in md
    assert "gives 4.0 steps/s settled" in md  # 1 / 0.25 s
    import pandas as pd
    res = pd.read_csv(tmp_path / "results.csv")
    proj = res[(res.section == "projection")].set_index("variant")["value"]
    assert proj["steps_per_run"] == pytest.approx(720_000, rel=1e-9)
    assert proj["hours_per_run"] == pytest.approx(62.5, rel=1e-9)
    assert "**62.5 h per run on one core**" in md
    assert "11 rounds x 62.5 h" in md  # 21 runs, two at a time
