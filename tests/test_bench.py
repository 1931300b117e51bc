"""The benchmark's own arithmetic, its refusals, its converters and the assembly of its report
(no timing here: benchmarks are measured by `make bench`, never asserted). The report is built
from stand-in measurements chosen so that every ratio and the projection can be worked out by
hand, and checked against those numbers, not against bench's own formulas."""
import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(ROOT, "bench", "bench.py")


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("rollpack_bench", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def convert(bench):
    return sys.modules["convert"]


# the bench's parts, the very modules bench.py imports (bench/ is on the test path, pytest.ini)
import fixtures  # noqa: E402
import plan  # noqa: E402
import sections  # noqa: E402
import timing  # noqa: E402


# ------------------------------------------------------------------ arithmetic

@pytest.mark.parametrize("p", [0.25, 1.2, 1.0, -0.5])
def test_power_fit_recovers_a_known_law(p):
    ns = [1000, 5000]
    value, p_fit = sections.power_fit(ns, [0.3 * n ** p for n in ns], 19186)
    assert p_fit == pytest.approx(p, rel=1e-9)
    assert value == pytest.approx(0.3 * 19186 ** p, rel=1e-9)


def test_power_fit_with_noise_stays_between_neighbours():
    rng = np.random.default_rng(0)
    ns = np.array([500, 1000, 2000, 5000])
    vals = 0.1 * ns ** 0.2 * (1 + 0.01 * rng.standard_normal(4))
    value, p = sections.power_fit(ns, vals, 3000)
    assert vals[2] < value < vals[3]
    assert abs(p - 0.2) < 0.05


@pytest.mark.parametrize("jobs, slots, expected", [(21, 2, 11), (20, 2, 10), (1, 2, 1), (21, 64, 1), (7, 1, 7)])
def test_rounds_of_equal_jobs(jobs, slots, expected):
    assert sections.rounds(jobs, slots) == expected


def test_steps_follow_the_particle_step_budget():
    assert plan.steps_for("native", 20000, 1.0) == int(plan.BUDGET["native"] / 20000)
    assert plan.steps_for("yade", 19186, 1.0) == round(plan.BUDGET["yade"] / 19186)
    assert plan.steps_for("yade", 10 ** 7, 1.0) == plan.MIN_STEPS  # never fewer than the minimum


def test_rate_is_per_core():
    r = dict(n=1000, steps=200, wall=2.0, threads=2)
    assert sections.rate(r) == pytest.approx(1000 * 200 / 2.0 / 2)
    assert sections.steps_per_s(r) == pytest.approx(100.0)


# ------------------------------------------------------------------ refusals

@pytest.mark.parametrize("args, words", [(["--sizes", "0"], "positive"),
                                         (["--sizes", "1000,x"], "integers"),
                                         (["--reps", "0"], "positive"),
                                         (["--cores", "0"], "positive"),
                                         (["--quiet-wait", "-1"], "quiet-wait"),
                                         (["--sizes", "1000,5000", "--throughput-sizes", "2000"], "not among")])
def test_bad_arguments_are_refused_before_any_run(args, words):
    with pytest.raises(SystemExit) as e:
        plan.parse_args(args)
    assert words in str(e.value)


def test_the_sitting_waits_for_the_load_to_fall_and_no_longer_than_asked():
    # stand-ins for the load average and the clock: no test waits on wall-clock time
    def machine(loads):
        seq, slept = iter(loads), []
        return (lambda: (next(seq), 0.0, 0.0)), slept.append, slept
    load, sleep, slept = machine([1.9, 1.2, 0.7, 0.3, 0.2])
    assert timing.wait_for_quiet(300, poll=10, load=load, sleep=sleep) == 0.3  # starts once quiet
    assert slept == [10, 10, 10]
    load, sleep, slept = machine([2.0] * 10)
    assert timing.wait_for_quiet(25, poll=10, load=load, sleep=sleep) == 2.0  # gives up: reported not quiet
    assert slept == [10, 10, 5]
    load, sleep, slept = machine([2.0])
    assert timing.wait_for_quiet(0, load=load, sleep=sleep) == 2.0 and slept == []
    load, sleep, slept = machine([0.1])
    assert timing.wait_for_quiet(300, load=load, sleep=sleep) == 0.1 and slept == []  # quiet already


def test_bad_arguments_exit_nonzero_from_the_command_line():
    r = subprocess.run(["/usr/bin/python3", BENCH, "--reps", "0"], capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert "positive" in r.stderr


def test_defaults_and_quick(bench, tmp_path):
    a = plan.parse_args([])
    assert (a.sizes, a.throughput_sizes, a.full, a.out) == ([1000, 5000, 19186], [5000, 19186], 19186, plan.HERE)
    q = plan.parse_args(["--quick"])
    assert q.full == max(plan.QUICK_SIZES) and q.scale < 1
    assert q.out != plan.HERE  # a quick check never overwrites bench/RESULTS.md


def test_a_run_folder_with_other_parameters_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(plan, "WORK", str(tmp_path))
    (tmp_path / "pack-n300").mkdir()
    (tmp_path / "pack-n300" / "summary.json").write_text(json.dumps(
        dict(engine="yade", n=300, b=0.05, mu=0.36, seed=1, dt=5e-7, finished=True, engine_version="v")))
    with pytest.raises(SystemExit, match="other parameters.*engine"):
        fixtures.run_record(300, keep=True, current_version="v")


def test_a_run_of_another_build_is_kept_only_when_asked_and_marked(tmp_path, monkeypatch):
    monkeypatch.setattr(plan, "WORK", str(tmp_path))
    (tmp_path / "pack-n300").mkdir()
    (tmp_path / "pack-n300" / "summary.json").write_text(json.dumps(
        dict(engine="native", n=300, b=0.05, mu=0.36, seed=1, dt=5e-7, finished=True, engine_version="old")))
    rec = fixtures.run_record(300, keep=True, current_version="new")
    assert rec["stale"] and rec["summary"]["engine_version"] == "old"
    assert not fixtures.run_record(300, keep=False, current_version="old")["stale"]


# ------------------------------------------------------------------ LAMMPS

LAMMPS_OUT = """LAMMPS (29 Sep 2021 - Update 2)
Step Atoms c_nc 
       0      500         1300 
      20      500         1290 
Loop time of 0.01 on 1 procs for 20 steps with 500 atoms

Step Atoms c_nc 
      20      500         1290 
    2020      500         1270 
Loop time of 1.25 on 1 procs for 2000 steps with 500 atoms
"""


def test_lammps_output_is_read():
    r = timing.parse_lammps(LAMMPS_OUT)
    assert (r["steps"], r["wall"], r["n"], r["contacts"]) == (2000, 1.25, 500, 635)
    assert r["version"] == "29 Sep 2021 - Update 2"
    with pytest.raises(SystemExit, match="Loop time"):
        timing.parse_lammps("ERROR: something\n")


def small_state():
    return dict(x=np.array([1e-3, 2.0e-3, 1.5e-3]), y=np.array([0.5e-3, 0.5e-3, 1.3e-3]),
                radius=np.array([0.5e-3, 0.5e-3, 0.6e-3]), angle=np.array([0.1, -0.2, 0.3]),
                vx=np.array([0.01, 0.0, -0.02]), vy=np.array([0.0, 0.03, 0.0]), omega=np.array([1.0, 0.0, -2.0]),
                walls=dict(bottom=0.0, left=0.0, right=4e-3, top=2e-3))


def test_lammps_files_carry_the_state_and_the_law(convert, tmp_path):
    s = small_state()
    convert.write_lammps(s, str(tmp_path / "p.data"), str(tmp_path / "p.in"))
    data = (tmp_path / "p.data").read_text().splitlines()
    assert "3 atoms" in data
    atoms = data[data.index("Atoms # sphere") + 2:][:3]
    first = atoms[0].split()
    assert float(first[2]) == 2 * s["radius"][0] and (float(first[4]), float(first[5])) == (s["x"][0], s["y"][0])
    vel = data[data.index("Velocities") + 2:][2].split()
    assert (float(vel[1]), float(vel[6])) == (s["vx"][2], s["omega"][2])
    script = (tmp_path / "p.in").read_text()
    # k_roll = 16 b^2 kn: rollpack's kr = kn*(b*d_min)**2 for two equal disks at R_eff = r/2
    assert f"rolling sds {16 * 0.05 ** 2 * 4e7!r}" in script
    r, kn = 0.5e-3, 4e7
    assert convert.lammps_rolling_stiffness() * (r / 2) ** 2 == pytest.approx(kn * (0.05 * 2 * r) ** 2, rel=1e-12)
    for words in ("dimension 2", "atom_style sphere", "all nve/sphere disc", "all enforce2d", "density/disc 2400.0",
                  "xplane 0.0 0.004", "yplane 0.0 0.002", "linear_history 10000000.0 1.0 0.36"):
        assert words in script
    assert script.index("fix e2d") > script.index("fix wy")  # enforce2d after every force fix


def write_export(folder, s):
    os.makedirs(folder, exist_ok=True)
    n = len(s["x"])
    pd.DataFrame(dict(id=np.arange(n), x=s["x"], y=s["y"], radius=s["radius"], mass=np.ones(n), angle=s["angle"],
                      vx=s["vx"], vy=s["vy"], omega=s["omega"])).to_csv(os.path.join(folder, "particles.csv"),
                                                                         index=False, float_format="%.17g")
    pd.DataFrame([(k, v, 0.0, 0.0) for k, v in s["walls"].items()],
                 columns=["name", "position", "fx", "fy"]).to_csv(os.path.join(folder, "walls.csv"), index=False)


@pytest.mark.parametrize("engine", ["native", "yade"])
def test_an_exported_state_loads_into_each_engine(convert, engine, tmp_path):
    """The converter carries bodies and walls (not contacts) into each engine's own checkpoint."""
    from rollpack import engines
    try:
        engines.check_available(engine)
    except engines.EngineUnavailable as e:
        pytest.skip(str(e))
    s = small_state()
    write_export(str(tmp_path / "run"), s)
    if engine == "native":
        path = str(tmp_path / "state.native.npz")
        convert.to_native(str(tmp_path / "run"), path)
        eng = engines.load("native", path, convert.model(), convert.dynamics())
    else:
        prefix = str(tmp_path / "state")
        convert.to_yade(str(tmp_path / "run"), prefix, modes=("exact",))
        eng = engines.load("yade", convert.yade_paths(prefix)["exact"], convert.model(), convert.dynamics(),
                           rolling_mode="exact")
    snap = eng.snapshot(contacts=True)
    for k in ("x", "y", "radius", "angle", "vx", "vy", "omega"):
        assert np.allclose(snap.bodies[k], s[k], rtol=1e-12, atol=1e-15), k
    assert snap.wall_positions() == pytest.approx(s["walls"])
    assert len(snap.contacts["id1"]) == 0  # contacts re-form in the first step
    eng.run(1)
    assert len(eng.snapshot(contacts=True).contacts["id1"]) > 0


# ------------------------------------------------------------------ the report from stand-in measurements

#: particle-steps per second per core of each variant (stand-ins): native 20 M, YADE exact 1 M,
#: stock 2 M, no moments 4 M, LAMMPS 5 M: native/YADE exact 20.0, native/stock 10.0, native/LAMMPS 4.0
RATES = {"native": 20e6, "yade_exact": 1e6, "yade_stock": 2e6, "yade_none": 4e6, "lammps": 5e6}
RSS = {"native": 100, "yade_exact": 300, "yade_stock": 290, "yade_none": 280, "lammps": 50}  # MB


def variant_of(spec):
    if spec["engine"] == "native":
        return "native"
    return "yade_" + spec["options"]["rolling_mode"]


def fake_result(variant, n, steps, threads=1, factor=1.0):
    wall = n * steps / (RATES[variant] * factor)
    return dict(engine=variant, version="test", steps=steps, wall=wall, n=n, contacts=2 * n, threads=threads,
                timings={"kr_pass": 0.4 * wall} if variant == "yade_exact" else {},
                peak_rss_kb=RSS[variant] * 1024 * (1.1 if threads == 2 else 1.0))


def summary(n, wall, threads=1):
    phases = {"deposition": dict(steps=300000, time=0.15, converged=True),
              "deposition_equilibrium": dict(steps=80000, time=0.04, converged=True),
              "compression": dict(steps=200000, time=0.1, converged=True),
              "compression_equilibrium": dict(steps=80000, time=0.04, converged=False)}
    return dict(engine="native", n=n, b=0.05, mu=0.36, seed=1, dt=5e-7, finished=True, engine_version="test",
                phases=phases, steps=660000, simulated_time=0.33, wall_clock_seconds=wall,
                seconds_in_engine=0.98 * wall, seconds_outside_engine=0.02 * wall, threads=threads)


#: wall time [s] of the stand-in real runs by (N, threads): c*N**1.2 below 20000 disks
WALLS = {(1000, 1): 100.0, (5000, 1): 100.0 * 5 ** 1.2, (20000, 1): 3600.0, (20000, 2): 2000.0}
#: the stand-in tiled packings' peak RSS: 100 MB and 1000 bytes per disk
TILED_RSS = (100e6, 1000.0)


def stand_ins(monkeypatch, calls, lammps=True, on_measure=None):
    """Every fixture and measurement of the bench replaced by stand-ins (nothing runs, nothing
    is timed): runs with the WALLS above; each state, and each tiled packing, a dict of its
    disks; tiling lays whole copies of a square box (convert.tile_layout, the bench's own rule),
    so from a 5000-disk run 1000 and 4000 disks both give the run itself. on_measure(spec) is
    called before each stand-in measurement (to fail one, or to look at the report meanwhile)."""
    convert = sys.modules["convert"]
    monkeypatch.setattr(fixtures, "native_version", lambda: "test")

    def run_record(n, keep, v, threads=1, tag=""):
        calls.append(("run", n, threads, tag))
        return dict(summary=summary(n, WALLS[n, threads], threads), folder=f"pack-n{n}{tag}", stale=False,
                    run=dict(load_start="0.10 0.1 0.1", load_end="0.20 0.1 0.1", maxrss_kb=70 * 1024))
    monkeypatch.setattr(fixtures, "run_record", run_record)
    monkeypatch.setattr(timing, "lammps_available", lambda: lammps)
    # a state stands for its size: measure() below reads n from it
    monkeypatch.setattr(fixtures, "make_states", lambda n, rec, lam, v: dict(
        n=n, native=dict(n=n), **{f"yade_{m}": dict(n=n) for m in ("exact", "stock", "none")}))
    monkeypatch.setattr(fixtures, "make_collapse", lambda n, v: {f"{e}_{-s:g}": dict(n=n) for e in ("native", "yade")
                                                                 for s in plan.SKINS})
    monkeypatch.setattr(fixtures, "paper_rows", lambda: [dict(n=20000)] * 21)
    # tiling: the run folder stands for its final checkpoint
    monkeypatch.setattr(convert, "final_checkpoint", lambda folder: folder)

    def tiled_count(checkpoint, n_min):
        n = int(checkpoint.split("-n")[1].split("-")[0])
        cols, rows = convert.tile_layout(n, n_min, 1.0, 1.0)
        return cols * rows * n
    monkeypatch.setattr(convert, "tiled_count", tiled_count)

    def make_tiled(source, source_n, n):
        calls.append(("tile", source_n, n))
        return dict(n=tiled_count(source["folder"], n), tiled=True)
    monkeypatch.setattr(fixtures, "make_tiled", make_tiled)

    def measure(spec):
        if on_measure:
            on_measure(spec)
        if spec.get("what") == "kr_pass":
            calls.append(("kr_pass", spec["path"]["n"]))
            return dict(loop=2e-4, comprehension=3e-4, contacts=100)
        v, n, t = variant_of(spec), spec["path"]["n"], spec["options"].get("threads", 1)
        calls.append((v, n, t) + (("tiled",) if spec["path"].get("tiled") else ()))
        res = fake_result(v, n, spec["steps"], t, 1.5 if t == 2 else 1.0)  # two threads: 1.5x the steps/s
        if spec["path"].get("tiled"):
            res["peak_rss_kb"] = (TILED_RSS[0] + TILED_RSS[1] * n) / 1024
        return res

    def measure_together(specs):
        if on_measure:
            on_measure(specs[0])
        calls.append(("together", len(specs)))
        return [fake_result("native", s["path"]["n"], s["steps"], 1, 0.8) for s in specs]

    def measure_lammps(paths, steps):
        calls.append(("lammps", paths["n"], 1))
        return dict(fake_result("lammps", paths["n"], steps), version="29 Sep 2021")

    monkeypatch.setattr(timing, "measure", measure)
    monkeypatch.setattr(timing, "measure_together", measure_together)
    monkeypatch.setattr(timing, "measure_lammps", measure_lammps)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.1, 0.1, 0.1))


