"""The angle of repose (scenario=repose): a column deposited behind a gate on a
rough base of blocked disks collapses when the gate goes, and the slope of the heap's free surface
at rest is the angle. What is measured is checked on synthetic heaps of known slope (the angle
comes back, within its standard error, with the crest and the toe left out, and the standard error
is one); the parameters are refused before anything runs; the phases run on the stand-in and resume
mid-collapse; a small native heap comes to rest at a finite angle with every stray disk caught and
blocked, and resumes from a kill mid-collapse byte for byte; a 40-disk run is bit for bit the same
on the native engine and on YADE."""
import json
import math
import os
import subprocess

import numpy as np
import pandas as pd
import pytest

import runs
from postproc import repose as pr
from rollpack import params, protocol, scenarios
from rollpack.scenarios import packing, phases, repose
from rollpack.engines.native import read_checkpoint
from rollpack.runfolder import RunFolder
from runs import straight_run as straight, summary as read_summary

PHASES = ["fill", "fill_equilibrium", "collapse", "collapse_equilibrium"]
EXPORTS = ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "particles.vtk",
           "column/particles.csv", "column/contacts.csv", "column/walls.csv", "column/history.csv")
D_MIN, D_MAX = params.DEFAULTS["d_min"], params.DEFAULTS["d_max"]


# ------------------------------------------------------------------ synthetic heaps of known slope


def synthetic_heap(angle_deg, seed=0, height=0.04, roughness=0.0, plateau=0.0, tail=0.0):
    """Disks of the study's sizes forming a heap whose surface slopes at `angle_deg` from a crest
    `height` [m] above the base's top (mean 0) down to the base, against a wall at x = 0: one surface
    disk every d_max along x, its top on the line (plus uniform noise of +-roughness*d_max), a stack
    of disks under each down to the base, a flat top `plateau` [m] long before the slope (a truncated
    heap) and a tail of single disks on the base `tail` [m] long after it (disks rolled out at the
    toe). Returns (x, y, r) [m] and the slope's x range."""
    rng = np.random.default_rng(seed)
    slope = math.tan(math.radians(angle_deg))
    x_toe = plateau + height / slope
    xs = np.arange(0.5 * D_MAX, x_toe + tail, D_MAX)
    x, y, r = [], [], []
    for xc in xs:
        top = height - slope * max(xc - plateau, 0.0) + roughness * D_MAX * rng.uniform(-1, 1)
        rc = 0.5 * rng.uniform(D_MIN, D_MAX)
        if top < 2 * rc:  # the tail: one disk on the base
            top = 2 * rc
        while top - 2 * rc > -1e-12:
            x.append(xc), y.append(top - rc), r.append(rc)
            top -= 2 * rc
            rc = 0.5 * rng.uniform(D_MIN, D_MAX)
    return np.array(x), np.array(y), np.array(r), (plateau, x_toe)


@pytest.mark.parametrize("angle", [25.0, 33.0])
def test_a_smooth_synthetic_surface_gives_its_angle_back_exactly(angle):
    x, y, r, _ = synthetic_heap(angle)
    fit = pr.fit_slope(*pr.free_surface(x, y, r, D_MAX))
    assert fit["angle_deg"] == pytest.approx(angle, abs=1e-9)
    # (linregress takes its stderr from 1 - r^2, which rounds to ~1e-16 on a perfect line)
    assert fit["angle_stderr_deg"] < 1e-6 and np.count_nonzero(fit["used"]) > 20


@pytest.mark.parametrize("angle", [25.0, 33.0])
def test_a_rough_synthetic_surface_gives_its_angle_back_within_its_standard_error(angle):
    x, y, r, _ = synthetic_heap(angle, seed=1, roughness=0.25)
    fit = pr.fit_slope(*pr.free_surface(x, y, r, D_MAX))
    err = fit["angle_deg"] - angle
    assert abs(err) < 0.5 and abs(err) <= 2 * fit["angle_stderr_deg"], (fit["angle_deg"], fit["angle_stderr_deg"])
    assert 0 < fit["angle_stderr_deg"] < 0.5


