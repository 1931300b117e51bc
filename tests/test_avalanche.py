"""The avalanche angle of a tilted box (scenario=avalanche): a flat
layer on a rough base between two walls, under gravity turned by the tilt, until its surface's angle
falls. What is measured is checked on synthetic histories and layers of known angles (the steepest
angle and the tilt it stood at, the rest angle of a surface of known slope in a tilted box, the
surface of a flat layer at zero); the parameters are refused before anything runs; the phases run
on the stand-in and resume mid-tilt to the straight run; on the native engine the tilted gravity
turns as declared, a flat layer's surface turns with the box while it holds, and a run killed
mid-tilt resumes byte for byte; and a short tilted run is bit for bit the same on native and YADE.
(The seam's tilted gravity itself: tests/test_seam.py.)"""
import json
import math
import os

import numpy as np
import pandas as pd
import pytest

import runs
from postproc import avalanche as pa
from rollpack import params, scenarios
from rollpack.scenarios import avalanche, packing, phases
from runs import straight_run as straight, summary as read_summary

PHASES = ["fill", "fill_equilibrium", "tilt", "avalanche", "avalanche_equilibrium"]
EXPORTS = ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "particles.vtk",
           "layer/particles.csv", "layer/contacts.csv", "layer/walls.csv", "layer/history.csv")
D_MIN, D_MAX = params.DEFAULTS["d_min"], params.DEFAULTS["d_max"]


# ------------------------------------------------------------------ synthetic layers and histories


def synthetic_layer(box_slope_deg, width=0.06, depth=0.012, seed=0, roughness=0.0):
    """Disks of the study's largest size stacked in columns of d_max across a box `width` [m] wide,
    the top of each column on the line y = depth + tan(box_slope_deg)*(x - width/2) (plus uniform
    noise of +-roughness*d_max): a surface rising towards +x at box_slope_deg in the box's frame."""
    rng = np.random.default_rng(seed)
    r = 0.5 * D_MAX
    xs, ys = [], []
    s = math.tan(math.radians(box_slope_deg))
    for k in range(int(width / D_MAX)):
        x = (k + 0.5) * D_MAX
        top = depth + s * (x - width / 2) + roughness * D_MAX * rng.uniform(-1, 1)
        for y in np.arange(top - r, 0.0, -2 * r):
            xs.append(x)
            ys.append(y)
    return np.array(xs), np.array(ys), np.full(len(xs), r)


def layer_folder(folder, rest_deg, tilt_deg, b=0.0, mu=0.5, seed=1, steepest=None, engine="native"):
    """A synthetic avalanche run folder: a layer at rest in a box tilted by `tilt_deg`, whose surface
    is at `rest_deg` to the horizontal, and a history whose surface angle follows the tilt up to
    `steepest` (default tilt_deg + 2) then falls."""
    os.makedirs(folder, exist_ok=True)
    width = 0.06
    x, y, r = synthetic_layer(tilt_deg - rest_deg, width=width, seed=seed)
    n = len(x)
    base_x = np.arange(0.5 * D_MAX, width, D_MAX)
    x, y, r = np.concatenate([x, base_x]), np.concatenate([y, np.full(len(base_x), -0.5 * D_MAX)]), \
        np.concatenate([r, np.full(len(base_x), 0.5 * D_MAX)])
    pd.DataFrame(dict(id=np.arange(len(x)), x=x, y=y, radius=r, mass=1.0, angle=0.0, vx=0.0, vy=0.0, omega=0.0)).to_csv(
        os.path.join(folder, "particles.csv"), index=False, float_format="%.17g")
    steepest = tilt_deg + 2 if steepest is None else steepest
    tilt = np.linspace(0, steepest + 1.5, 200)
    surface = np.where(tilt <= steepest, tilt, steepest - 3 * (tilt - steepest))
    pd.DataFrame(dict(step=np.arange(200), time=tilt / 10, phase="tilt", tilt_deg=tilt, surface_angle_deg=surface,
                      kinetic_energy=0.0)).to_csv(os.path.join(folder, "history.csv"), index=False)
    summary = dict(scenario="avalanche", state="final", d_max=D_MAX, box_width=width, base_ids=list(range(n, len(x))),
                   n_layer=n, n=n, b=b, mu=mu, seed=seed, tilt_deg=tilt_deg, avalanche_drop=1.0, tilt_rate=10.0,
                   layer_height=0.012, base_top_y=0.0, converged=True, engine=engine)
    with open(os.path.join(folder, "summary.json"), "w") as f:
        json.dump(summary, f)
    from postproc.__main__ import main as postproc_main
    assert postproc_main(["analyze", folder, "--no-figures"]) == 0
    return json.load(open(os.path.join(folder, "analysis.json")))