def run_bench(bench, tmp_path, monkeypatch, lammps=True, args=(), sizes=("--sizes", "1000,5000,20000",
              "--throughput-sizes", "5000,20000", "--scaling-sizes", "none"), code=0, on_measure=None):
    """main() on stand-ins (stand_ins). Runs at N = 1000 and 5000 take 100 s and 100*5**1.2 s
    (c*N**1.2); the 20000-disk run 3600 s on one thread, 2000 s on two (1.8x). Threads at 20000:
    two threads 1.5x one, each of two one-thread jobs at once 0.8x a lone one (a slowdown of
    1.25). The paper: 21 runs, 2 cores: 11 rounds of 3600 s * 1.25 = 4500 s: 13.75 h; 21
    core-hours alone. Returns the report, its csv and the stand-ins' calls in order."""
    calls = []
    stand_ins(monkeypatch, calls, lammps, on_measure)
    out = tmp_path / "out"
    assert bench.main([*sizes, "--out", str(out), *args]) == code
    return (out / "RESULTS.md").read_text(), pd.read_csv(out / "results.csv"), calls


def test_report_from_stand_in_measurements(bench, tmp_path, monkeypatch):
    md, res, calls = run_bench(bench, tmp_path, monkeypatch)
    for head in ("## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "## 6."):
        assert head in md
    assert "not quiet" not in md
    # 1: medians in millions of particle-steps per second per core, and the ratios
    assert "| 20000 | 20 | 1 | 2 | 5 | 20.0 | 10.0 | 4.0 |" in md
    ratio = res[res.section == "throughput_ratio"].set_index(["n", "variant"])["value"]
    assert ratio[(5000, "native/yade_exact")] == pytest.approx(20.0)
    assert ratio[(20000, "native/lammps")] == pytest.approx(4.0)
    # 2: YADE's own variants (steps/s at 5000: exact 200, stock 400, no moments 800) and the kr pass share
    assert "| 5000 | 200.0 | 400.0 | 800.0 | 0.50 | 0.50 | 40% |" in md
    # 3: threads at the largest size (steps/s: 1 thread 1000, 2 threads 1500, two jobs 800 each)
    assert "| 1000 | 1500 | 1.50 | 800 | 1600 | 0.80 |" in md
    # 4: peak RSS in MB by size, the real run's too
    assert "| native, 1 thread (loaded state, stepped) | 100 | 100 |" in md
    assert "| native, 2 threads (loaded state, stepped) | - | 110 |" in md
    assert "| the real protocol run (scripts/pack.py, native; threads: section 5) | 70 | 70 |" in md
    # 5: the runs' own records, the fit (p = 1.2 exactly) and the paper
    assert "p = 1.20" in md and "(1.00x the fit)" not in md
    fit = res[res.section == "time_fit"].set_index("variant")
    assert fit.loc["wall_exponent", "value"] == pytest.approx(1.2, rel=1e-9)
    assert fit.loc["wall_predicted", "wall"] == pytest.approx(100.0 * 20 ** 1.2, rel=1e-9)
    assert "| 20000 | compression_equilibrium | 80000 | 0.040 | NO |" in md
    assert "2.0% |" in md  # outside the engine
    paper = res[res.section == "paper"].set_index("variant")["value"]
    assert paper["rounds"] == 11
    assert paper["hours"] == pytest.approx(13.75, rel=1e-9)
    assert paper["core_hours"] == pytest.approx(21.0, rel=1e-9)
    assert "**13.8 h**" in md
    # or one 2-thread job at a time: 21 runs of 3600 s / 1.5 = 40 min: 14.0 h, slower here
    assert paper["hours_2threads_one_job"] == pytest.approx(14.0, rel=1e-9)
    assert "**14.0 h** (slower than two one-thread jobs at once)" in md
    # 6: the kr pass and the skins
    assert "1.50x faster" in md
    assert "YADE: collider Verlet distance" in md and "native: neighbour skin" in md


def test_a_whole_run_on_both_thread_counts_measures_the_speed_up(bench, tmp_path, monkeypatch):
    """--full-threads 2 --compare-threads 1: the full-size run on 2 threads (2000 s) and again on
    one (3600 s): 1.80x on the whole run, and the paper projected from the measured one-thread run
    (11 rounds of 3600 s * 1.25: 13.75 h) and from the measured 2-thread run (21 x 2000 s: 11.7 h)."""
    md, res, calls = run_bench(bench, tmp_path, monkeypatch, args=("--full-threads", "2", "--compare-threads", "1"))
    assert ("run", 20000, 2, "") in calls and ("run", 20000, 1, "-threads1") in calls
    assert "| 20000 | 2 | test |" in md and "| 20000 | 1 | test |" in md
    assert "**1.80x** measured on a whole run (section 3's settled packing: 1.50x)" in md
    assert "the same steps in every phase" in md
    assert "would take" not in md  # the one-thread time is measured, not projected
    time = res[res.section == "time"].set_index("variant")
    assert time.loc["threads2/threads1_whole_run", "value"] == pytest.approx(1.8)
    paper = res[res.section == "paper"].set_index("variant")["value"]
    assert paper["hours"] == pytest.approx(13.75, rel=1e-9)
    assert paper["hours_2threads_one_job"] == pytest.approx(21 * 2000 / 3600, rel=1e-9)
    assert "**11.7 h** (faster: threads beat two jobs at once here)" in md


@pytest.mark.parametrize("args", [["--compare-threads", "0"], ["--full-threads", "2", "--compare-threads", "2"]])
def test_compare_threads_must_be_another_count(args):
    with pytest.raises(SystemExit, match="--compare-threads"):
        plan.parse_args(args)


def test_variants_alternate_on_each_state(bench, tmp_path, monkeypatch):
    _, _, calls = run_bench(bench, tmp_path, monkeypatch)
    order = ["native", "yade_exact", "yade_stock", "yade_none", "lammps"]
    for n in (5000, 20000):
        seq = [c[0] for c in calls if len(c) == 3 and c[1] == n and c[2] == 1 and c[0] in order]
        assert seq[:15] == order * 3  # A B C D E, three times, before anything else at this size
    threads = [c for c in calls if c[0] == "together" or (len(c) == 3 and c[2] == 2)]
    assert len(threads) == 6  # three repetitions of (two threads, two jobs at once)


def test_report_without_lammps_says_so(bench, tmp_path, monkeypatch):
    md, res, calls = run_bench(bench, tmp_path, monkeypatch, lammps=False)
    assert "LAMMPS was not measured" in md
    assert "| 20000 | 20 | 1 | 2 | not measured | 20.0 | 10.0 | - |" in md
    assert not any(c[0] == "lammps" for c in calls)


def test_a_single_size_sitting_measures_each_tiled_packing_once(bench, tmp_path, monkeypatch):
    """`--sizes 5000 --throughput-sizes 5000 --reps 3`: section 7's default sizes are tiled from
    the one 5000-disk run, whose 1000- and 4000-disk tilings are both the run itself. That
    packing is measured once (no bytes per disk divided by zero added disks); the others are
    whole copies of it: 4 (20000 disks), 16, 56 and 210 copies. Each stand-in packing's RSS is
    100 MB and 1000 bytes per disk, so every larger one reports 1000 bytes per disk."""
    md, res, calls = run_bench(bench, tmp_path, monkeypatch,
                               sizes=("--sizes", "5000", "--throughput-sizes", "5000", "--reps", "3"))
    assert "failed" not in md and "not complete" not in md
    for head in ("## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "## 6.", "## 7."):
        assert head in md
    assert [c for c in calls if c[0] == "tile"] == [("tile", 5000, n) for n in (1000, 16000, 64000, 256000, 1024000)]
    tiled = [c[1] for c in calls if c[-1] == "tiled"]
    assert tiled == [n for n in (5000, 20000, 80000, 280000, 1050000) for _ in (1, 2)]  # 1 and 2 threads, once
    assert "| 5000 | 10000 | 20 | 15 | 1.50 | 105 | – |" in md
    for disks in (20000, 80000, 280000, 1050000):
        assert f"| {disks} | {2 * disks} | 20 | 15 | 1.50 | {(100e6 + 1000 * disks) / 1e6:.0f} | 1000 |" in md
    scaling = res[res.section == "scaling"]
    assert sorted(set(scaling.n)) == [1000, 16000, 64000, 256000, 1024000] and len(scaling) == 3 * 5
    assert "Wall time fitted" not in md  # one real run: nothing to fit


@pytest.mark.parametrize("fails, number, words", [
    (lambda spec: spec["options"].get("threads") == 2 and timing.BenchError("bench: worker died (exit 9)"),
     3, "bench: worker died (exit 9)"),
    (lambda spec: spec.get("what") == "kr_pass" and ZeroDivisionError("division by zero"),
     6, "ZeroDivisionError: division by zero")])
def test_a_failing_section_is_reported_and_the_others_kept(bench, tmp_path, monkeypatch, fails, number, words):
    def on_measure(spec):
        error = fails(spec)
        if error:
            raise error
    md, res, calls = run_bench(bench, tmp_path, monkeypatch, code=1, on_measure=on_measure)
    title = {3: "Threads", 6: "Faster, same physics"}[number]
    assert f"## {number}. {title}: failed" in md and words in md
    for k in {1, 2, 3, 4, 5, 6} - {number}:
        assert f"## {k}. " in md and f"## {k}. {title}: failed" not in md
    assert "The benchmark took" in md and "not complete" not in md  # the sitting went to its end
    failed = res[res.variant == "failed"]
    assert list(failed.section) == [{3: "threads", 6: "faster"}[number]] and words in failed.error.iloc[0]
    assert (res.section == "throughput").sum() > 0 and (res.section == "paper").sum() > 0
    if number == 3:  # the sections that read section 3's numbers go on without them
        assert "native, 2 threads (loaded state, stepped)" not in md
        assert "alone on one core)" in md and "Or one 2-thread job" not in md


def test_each_section_is_on_disk_before_the_next_is_measured_and_a_stopped_sitting_keeps_them(bench, tmp_path,
                                                                                                monkeypatch):
    out = tmp_path / "out"
    seen = []

    def on_measure(spec):
        report = out / "RESULTS.md"
        seen.append((spec.get("what") or spec["options"].get("threads"),
                     [k for k in range(1, 8) if report.exists() and f"## {k}. " in report.read_text()]))
        if spec.get("what") == "kr_pass":
            raise KeyboardInterrupt  # the sitting is stopped during section 6
    with pytest.raises(KeyboardInterrupt):
        run_bench(bench, tmp_path, monkeypatch, on_measure=on_measure)
    assert seen[0] == (1, [])  # nothing written before the first section is measured
    assert (2, [1, 2]) in seen  # section 3's measurements start with 1 and 2 on disk
    assert seen[-1] == ("kr_pass", [1, 2, 3, 4, 5])
    md = (out / "RESULTS.md").read_text()
    assert "**This report is not complete**: section 6 had not been measured" in md
    assert "The benchmark took" not in md
    res = pd.read_csv(out / "results.csv")
    assert set(res.section) >= {"throughput", "threads", "memory", "time", "paper"} and "faster" not in set(res.section)


def test_a_tiled_checkpoint_is_the_settled_state_mirrored_copy_by_copy(convert, tmp_path, monkeypatch):
    """Tiling (section 7): every copy holds the original's disks, shifted to its slot and
    mirrored across each seam (x, vx, the sense of rotation), with every contact and its
    history; stepping the tiled packing once gives each copy's disk contacts the original's
    normal forces wherever the seams do not reach (mirror symmetry of the law)."""
    from rollpack import engines
    from rollpack.engines.native import read_checkpoint
    try:
        engines.check_available("native")
    except engines.EngineUnavailable as e:
        pytest.skip(str(e))
    s = small_state()
    s["vx"], s["vy"], s["omega"] = np.zeros(3), np.zeros(3), np.zeros(3)
    s["radius"] = np.array([0.5e-3, 0.5e-3, 0.6e-3])
    s["y"] = np.array([0.5e-3, 0.5e-3, 1.4e-3])
    s["x"] = np.array([1.4e-3, 2.399e-3, 1.9e-3])  # the third disk presses on both
    src = str(tmp_path / "one.native.npz")
    eng = convert.build("native", s)
    eng.run(5)
    eng.save(src)
    assert convert.tile_layout(3, 12, 4e-3, 2e-3) == (1, 4)  # 4 copies, near square: 1 x 4 of 4 x 2 mm
    # whole copies: any size up to one copy's worth is the checkpoint itself
    assert convert.tiled_count(src, 12) == 12 and convert.tiled_count(src, 1) == convert.tiled_count(src, 3) == 3
    monkeypatch.setattr(convert, "tile_layout", lambda n, m, w, h: (2, 2))
    N = convert.tile_checkpoint(src, 12, str(tmp_path / "four.native.npz"))
    assert N == 12
    meta, one = read_checkpoint(src)
    _, four = read_checkpoint(str(tmp_path / "four.native.npz"))
    w, h = 4e-3, 2e-3
    b1, b4 = one["bodies"], four["bodies"]
    for q, (row, col) in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)]):
        sl = slice(3 * q, 3 * q + 3)
        x = (col + 1) * w - b1["x"] if col else b1["x"]
        y = (row + 1) * h - b1["y"] if row else b1["y"]
        assert np.allclose(b4["x"][sl], x, rtol=0, atol=1e-15) and np.allclose(b4["y"][sl], y, rtol=0, atol=1e-15)
        sign = -1.0 if (col + row) % 2 else 1.0
        assert np.array_equal(b4["theta"][sl], sign * b1["theta"])
    n_disk = int(np.sum(~np.asarray(one["contacts"]["is_wall"], bool)))
    assert int(np.sum(~np.asarray(four["contacts"]["is_wall"], bool))) == 4 * n_disk
    assert four["scalars"]["servos"] == []
    eng4 = engines.load("native", str(tmp_path / "four.native.npz"), convert.model(), convert.dynamics())
    eng.run(1)
    eng4.run(1)
    c1, c4 = eng.snapshot(contacts=True).contacts, eng4.snapshot(contacts=True).contacts
    # a step's forces come from the positions before it moves anything: every copy's disk
    # contacts carry the original's forces (to the roundoff of the mirrored coordinates)
    pair = lambda c, a, b: (np.asarray(c["id1"]) == a) & (np.asarray(c["id2"]) == b)  # noqa: E731
    for a, b in ((0, 2), (1, 2)):
        f = np.asarray(c1["fn"])[pair(c1, a, b)]
        assert len(f) == 1 and f[0] > 0
        for q in range(4):
            assert np.asarray(c4["fn"])[pair(c4, 3 * q + a, 3 * q + b)] == pytest.approx(f, rel=1e-6)
    with pytest.raises(ValueError, match="no native checkpoint"):
        convert.final_checkpoint(str(tmp_path))


