"""packing's method=pluviation: the placement parked as a blocked reservoir,
released lowest disk first at pluviation_rate [kg/(m*s)] per metre of box width, then the
oedometric loading of method=deposition. The parameters and their refusals, the phases on the
stand-in, and small native runs: the release follows the rate exactly, a rate too high to resolve
is deposition byte for byte, and a run killed mid-rain resumes to the straight run byte for byte."""
import os

import numpy as np
import pandas as pd
import pytest

import runs
from rollpack import params, protocol, scenarios
from rollpack.scenarios import packing, phases
from rollpack.placement import number_by_column, place_disks
from rollpack.runfolder import RunFolder
from runs import standin_params as run_params, straight_run as straight, summary as read_summary

PLUV_PHASES = ["pluviation", "deposition_equilibrium", "compression", "compression_equilibrium"]
EXPORTS = ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "particles.vtk",
           "deposited/particles.csv", "deposited/contacts.csv", "deposited/walls.csv", "deposited/history.csv")


def expected_blocked(p: dict, times) -> np.ndarray:
    """How many disks are still parked at each sample time [s] of the pluviation phase, from the
    placement alone: the sample at t follows the release made one sample earlier, which let go every
    disk (lowest bottom first) whose mass released before it is at most rate*width*t."""
    width, height = params.box_size(p["n"])
    x, y, r = place_disks(p["n"], width, height, p["d_min"], p["d_max"], p["seed"])
    x, y, r = number_by_column(x, y, r, 2 * p["d_max"])
    ids = np.arange(p["n"])
    order = ids[np.lexsort((ids, y - r))]
    mass = p["areal_density"] * np.pi * r[order] ** 2
    before = np.cumsum(mass) - mass
    return np.array([p["n"] - np.count_nonzero(before <= p["pluviation_rate"] * width * t) for t in times])


# ------------------------------------------------------------------ the parameters


def test_bad_rates_are_refused_naming_them_before_anything_runs():
    for bad in (0, -150.0):
        with pytest.raises(params.ParameterError, match=rf"pluviation_rate={bad!r} must be > 0"):
            params.validate(dict(method="pluviation", pluviation_rate=bad))
    with pytest.raises(params.ParameterError, match=r"pluviation_rate=300.0 is not read by method=deposition"):
        params.validate(dict(pluviation_rate=300.0))
    with pytest.raises(params.ParameterError, match=r"pluviation_rate=300.0 is not read by method=isotropic"):
        params.validate(dict(method="isotropic", pluviation_rate=300.0))
    # a rate so slow that the rain outlasts max_phase_time would end the phase unconverged: refused
    with pytest.raises(params.ParameterError, match=r"pluviation_rate=15.0 rains the 2000 disks in 3.79 s.*"
                                                    r"max_phase_time=3.8"):
        params.validate(dict(method="pluviation", pluviation_rate=15.0, n=2000, max_phase_time=3.8))
    assert params.row_name(dict(b=0.1, method="pluviation", pluviation_rate=50.0)) == \
        "b=0.1_mu=0.36_n=19186_seed=1_method=pluviation_pluviation_rate=50.0"


def test_the_rain_time_is_the_mass_over_the_flux():
    p = params.validate(dict(method="pluviation", n=2000))
    width = params.box_size(2000)[0]
    mass = 2000 * p["areal_density"] * np.pi * np.mean(np.random.default_rng(0).uniform(
        p["d_min"], p["d_max"], 1_000_000) ** 2) / 4
    assert packing.release_time(p) == pytest.approx(mass / (p["pluviation_rate"] * width), rel=2e-3)


# ------------------------------------------------------------------ the phases, on the stand-in


def test_pluviation_declares_its_phases():
    p = params.validate(dict(method="pluviation"))
    declared = packing.PACKING.phases(p)
    assert [ph.name for ph in declared] == PLUV_PHASES
    assert [ph.export for ph in declared if ph.export] == ["deposited"]
    assert [ph.name for ph in packing.PACKING.phases(params.validate(dict(method="pluviation",
                                                                           equilibrium="none")))] \
        == ["pluviation", "compression"]
    assert all(ph.steady_energy is phases.lifting_energy for ph in declared)


def test_on_the_standin_the_reservoir_is_released_lowest_first_and_never_moves_while_parked(tmp_path):
    p = run_params(tmp_path, method="pluviation", pluviation_rate=20.0)
    folder = RunFolder(str(tmp_path))
    folder.lock()
    run = protocol.Protocol(p, folder)
    run.place()
    placed = run.engine.snapshot(contacts=False).bodies
    bottom = placed["y"] - placed["radius"]
    run.state["params"] = p
    run.enter_phase()
    steps = int(round(p["sample_interval"] / p["dt"]))
    seen = []
    while run.engine.snapshot(contacts=False).bodies["blocked"].any():
        run.engine.run(steps)
        s = run.engine.snapshot(contacts=False).bodies
        blocked = s["blocked"]
        seen.append(int(blocked.sum()))
        # every released disk sat lower than every parked one; the parked ones are where they were
        if blocked.any() and (~blocked).any():
            assert bottom[~blocked].max() <= bottom[blocked].min()
        assert np.array_equal(s["x"][blocked], placed["x"][blocked])
        assert np.array_equal(s["y"][blocked], placed["y"][blocked])
        phases.RainReservoir().apply(run)
    assert seen == sorted(seen, reverse=True) and len(seen) > 3