@pytest.mark.parametrize("rest, tilt", [(15.0, 21.0), (22.0, 30.0), (30.0, 28.0)])
def test_the_rest_angle_of_a_surface_of_known_slope_in_a_tilted_box_comes_back(tmp_path, rest, tilt):
    a = layer_folder(str(tmp_path / "run"), rest, tilt)
    # the columns' tops lie on the line: the fit is exact to rounding
    assert a["rest_angle_deg"] == pytest.approx(rest, abs=1e-6) and a["rest_angle_stderr_deg"] < 1e-6
    assert a["final_tilt_deg"] == tilt and a["surface_slope_box_deg"] == pytest.approx(tilt - rest, abs=1e-6)
    # the points next to the walls are left out
    xs, used = np.array(a["surface"]["x"]), np.array(a["surface"]["used"]) > 0
    assert xs[used].min() >= pa.WALL_MARGIN * 0.06 and xs[used].max() <= (1 - pa.WALL_MARGIN) * 0.06
    assert a["rest_fit_points"] == used.sum() > 30


def test_a_rough_surface_gives_its_rest_angle_within_its_standard_error(tmp_path):
    xs, ys, r = synthetic_layer(-6.0, roughness=0.4, seed=4)
    base = pd.DataFrame(dict(id=[], x=[], y=[], radius=[]))
    got = []
    for seed in range(12):
        xs, ys, r = synthetic_layer(-6.0, roughness=0.4, seed=seed)
        pts = pd.concat([pd.DataFrame(dict(id=np.arange(len(xs)), x=xs, y=ys, radius=r)), base])
        xsurf, top = pa.free_surface(pts["x"], pts["y"], pts["radius"], D_MAX, x0=0.0)
        got.append(pa.surface_fit(xsurf, top, 0.006, 0.054))
    angles = np.array([g["angle_deg"] for g in got])
    ses = np.array([g["angle_stderr_deg"] for g in got])
    assert abs(angles.mean() - -6.0) < 3 * angles.std(ddof=1) / math.sqrt(len(angles))
    # each fit's standard error is the scatter of the angle over surfaces (within a factor 1.6)
    assert 1 / 1.6 < angles.std(ddof=1) / ses.mean() < 1.6


def test_the_avalanche_angle_is_the_steepest_the_surface_stood_and_its_tilt(tmp_path):
    a = layer_folder(str(tmp_path / "run"), 18.0, 22.0, steepest=24.5)
    assert a["avalanche_angle_deg"] == pytest.approx(24.5, abs=0.1) and a["avalanched"]
    assert a["avalanche_tilt_deg"] == pytest.approx(24.5, abs=0.1)
    assert a["avalanche_trigger_deg"] == pytest.approx(26.0, abs=1e-9)
    assert a["avalanche_drop_deg"] == pytest.approx(24.5 - 18.0, abs=0.1)
    # a layer that creeps stands below its tilt: the angle is the surface's, not the box's
    h = pd.DataFrame(dict(phase="tilt", time=np.arange(5.0), tilt_deg=[0, 10, 20, 30, 31],
                          surface_angle_deg=[0, 9, 17, 24, 22]))
    o = pa.onset(h, drop=1.0)
    assert o["avalanche_angle_deg"] == 24 and o["avalanche_tilt_deg"] == 30 and o["avalanched"]
    assert not pa.onset(h.iloc[:4], drop=1.0)["avalanched"]  # timed out before the angle fell