def test_scaling_section_rates_and_bytes_per_disk(bench):
    """Section 7 from stand-in measurements: 1000 disks in 1 s for 1000 steps is 1 M
    particle-steps/s; 2 threads in 0.8 s is 0.625 M per core (1.25x one thread); RSS 100 MB at
    1000 disks and 1100 MB at 1,001,000 disks is 1000 bytes per added disk."""
    def res(n, steps, wall, threads, rss_mb):
        return dict(n=n, steps=steps, wall=wall, threads=threads, peak_rss_kb=rss_mb * 1e6 / 1024, contacts=n)
    sc = {1000: {"j1": [res(1000, 1000, 1.0, 1, 100)], "j2": [res(1000, 1000, 0.8, 2, 101)]},
          1001000: {"j1": [res(1001000, 1000, 1001.0, 1, 1100)], "j2": [res(1001000, 1000, 800.8, 2, 1101)]}}
    md, rows = sections.section_scaling(sc, 1000)
    text = "\n".join(md)
    assert "| 1000 | 1000 | 1 | 0.625 | 1.25 | 100 | – |" in text
    assert "| 1001000 | 1001000 | 1 | 0.625 | 1.25 | 1100 | 1000 |" in text
    assert sections.section_scaling({}, 1000) == ([], [])