def test_the_standard_error_is_the_scatter_of_the_angle_over_heaps():
    """Over 200 rough heaps of 33 deg, the fitted angles scatter by their standard error: the
    propagated se(s)/(1 + s^2) is honest, neither too small nor too large."""
    z = []
    for seed in range(200):
        x, y, r, _ = synthetic_heap(33.0, seed=seed, roughness=0.25)
        fit = pr.fit_slope(*pr.free_surface(x, y, r, D_MAX))
        z.append((fit["angle_deg"] - 33.0) / fit["angle_stderr_deg"])
    z = np.array(z)
    assert abs(np.mean(z)) < 0.25 and 0.8 < np.std(z) < 1.25, (np.mean(z), np.std(z))


def test_the_crest_and_the_toe_are_left_out_of_the_fit():
    """A truncated heap (the column's top survived: a flat crest) with a long tail of disks rolled
    out on the base: the fit keeps to the slope between them and gives its angle; a fit through
    every surface point would not."""
    x, y, r, (x0, x1) = synthetic_heap(30.0, seed=2, plateau=0.015, tail=0.05)
    xs, hs = pr.free_surface(x, y, r, D_MAX)
    fit = pr.fit_slope(xs, hs)
    assert fit["angle_deg"] == pytest.approx(30.0, abs=1e-9)
    used = fit["used"]
    assert np.all((xs[used] > x0) & (xs[used] < x1))
    assert np.all((hs[used] >= 0.15 * fit["crest_height"]) & (hs[used] <= 0.85 * fit["crest_height"]))
    assert np.any(xs < x0) and np.any(xs > x1)  # there were crest and tail points to leave out
    everything = pr.fit_slope(xs, hs, low=0.0, high=1.0)
    assert abs(everything["angle_deg"] - 30.0) > 3


def test_disks_that_rolled_out_alone_far_past_the_toe_are_not_part_of_the_slope():
    """A heap of 14 deg with a tail, and far out on the base, past an empty stretch, a stack of
    disks that rolled out alone, as high as the lower part of the window: the fit ends where the
    slope does (the first point below the window, or an empty column), so the stack is not a
    point of it and the angle is the heap's. Without that end, the stack alone pulls the line
    to a few degrees (a heap of results/repose did just that, at 3.9 deg)."""
    x, y, r, (x0, x1) = synthetic_heap(14.0, seed=4, height=0.02, tail=0.01)
    h_stack = 0.25 * 0.02  # inside the window: 15-85 % of the crest's height
    rs = 0.5 * D_MAX
    far = x1 + 0.12
    stack = [(far, rs + 2 * rs * k, rs) for k in range(int(h_stack / (2 * rs)) + 1)]
    xa = np.r_[x, [s[0] for s in stack]]
    ya = np.r_[y, [s[1] for s in stack]]
    ra = np.r_[r, [s[2] for s in stack]]
    xs, hs = pr.free_surface(xa, ya, ra, D_MAX)
    assert np.any((xs > far - D_MAX) & (hs >= 0.15 * 0.02))  # the stack is a surface point in the window
    for bin_width in (D_MAX, None):  # either end of the slope is enough
        fit = pr.fit_slope(xs, hs, bin_width=bin_width)
        assert fit["angle_deg"] == pytest.approx(14.0, abs=1e-9), bin_width
        assert not np.any(fit["used"] & (xs > x1)), bin_width