def test_the_run_s_surface_angle_follows_the_tilt_of_a_flat_layer_and_reads_a_slope_back():
    p = params.validate(dict(scenario="avalanche", n=600))
    lay = avalanche.layout(p)

    class Run:  # what surface_angle reads of a run
        pass
    run = Run()
    run.p, run.geometry = p, lay
    width = lay["right_x"]
    for box_slope, tilt in ((0.0, 0.0), (0.0, 17.0), (-5.0, 12.0), (4.0, 30.0)):
        x, y, r = synthetic_layer(box_slope, width=width, depth=0.01)
        n = len(x)
        run.p = dict(p, n=n)
        t = math.radians(tilt)
        from rollpack.snapshot import Snapshot
        s = Snapshot(0, 0.0, dict(id=np.arange(n), x=x, y=y, radius=r, blocked=np.zeros(n, dtype=bool)), {}, None,
                     9.81 * math.cos(t), 9.81 * math.sin(t))
        assert avalanche.tilt_deg(s) == pytest.approx(tilt, abs=1e-12)
        assert avalanche.surface_angle(run, s) == pytest.approx(tilt - box_slope, abs=0.05)


# ------------------------------------------------------------------ parameters and declarations


@pytest.mark.parametrize("given, named", [
    (dict(tilt_rate=0), "tilt_rate"), (dict(tilt_rate=-3), "tilt_rate"), (dict(tilt_rate=5.0), "tilt_rate"),
    (dict(layer_aspect=0), "layer_aspect"), (dict(avalanche_drop=0), "avalanche_drop"),
    (dict(layer_aspect=400.0, n=200), "layer_aspect"), (dict(n=50, layer_aspect=40.0), "layer_aspect"),
])
def test_bad_parameters_are_refused_naming_them(given, named):
    with pytest.raises(params.ParameterError, match=named):
        params.validate(dict(scenario="avalanche", **given))