# ------------------------------------------------------------------ two builds in lockstep

LOCKSTEP = os.path.join(ROOT, "bench", "lockstep.py")


@pytest.fixture(scope="module")
def lockstep():
    import lockstep as mod  # bench/ is on the test path (pytest.ini)
    return mod


def test_lockstep_ratio_is_per_round(lockstep):
    # B twice as fast as A in every round, while the machine itself slows down 3x between rounds:
    # the per-round ratio sees 2 throughout, the rates the machine's drift
    a = [0.2, 0.4, 0.6, 0.2, 0.6]
    b = [0.1, 0.2, 0.3, 0.1, 0.3]
    s = lockstep.summary(a, b, n_disks=1000, steps=100)
    assert s["ratio_median"] == pytest.approx(2.0) and s["ratio_q1"] == pytest.approx(2.0)
    assert s["a_fastest_mps"] == pytest.approx(1000 * 100 / 0.2 / 1e6)
    assert s["b_median_mps"] == pytest.approx(1000 * 100 / 0.2 / 1e6)  # the median round of B: 0.2 s
    s = lockstep.summary([1.0, 1.0, 1.0, 1.0], [1.0, 0.5, 2.0, 1.0], n_disks=10, steps=1)
    assert s["ratio_median"] == pytest.approx(1.0)
    assert s["ratio_q1"] < 1.0 < s["ratio_q3"]
    with pytest.raises(ValueError):
        lockstep.summary([1.0], [1.0], n_disks=1, steps=1)