def test_analyze_measures_a_repose_folder_from_its_particles_and_summary(tmp_path):
    """postproc analyze on a folder that says scenario=repose: the heap's surface, not the
    packing's measures; the base and the caught disks are not the heap."""
    x, y, r, _ = synthetic_heap(28.0, seed=3, height=0.02)
    lay = repose.layout(params.validate(dict(scenario="repose", n=200)))
    base_y = lay["base_top"]
    # a caught disk high above the crest, past the base's end: left out, or it would be the crest
    x = np.concatenate([x, lay["x"], [lay["base_end_x"] + 1e-3]])
    y = np.concatenate([y + base_y, lay["y"], [0.1]])
    r = np.concatenate([r, lay["r"], [D_MAX / 2]])
    n_heap, n_base = len(x) - len(lay["r"]) - 1, len(lay["r"])
    ids = np.arange(len(x))
    pd.DataFrame(dict(id=ids, x=x, y=y, radius=r, mass=1.0, angle=0.0, vx=0.0, vy=0.0, omega=0.0)).to_csv(
        tmp_path / "particles.csv", index=False, float_format="%.17g")
    summary = dict(scenario="repose", width=0.05, height=0.02, d_max=D_MAX, b=0.1, mu=0.36, n=n_heap + 1, seed=3,
                   base_ids=list(range(n_heap, n_heap + n_base)), caught_ids=[len(x) - 1], converged=True)
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    r = subprocess.run([runs.PY, "-m", "postproc", "analyze", str(tmp_path)], capture_output=True, text=True,
                       cwd=runs.ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "repose angle" in r.stdout
    a = json.loads((tmp_path / "analysis.json").read_text())
    # the base's mean top is the heap's zero, so the heights are the synthetic heap's
    assert a["repose_angle_deg"] == pytest.approx(28.0, abs=1e-6)
    assert a["n_heap"] == n_heap and a["n_base"] == n_base and a["n_caught"] == 1
    assert a["repose_fit_points"] > 5 and a["crest_height"] == pytest.approx(0.02, abs=D_MAX)
    assert (tmp_path / "figures" / "heap.png").stat().st_size > 0


# ------------------------------------------------------------------ the parameters


def test_bad_parameters_are_refused_naming_them_before_anything_runs(tmp_path):
    with pytest.raises(params.ParameterError, match=r"base_length=0.05 \(0.05 m\) is too short .*"
                                                    r"column_width=-2.0 \(0.009782 m\).*needs 0.1207 m"):
        params.validate(dict(scenario="repose", n=200, base_length=0.05))
    with pytest.raises(params.ParameterError, match=r"base_length=-0.5 .* is too short .*column_width=0.02"):
        params.validate(dict(scenario="repose", n=200, column_width=0.02, base_length=-0.5))
    with pytest.raises(params.ParameterError, match=r"column_width=0.002 .* narrower than two of the largest"):
        params.validate(dict(scenario="repose", n=200, column_width=0.002))
    with pytest.raises(params.ParameterError, match=r"column_width=0.05 .* leaves the n=30 disks a column"):
        params.validate(dict(scenario="repose", n=30, column_width=0.05))
    for bad in ("column_width", "base_length"):
        with pytest.raises(params.ParameterError, match=rf"{bad}=0 must be nonzero"):
            params.validate({"scenario": "repose", bad: 0})
        with pytest.raises(params.ParameterError, match=rf"{bad}=0.3 is not read by scenario=packing "
                                                        rf"\(only by scenario=repose\)"):
            params.validate({bad: 0.3})
    with pytest.raises(params.ParameterError, match=r"method='isotropic' is not read by scenario=repose"):
        params.validate(dict(scenario="repose", method="isotropic"))
    # the base accepted is exactly the one that holds a heap of 10 deg: a hair shorter is refused
    g = repose.column_geometry(params.validate(dict(scenario="repose", n=200)))
    assert g["shortest_base"] == pytest.approx(g["width"] + g["height"] / math.tan(math.radians(10)))
    assert g["height"] == pytest.approx(2 * g["width"])  # the default column: twice as high as wide
    params.validate(dict(scenario="repose", n=200, base_length=g["shortest_base"]))
    with pytest.raises(params.ParameterError, match="too short"):
        params.validate(dict(scenario="repose", n=200, base_length=0.999 * g["shortest_base"]))
    assert params.row_name(dict(scenario="repose", n=200, b=0.1)) == "b=0.1_mu=0.36_n=200_seed=1_scenario=repose"
    # and from the command line: exit 2, nothing made
    out = tmp_path / "never"
    r = subprocess.run([runs.PY, os.path.join(runs.ROOT, "scripts", "run.py"), "scenario=repose", "n=200",
                        "base_length=0.05", f"out={out}"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "base_length=0.05 (0.05 m) is too short" in r.stderr, r.stderr
    assert "placed" not in r.stdout and not out.exists()


def test_the_layout_is_a_rough_base_with_a_gate_in_a_gap():
    p = params.validate(dict(scenario="repose", n=200, seed=4))
    lay, g = repose.layout(p), repose.column_geometry(p)
    x, y, r = lay["x"], lay["y"], lay["r"]
    assert np.all((r >= D_MIN / 2) & (r <= D_MAX / 2)) and np.array_equal(y, r)  # resting on y = 0
    gaps = (x[1:] - r[1:]) - (x[:-1] + r[:-1])
    assert np.all(gaps > 0) and np.all(gaps < 1e-9)  # side by side, never overlapping
    assert lay["base_end_x"] >= g["base_length"] > x[-1] - r[-1]
    # the gate lies in a gap, at or beyond the column's width, touching no base disk
    assert lay["gate_x"] >= g["width"] and np.all(np.abs(x - lay["gate_x"]) > r)
    assert lay["gate_x"] < g["width"] + D_MAX + 1e-9
    assert repose.layout(p)["x"].tobytes() == x.tobytes()  # a pure function of the parameters


# ------------------------------------------------------------------ the phases, on the stand-in


def test_repose_declares_its_phases():
    p = params.validate(dict(scenario="repose"))
    declared = scenarios.SCENARIOS["repose"].phases(p)
    assert [ph.name for ph in declared] == PHASES
    assert [ph.export for ph in declared if ph.export] == ["column"]
    assert [ph.name for ph in declared if ph.control] == ["collapse", "collapse_equilibrium"]
    none = scenarios.SCENARIOS["repose"].phases(params.validate(dict(scenario="repose", equilibrium="none")))
    assert [(ph.name, ph.export) for ph in none] == [("fill", "column"), ("collapse", None)]


def test_a_standin_run_goes_through_its_phases_and_resumes_mid_collapse_to_the_straight_run(tmp_path, monkeypatch):
    from test_phases import crash_then_resume, same_exports
    s = straight(tmp_path / "straight", scenario="repose")
    assert s["converged"] and s["finished"] and s["scenario"] == "repose" and set(s["phases"]) == set(PHASES)
    h = pd.read_csv(tmp_path / "straight" / "history.csv")
    assert list(dict.fromkeys(h["phase"])) == PHASES
    assert {"toe_x", "caught_disks"} <= set(h.columns) and h["sigma_v"].isna().all()
    col = read_summary(tmp_path / "straight" / "column")
    assert col["state"] == "column" and set(col["phases"]) == {"fill", "fill_equilibrium"}
    walls = pd.read_csv(tmp_path / "straight" / "column" / "walls.csv")["name"].tolist()
    assert walls == ["left", "right"]  # the gate stands while the column fills
    assert pd.read_csv(tmp_path / "straight" / "walls.csv")["name"].tolist() == ["left"]
    parts = pd.read_csv(tmp_path / "straight" / "particles.csv")
    assert len(parts) == s["n_heap"] + s["n_base"] and s["base_ids"] == list(range(30, 30 + s["n_base"]))
    crash_at = int(h["phase"].isin(PHASES[:2]).sum()) + 3  # three samples into the collapse
    state = crash_then_resume(tmp_path / "crashed", monkeypatch, crash_at, scenario="repose")
    assert state["phase"] == "collapse" and state["entered"] and "column" in state
    assert same_exports(tmp_path / "straight", tmp_path / "crashed", EXPORTS) == []


# ------------------------------------------------------------------ catching strays, native, in process


def test_a_disk_off_the_base_is_caught_where_it_is_and_counted(tmp_path):
    p = params.validate(dict(scenario="repose", n=30, dt=1e-6, b=0.1, out=str(tmp_path), progress_interval=1e9))
    folder = RunFolder(str(tmp_path))
    folder.lock()
    run = protocol.Protocol(p, folder)
    run.place()
    lay, eng = repose.layout(p), run.engine
    end = lay["base_end_x"]
    eng.set_disk(3, x=end + 2e-3, y=0.01, vx=0.3)  # beyond the far end, flying away
    eng.set_disk(5, x=0.3 * end, y=-1e-3, vy=-0.5)  # under the base
    eng.set_disk(7, x=0.6 * end, y=lay["base_top"] + D_MAX, vx=0.1)  # over the base: stays free
    run.state["phase"] = "collapse"
    repose.CatchStrays().apply(run)
    s = eng.snapshot()
    assert np.flatnonzero(s.bodies["blocked"][:30]).tolist() == [3, 5]
    eng.run(2000)
    after = eng.snapshot()
    for k in ("x", "y"):  # caught where they were, bit for bit, and at rest
        assert np.array_equal(after.bodies[k][[3, 5]], s.bodies[k][[3, 5]])
    for k in ("vx", "vy", "omega"):
        assert np.all(after.bodies[k][[3, 5]] == 0)
    assert after.bodies["x"][7] != s.bodies["x"][7]
    m = repose.heap_sample(run, after)
    assert m["caught_disks"] == 2
    summ = repose.heap_summary(run, m, after)
    assert summ["n_caught"] == 2 and summ["caught_ids"] == [3, 5] and not summ["heap_held"]
    folder._lock.close()


# ------------------------------------------------------------------ a small native heap


NATIVE = dict(scenario="repose", n=200)


@pytest.fixture(scope="module")
def native_heap(tmp_path_factory):
    """A 200-disk heap (tests/runs.SMALL otherwise: b = 0.1, mu = 0.36, seed 3, dt = 1e-6 s) on the
    native engine: straight, and killed at its second collapse sample (a checkpoint after every
    sample) then resumed."""
    d = tmp_path_factory.mktemp("heap")
    out = {k: str(d / k) for k in ("straight", "killed")}
    procs = dict(straight=runs.start(out["straight"], **NATIVE),
                 killed=runs.start(out["killed"], env=dict(ROLLPACK_KILL_AT="phase:collapse"),
                                   checkpoint_interval=1e-9, **NATIVE))
    assert runs.wait_all(procs) == dict(straight=0, killed=-9), open(out["straight"] + ".log").read()[-2000:]
    assert not os.path.exists(os.path.join(out["killed"], "summary.json"))
    assert runs.wait_all(dict(killed=runs.start(out["killed"], **NATIVE))) == dict(killed=0)
    assert "resumed from checkpoint" in open(out["killed"] + ".log").read()
    r = subprocess.run([runs.PY, "-m", "postproc", "analyze", out["straight"]], capture_output=True, text=True,
                       cwd=runs.ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    return out


def test_the_native_heap_comes_to_rest_at_a_finite_angle(native_heap):
    out = native_heap["straight"]
    s = read_summary(out)
    assert s["converged"] and set(s["phases"]) == set(PHASES)
    h = pd.read_csv(os.path.join(out, "history.csv"))
    last = h.iloc[-1]
    p = params.validate(dict(runs.SMALL, **NATIVE))
    # at rest in static equilibrium: still by the steady test, every disk's forces balanced
    assert last["phase"] == "collapse_equilibrium" and last["unbalanced_force"] < 0.01
    # the column collapsed: the gate's side spread out onto the base, and the heap is lower than the column
    assert s["runout"] > s["gate_x"] and s["heap_height"] < s["column_height"]
    assert s["column_height"] == pytest.approx(repose.column_geometry(p)["height"], rel=0.15)
    a = json.load(open(os.path.join(out, "analysis.json")))
    assert 5 < a["repose_angle_deg"] < 45 and 0 < a["repose_angle_stderr_deg"] < 5, a["repose_angle_deg"]
    assert a["repose_fit_points"] >= 5 and os.path.getsize(os.path.join(out, "figures", "heap.png")) > 0
    # the base never moved (read back exactly: the export writes 17 digits)
    parts = pd.read_csv(os.path.join(out, "particles.csv"), float_precision="round_trip").set_index("id")
    lay = repose.layout(p)
    base = parts.loc[s["base_ids"]]
    assert np.array_equal(base["x"].to_numpy(), lay["x"]) and np.array_equal(base["y"].to_numpy(), lay["y"])


def test_every_caught_native_disk_is_blocked_off_the_base(native_heap):
    out = native_heap["straight"]
    s = read_summary(out)
    h = pd.read_csv(os.path.join(out, "history.csv"))
    assert (np.diff(h["caught_disks"]) >= 0).all() and h["caught_disks"].iloc[-1] <= s["n_caught"]
    assert (h.loc[h["phase"].isin(PHASES[:2]), "caught_disks"] == 0).all()  # nothing leaves a walled column
    ckpt = sorted(f for f in os.listdir(os.path.join(out, "checkpoint")) if f.endswith(".native.npz"))[-1]
    blocked = read_checkpoint(os.path.join(out, "checkpoint", ckpt))[1]["bodies"]["blocked"]
    n = s["n_heap"]
    assert np.flatnonzero(blocked[:n]).tolist() == s["caught_ids"] and np.all(blocked[n:] == 7)
    parts = pd.read_csv(os.path.join(out, "particles.csv")).set_index("id")
    lay = repose.layout(params.validate(dict(runs.SMALL, **NATIVE)))
    c = parts.loc[s["caught_ids"]]
    assert np.all((c["vx"] == 0) & (c["vy"] == 0) & (c["omega"] == 0))
    # caught after a sample in which it was off the base: it is still at most a sample's flight from it
    assert np.all((c["x"] > lay["base_end_x"]) | (c["y"] < lay["base_lowest_centre"]))
    assert s["heap_held"] == (s["n_caught"] == 0 and s["toe_x"] < s["base_end_x"])


def test_the_native_heap_killed_mid_collapse_resumes_byte_for_byte(native_heap):
    from test_phases import same_exports
    assert same_exports(native_heap["straight"], native_heap["killed"], EXPORTS) == []
    a, b = (read_summary(native_heap[k]) for k in ("straight", "killed"))
    assert a["caught_ids"] == b["caught_ids"] and a["column_height"] == b["column_height"]


# ------------------------------------------------------------------ both engines


def test_a_repose_run_is_bit_for_bit_the_same_on_native_and_yade(tmp_path, monkeypatch):
    from test_methods_engines import contacts, run_on, twin_options
    twin_options(monkeypatch)
    nat, yad = (run_on(e, tmp_path / e, scenario="repose") for e in ("native", "yade"))
    for state in ("", "column"):
        for f in ("particles.csv", "walls.csv"):
            a, b = (open(os.path.join(d, state, f)).read() for d in (nat, yad))
            assert a == b, (state, f)
        assert contacts(nat, state).equals(contacts(yad, state)), state
    ha, hb = (pd.read_csv(os.path.join(d, "history.csv")) for d in (nat, yad))
    assert list(ha["phase"]) == list(hb["phase"]) and list(dict.fromkeys(ha["phase"])) == PHASES
    num = [c for c in ha.select_dtypes("number").columns if ha[c].notna().any()]
    np.testing.assert_allclose(hb[num].to_numpy(), ha[num].to_numpy(), rtol=1e-12, atol=1e-300)
    sa, sb = (runs.summary(d) for d in (nat, yad))
    assert sa["converged"] and sb["converged"] and sa["phases"] == sb["phases"]
    for k in ("heap_height", "toe_x", "caught_ids", "column_height"):
        assert sa[k] == sb[k], k


# ------------------------------------------------------------------ a sweep of heaps


def heap_folder(folder, angle, b, mu, seed, engine="native", damping=None):
    """A synthetic repose run folder whose heap slopes at `angle` degrees."""
    os.makedirs(folder, exist_ok=True)
    x, y, r, _ = synthetic_heap(angle, seed=seed, height=0.02)
    lay = repose.layout(params.validate(dict(scenario="repose", n=200)))
    x, y, r = (np.concatenate([a, lay[k]]) for a, k in ((x, "x"), (y + lay["base_top"], "y"), (r, "r")))
    n_heap = len(x) - len(lay["r"])
    pd.DataFrame(dict(id=np.arange(len(x)), x=x, y=y, radius=r, mass=1.0, angle=0.0, vx=0.0, vy=0.0,
                      omega=0.0)).to_csv(os.path.join(folder, "particles.csv"), index=False, float_format="%.17g")
    summary = dict(scenario="repose", state="final", width=0.05, height=0.02, d_max=D_MAX, b=b, mu=mu, n=n_heap,
                   seed=seed, base_ids=list(range(n_heap, len(x))), caught_ids=[], converged=True, engine=engine,
                   **({} if damping is None else dict(damping=damping)))
    with open(os.path.join(folder, "summary.json"), "w") as f:
        json.dump(summary, f)
    from postproc.__main__ import main as postproc_main
    assert postproc_main(["analyze", folder, "--no-figures"]) == 0


def test_a_sweep_of_heaps_reports_the_angle_against_b_beside_the_published_value(tmp_path):
    from postproc.__main__ import main as postproc_main
    for b, angle in ((0.0, 20.0), (0.05, 26.0), (0.1, 32.0)):
        for seed in (1, 2):
            heap_folder(str(tmp_path / f"b={b}_seed={seed}"), angle, b, 0.36, seed)
    heap_folder(str(tmp_path / "rigid"), 16.0, 0.0, 0.5, 1)
    assert postproc_main(["aggregate", str(tmp_path), "--no-run-figures"]) == 0
    g = pd.read_csv(tmp_path / "summary_grouped.csv")
    at = g[g["mu"] == 0.36].sort_values("b")
    np.testing.assert_allclose(at["repose_angle_deg_mean"], [20.0, 26.0, 32.0], atol=1e-6)
    md = (tmp_path / "comparison.md").read_text()
    assert "yes — slope d/db per μ" in md  # 120 degrees per unit b
    assert "about 15° for a heap (Deboeuf et al., Powders & Grains 2005); ours 16.0°" in md
    assert (tmp_path / "figures" / "repose_vs_b.png").stat().st_size > 0


def test_compare_engines_sets_the_angles_of_two_engines_side_by_side(tmp_path):
    from postproc.compare_engines import compare
    for engine, angles in (("native", (20.0, 22.0)), ("yade", (21.0, 23.0))):
        for seed, angle in zip((1, 2), angles):
            heap_folder(str(tmp_path / f"{engine}-{seed}"), angle, 0.1, 0.36, seed, engine=engine)
    rows, table = compare(tmp_path)
    assert [r["measure"] for r in rows] == ["repose_angle_deg"] and "angle of repose" in table
    assert rows[0]["difference"] == pytest.approx(-1.0, abs=1e-6) and rows[0]["se"] == pytest.approx(2 ** 0.5, rel=1e-6)


def test_a_folder_of_heaps_and_packings_is_listed_not_misreported(tmp_path):
    import synthetic
    from postproc.__main__ import main as postproc_main
    heap_folder(str(tmp_path / "heap"), 25.0, 0.1, 0.36, 1)
    synthetic.write_run(tmp_path / "packing", b=0.1, mu=0.36, seed=1, nx=10, ny=10)
    assert postproc_main(["aggregate", str(tmp_path), "--no-run-figures"]) == 0
    assert "several scenarios (packing, repose)" in (tmp_path / "comparison.md").read_text()
    assert len(pd.read_csv(tmp_path / "summary.csv")) == 2


def test_a_sweep_of_heaps_at_several_dampings_is_grouped_by_it_and_extrapolated_to_none(tmp_path):
    from postproc.__main__ import main as postproc_main
    # an angle that falls by 60 deg per unit damping from 15 deg at none, at two points
    for mu, b, a0 in ((0.5, 0.0, 15.0), (0.08, 0.0, 10.0)):
        for d in (0.2, 0.1, 0.05, 0.02):
            for seed in (1, 2):
                heap_folder(str(tmp_path / f"mu={mu}_d={d}_s={seed}"), a0 + 60 * d, b, mu, seed, damping=d)
    assert postproc_main(["aggregate", str(tmp_path), "--no-run-figures"]) == 0
    g = pd.read_csv(tmp_path / "summary_grouped.csv")
    assert len(g) == 8 and set(g["damping"]) == {0.2, 0.1, 0.05, 0.02}
    at = g[g["mu"] == 0.5].sort_values("damping")
    np.testing.assert_allclose(at["repose_angle_deg_mean"], [16.2, 18.0, 21.0, 27.0], atol=1e-6)
    md = (tmp_path / "comparison.md").read_text()
    assert "How the angle depends on the damping" in md and "| 0.5 | 0 | 8 | +60.0" in md and "| 15.0 ± 0.0 |" in md
    assert "damping 0.02: 16.2°" in md  # beside the published 15 deg, at each damping
    assert (tmp_path / "figures" / "repose_vs_damping.png").stat().st_size > 0
    # one damping throughout: grouped by (mu, b) alone, the damping named
    one = tmp_path / "one"
    heap_folder(str(one / "a"), 20.0, 0.0, 0.36, 1, damping=0.02)
    heap_folder(str(one / "b"), 22.0, 0.05, 0.36, 1, damping=0.02)
    assert postproc_main(["aggregate", str(one), "--no-run-figures"]) == 0
    assert "local damping 0.02" in (one / "comparison.md").read_text()
    assert (one / "figures" / "repose_vs_b.png").exists()


def test_comparison_tells_heaps_that_reached_the_base_end_from_runaway_disks():
    """A heap whose toe reached the base's end is a lower bound; one that stands short of it and
    only lost a rolled-off disk or two is measured whole: comparison.md counts the two apart."""
    from postproc import heaps
    cases = {  # run: (toe_x, n_caught, heap_held), the base ending at 0.4 m
        "held": (0.30, 0, True), "runaway": (0.31, 2, False), "reached": (0.40, 5, False)}
    runs = pd.DataFrame([{"run": k, "b": 0.0, "mu": 0.5, "seed": i, "n": 1000, "error": "", "damping": 0.02,
                          "base_end_x": 0.4} for i, k in enumerate(cases)])
    analyses = {k: {"repose_angle_deg": 18.0 + i, "repose_angle_stderr_deg": 0.3, "toe_x": toe, "n_caught": c,
                    "heap_held": held} for i, (k, (toe, c, held)) in enumerate(cases.items())}
    t = heaps.heap_runs(runs, analyses)
    md = heaps.markdown(t, heaps.grouped(t))
    assert "1 heaps reached the base's end: their angles are lower bounds." in md
    assert "1 heaps stood short of the base's end but lost 2 disks that rolled off it" in md