def test_a_bad_tilt_rate_is_refused_from_the_command_line_before_anything_runs(tmp_path):
    import subprocess
    out = tmp_path / "never"
    r = subprocess.run([runs.PY, os.path.join(runs.ROOT, "scripts", "run.py"), "scenario=avalanche", "tilt_rate=-1",
                        f"out={out}"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "tilt_rate=-1" in r.stderr, r.stderr
    assert "placed" not in r.stdout and not out.exists()


def test_avalanche_parameters_are_refused_in_another_scenario():
    with pytest.raises(params.ParameterError, match="tilt_rate.*scenario=avalanche"):
        params.validate(dict(scenario="packing", tilt_rate=5.0))


def test_avalanche_declares_its_phases():
    p = params.validate(dict(scenario="avalanche"))
    declared = scenarios.SCENARIOS["avalanche"].phases(p)
    assert [ph.name for ph in declared] == PHASES
    assert [ph.export for ph in declared if ph.export] == ["layer"]
    tilt = declared[2]
    assert not tilt.needs_steady and [type(c).__name__ for c in tilt.control] == ["TiltGravity"]
    none = scenarios.SCENARIOS["avalanche"].phases(params.validate(dict(scenario="avalanche", equilibrium="none")))
    assert [(ph.name, ph.export) for ph in none] == [("fill", "layer"), ("tilt", None), ("avalanche", None)]


def test_the_layout_is_a_rough_base_across_the_whole_floor():
    p = params.validate(dict(scenario="avalanche", n=1000))
    lay, g = avalanche.layout(p), avalanche.layer_geometry(p)
    gaps = (lay["x"][1:] - lay["r"][1:]) - (lay["x"][:-1] + lay["r"][:-1])
    assert np.all(gaps > 0) and np.all(gaps < 1e-9)  # side by side, never touching, no disk passes
    assert lay["x"][0] - lay["r"][0] > 0 and lay["right_x"] > lay["x"][-1] + lay["r"][-1]  # clear of both walls
    assert g["width"] <= lay["right_x"] < g["width"] + D_MAX + 1e-12
    assert g["width"] / g["height"] == pytest.approx(p["layer_aspect"])
    assert np.all((D_MIN <= 2 * lay["r"]) & (2 * lay["r"] <= D_MAX))


# ------------------------------------------------------------------ the stand-in: phases, controls, resume


def test_a_standin_run_tilts_as_declared_and_resumes_mid_tilt_to_the_straight_run(tmp_path, monkeypatch):
    from test_phases import crash_then_resume, same_exports
    kw = dict(scenario="avalanche", n=70, tilt_rate=500.0, max_phase_time=0.1, layer_aspect=2.0)
    s = straight(tmp_path / "straight", **kw)
    assert s["finished"] and s["scenario"] == "avalanche" and set(s["phases"]) == set(PHASES)
    h = pd.read_csv(tmp_path / "straight" / "history.csv")
    assert list(dict.fromkeys(h["phase"])) == PHASES
    t = h[h["phase"] == "tilt"]
    # the tilt grows at tilt_rate with the phase's time, set after each sample for the next
    t0 = s["phases"]["fill"]["time"] + s["phases"]["fill_equilibrium"]["time"]
    np.testing.assert_allclose(t["tilt_deg"].to_numpy()[1:], 500.0 * (t["time"].to_numpy()[:-1] - t0), atol=1e-9)
    # the stand-in never flows, so its tilt times out, and the tilt is held after it
    assert not s["phases"]["tilt"]["converged"]
    held = h[h["phase"].isin(["avalanche", "avalanche_equilibrium"])]["tilt_deg"]
    assert held.nunique() == 1 and held.iloc[0] == pytest.approx(s["tilt_deg"])
    layer = read_summary(tmp_path / "straight" / "layer")
    assert layer["state"] == "layer" and layer["tilt_deg"] == 0.0
    crash_at = int(h["phase"].isin(PHASES[:2]).sum()) + 4  # four samples into the tilt
    state = crash_then_resume(tmp_path / "crashed", monkeypatch, crash_at, **kw)
    assert state["phase"] == "tilt" and state["entered"] and "layer" in state
    assert same_exports(tmp_path / "straight", tmp_path / "crashed", EXPORTS) == []


# ------------------------------------------------------------------ a small native layer, and both engines


NATIVE = dict(scenario="avalanche", n=150, b=0.0, mu=0.5, tilt_rate=45.0, max_phase_time=1.0)


@pytest.fixture(scope="module")
def native_layer(tmp_path_factory):
    """A 150-disk layer (tests/runs.SMALL otherwise: seed 3, dt = 1e-6 s; b = 0, mu = 0.5) tilted at
    45 deg/s on the native engine: straight, and killed in its tilt (a checkpoint after every sample)
    then resumed."""
    import subprocess
    d = tmp_path_factory.mktemp("layer")
    out = {k: str(d / k) for k in ("straight", "killed")}
    procs = dict(straight=runs.start(out["straight"], **NATIVE),
                 killed=runs.start(out["killed"], env=dict(ROLLPACK_KILL_AT="phase:tilt"),
                                   checkpoint_interval=1e-9, **NATIVE))
    assert runs.wait_all(procs) == dict(straight=0, killed=-9), open(out["straight"] + ".log").read()[-2000:]
    assert runs.wait_all(dict(killed=runs.start(out["killed"], **NATIVE))) == dict(killed=0)
    assert "resumed from checkpoint" in open(out["killed"] + ".log").read()
    r = subprocess.run([runs.PY, "-m", "postproc", "analyze", out["straight"]], capture_output=True, text=True,
                       cwd=runs.ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    return out


def test_a_native_layer_turns_with_the_box_then_is_measured_at_rest(native_layer):
    out = native_layer["straight"]
    s = read_summary(out)
    assert set(s["phases"]) == set(PHASES) and s["finished"]
    h = pd.read_csv(os.path.join(out, "history.csv"))
    t = h[h["phase"] == "tilt"]
    # gravity turned as declared, and a flat frictional layer holds a small tilt: its surface turns with the box
    assert t["tilt_deg"].is_monotonic_increasing and t["tilt_deg"].iloc[-1] > 10
    small = t[t["tilt_deg"] < 8]
    assert len(small) > 20 and np.all(np.abs(small["surface_angle_deg"] - small["tilt_deg"]) < 1.5)
    assert abs(t["surface_angle_deg"].iloc[0]) < 2  # deposited flat
    a = json.load(open(os.path.join(out, "analysis.json")))
    assert abs(a["initial_surface_deg"]) < 3 and math.isfinite(a["rest_angle_deg"])
    assert a["avalanche_angle_deg"] == pytest.approx(t["surface_angle_deg"].max())
    assert os.path.getsize(os.path.join(out, "figures", "avalanche.png")) > 0
    # near static equilibrium at the end (150 disks' Z flickers by a contact, 0.013, and may keep the steady
    # test waiting past max_phase_time), the base unmoved
    assert h["phase"].iloc[-1] == "avalanche_equilibrium" and h["unbalanced_force"].iloc[-1] < 0.1
    parts = pd.read_csv(os.path.join(out, "particles.csv"), float_precision="round_trip").set_index("id")
    lay = avalanche.layout(params.validate(dict(runs.SMALL, **NATIVE)))
    base = parts.loc[s["base_ids"]]
    assert np.array_equal(base["x"].to_numpy(), lay["x"]) and np.array_equal(base["y"].to_numpy(), lay["y"])


def test_the_native_layer_killed_mid_tilt_resumes_byte_for_byte(native_layer):
    from test_phases import same_exports
    assert same_exports(native_layer["straight"], native_layer["killed"], EXPORTS) == []
    a, b = (read_summary(native_layer[k]) for k in ("straight", "killed"))
    assert a["tilt_deg"] == b["tilt_deg"] and a["layer_height"] == b["layer_height"]


def test_a_tilted_run_is_bit_for_bit_the_same_on_native_and_yade(tmp_path, monkeypatch):
    from test_methods_engines import contacts, run_on, twin_options
    twin_options(monkeypatch)
    kw = dict(scenario="avalanche", n=70, tilt_rate=400.0, max_phase_time=0.12, layer_aspect=2.0)
    nat, yad = (run_on(e, tmp_path / e, **kw) for e in ("native", "yade"))
    for state in ("", "layer"):
        for f in ("particles.csv", "walls.csv"):
            a, b = (open(os.path.join(d, state, f)).read() for d in (nat, yad))
            assert a == b, (state, f)
        assert contacts(nat, state).equals(contacts(yad, state)), state
    ha, hb = (pd.read_csv(os.path.join(d, "history.csv")) for d in (nat, yad))
    assert list(ha["phase"]) == list(hb["phase"]) and "tilt" in set(ha["phase"])
    assert ha["tilt_deg"].max() > 10  # the tilt was at work
    num = [c for c in ha.select_dtypes("number").columns if ha[c].notna().any()]
    np.testing.assert_allclose(hb[num].to_numpy(), ha[num].to_numpy(), rtol=1e-12, atol=1e-300)


def test_a_sweep_of_tilted_boxes_reports_both_angles_against_b_beside_the_published_value(tmp_path):
    from postproc.__main__ import main as postproc_main
    for b, (rest, steepest) in ((0.0, (18.0, 23.0)), (0.05, (22.0, 27.0)), (0.1, (26.0, 31.0))):
        for seed in (1, 2):
            layer_folder(str(tmp_path / f"b={b}_seed={seed}"), rest, steepest - 1, b=b, mu=0.36, seed=seed,
                         steepest=steepest)
    layer_folder(str(tmp_path / "rigid"), 15.0, 20.0, b=0.0, mu=0.5, steepest=21.5)
    assert postproc_main(["aggregate", str(tmp_path), "--no-run-figures"]) == 0
    g = pd.read_csv(tmp_path / "summary_grouped.csv")
    at = g[g["mu"] == 0.36].sort_values("b")
    np.testing.assert_allclose(at["rest_angle_deg_mean"], [18.0, 22.0, 26.0], atol=1e-6)
    np.testing.assert_allclose(at["avalanche_angle_deg_mean"], [23.0, 27.0, 31.0], atol=0.1)
    md = (tmp_path / "comparison.md").read_text()
    assert "Does the avalanche angle grow with b?" in md and "about 21°" in md and "ours 21.5" in md
    assert (tmp_path / "figures" / "avalanche_vs_b.png").stat().st_size > 0