def test_a_standin_run_rains_then_loads_and_resumes_mid_rain_to_the_straight_run(tmp_path, monkeypatch):
    from test_phases import crash_then_resume, same_exports
    s = straight(tmp_path / "straight", method="pluviation", pluviation_rate=20.0)
    assert s["converged"] and s["method"] == "pluviation" and set(s["phases"]) == set(PLUV_PHASES)
    h = pd.read_csv(tmp_path / "straight" / "history.csv")
    assert list(dict.fromkeys(h["phase"])) == PLUV_PHASES
    rain = h[h["phase"] == "pluviation"]
    assert rain["blocked_disks"].iloc[0] > 0 and h["blocked_disks"].isna().iloc[-1]
    state = crash_then_resume(tmp_path / "crashed", monkeypatch, 3, method="pluviation", pluviation_rate=20.0)
    assert state["phase"] == "pluviation" and state["entered"]
    assert same_exports(tmp_path / "straight", tmp_path / "crashed", EXPORTS) == []


# ------------------------------------------------------------------ small native runs


@pytest.fixture(scope="module")
def native_rain(tmp_path_factory):
    """The small test packing (tests/runs.SMALL) by method=pluviation on the native engine: straight,
    killed in the middle of its rain then resumed (a checkpoint after every sample), and at a rate too
    high to resolve; and the same packing by deposition."""
    d = tmp_path_factory.mktemp("rain")
    out = {k: str(d / k) for k in ("straight", "killed", "instant", "deposition")}
    procs = dict(straight=runs.start(out["straight"], method="pluviation"),
                 killed=runs.start(out["killed"], env=dict(ROLLPACK_KILL_AT="phase:pluviation"),
                                   method="pluviation", checkpoint_interval=1e-9))
    assert runs.wait_all(procs) == dict(straight=0, killed=-9)
    assert not os.path.exists(os.path.join(out["killed"], "summary.json"))
    procs = dict(killed=runs.start(out["killed"], method="pluviation"),
                 instant=runs.start(out["instant"], method="pluviation", pluviation_rate=1e300))
    assert runs.wait_all(procs) == dict(killed=0, instant=0)
    assert "resumed from checkpoint" in open(out["killed"] + ".log").read()
    r = runs.run(out["deposition"])
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return out


def test_native_rain_releases_the_disks_at_the_rate_lowest_first(native_rain):
    p = params.validate(dict(runs.SMALL, method="pluviation"))
    h = pd.read_csv(os.path.join(native_rain["straight"], "history.csv"))
    rain = h[h["phase"] == "pluviation"]
    want = expected_blocked(p, rain["time"])
    assert want[0] > 0 and want[-1] == 0  # the rain takes several samples, and ends within the phase
    got = rain["blocked_disks"].fillna(0).astype(int).to_numpy()
    assert np.array_equal(got, want)
    # the rain lasts rain_time (to a sample), then the phase waits for the pile to come to rest
    last = rain["time"].to_numpy()[np.flatnonzero(want > 0)[-1]]
    assert last == pytest.approx(packing.release_time(p), abs=2 * p["sample_interval"] + 0.05 * packing.release_time(p))
    s = read_summary(native_rain["straight"])
    assert s["phases"]["pluviation"]["time"] > packing.release_time(p)


def test_native_rained_packing_carries_its_weight_and_sigma_v(native_rain):
    out = native_rain["straight"]
    p = params.validate(dict(runs.SMALL, method="pluviation"))
    s = read_summary(out)
    assert s["converged"] and set(s["phases"]) == set(PLUV_PHASES)
    assert abs(s["sigma_v"] - p["sigma_v"]) <= p["sigma_tol"] * p["sigma_v"]
    parts = pd.read_csv(os.path.join(out, "particles.csv"))
    assert len(parts) == p["n"]
    weight = parts["mass"].sum() * p["gravity"]
    w = pd.read_csv(os.path.join(out, "walls.csv")).set_index("name")
    assert -w.loc["bottom", "fy"] == pytest.approx(weight + w.loc["top", "fy"], rel=1e-2)
    # the rained deposit, all disks released and at rest, stands on the floor alone: it carries the weight
    dep = read_summary(os.path.join(out, "deposited"))
    assert dep["state"] == "deposited" and dep["n_particles"] == p["n"]
    w = pd.read_csv(os.path.join(out, "deposited", "walls.csv")).set_index("name")
    assert "top" not in w.index and -w.loc["bottom", "fy"] == pytest.approx(weight, rel=1e-2)


def test_a_rate_too_high_to_resolve_is_deposition_byte_for_byte(native_rain):
    from test_phases import same_exports
    states = [f for f in EXPORTS if "history" not in f]
    assert same_exports(native_rain["deposition"], native_rain["instant"], states) == []
    # the history too, but for the phase's name
    a, b = (pd.read_csv(os.path.join(native_rain[k], "history.csv")) for k in ("deposition", "instant"))
    assert list(a["phase"].replace("deposition", "pluviation")) == list(b["phase"])
    assert a.drop(columns="phase").equals(b.drop(columns="phase"))


def test_native_rain_resumed_mid_rain_gives_the_straight_run_byte_for_byte(native_rain):
    from test_phases import same_exports
    assert same_exports(native_rain["straight"], native_rain["killed"], EXPORTS) == []