def test_lockstep_refuses_bad_input_before_any_run(tmp_path):
    build = os.path.join(ROOT, "native", "build")
    for args, words in (([build, str(tmp_path / "none"), "x.npz"], "no build folder"),
                        ([build, build, str(tmp_path / "none.npz")], "no checkpoint"),
                        ([build, build, LOCKSTEP, "--rounds", "1"], "--rounds must be"),
                        ([build, build, LOCKSTEP, "--threads", "0"], "--threads >= 1")):
        r = subprocess.run(["/usr/bin/python3", LOCKSTEP, *args], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and words in r.stderr, (args, r.stderr)


def test_lockstep_steps_one_checkpoint_in_two_processes(tmp_path):
    from rollpack import engines
    from rollpack.model import ContactModel, Dynamics
    from rollpack.placement import place_disks
    x, y, r = place_disks(60, 0.01, 0.01, 0.474e-3, 1.423e-3, seed=3)
    e = engines.create("native", ContactModel.study(b=0.05, mu=0.36), Dynamics(dt=1e-6, gravity=50.0, damping=0.2))
    e.add_disks(x, y, r)
    for wall, pos in (("bottom", 0.0), ("left", 0.0), ("right", 0.01)):
        e.add_wall(wall, pos)
    e.start()
    e.run(100)
    ck = str(tmp_path / "heap.native.npz")
    e.save(ck)
    build = os.path.join(ROOT, "native", "build")
    for threads in (1, 2):
        out = subprocess.run(["/usr/bin/python3", LOCKSTEP, build, build, ck, "--rounds", "4", "--steps", "50", "--json",
                              "--threads", str(threads)], capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        s = json.loads(out.stdout.strip().splitlines()[-1])
        assert (s["n_disks"], s["rounds"], s["steps_per_round"], s["threads"]) == (60, 4, 50, threads)
        assert s["ratio_q1"] <= s["ratio_median"] <= s["ratio_q3"] and s["a_fastest_mps"] > 0
