"""packing's method=isotropic: no gravity, servos on all four walls to sigma_iso,
the prepared state exported, then gravity on, the top wall off, and the oedometric loading of
method=deposition. The parameters and their refusals, the phases on the stand-in (milliseconds),
and one small native run with its mechanics and its resumption mid-isotropic byte for byte."""
import os

import pandas as pd
import pytest

import runs
from rollpack import sweep as sw
from rollpack import params, protocol, scenarios
from rollpack.scenarios import packing, phases
from rollpack.runfolder import RunFolder
from runs import standin_params as run_params, straight_run as straight, summary as read_summary

ISO_PHASES = ["isotropic", "settle", "compression", "compression_equilibrium"]
EXPORTS = ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "particles.vtk",
           "prepared/particles.csv", "prepared/contacts.csv", "prepared/walls.csv", "prepared/history.csv")


def walls(folder) -> pd.DataFrame:
    return pd.read_csv(os.path.join(folder, "walls.csv")).set_index("name")


def wall_stresses(folder) -> dict:
    """Each wall's stress [N/m] in an exported state: its normal force over its span."""
    w = walls(folder)
    width = w.loc["right", "position"] - w.loc["left", "position"]
    height = w.loc["top", "position"] - w.loc["bottom", "position"]
    return dict(bottom=-w.loc["bottom", "fy"] / width, top=w.loc["top", "fy"] / width,
                left=-w.loc["left", "fx"] / height, right=w.loc["right", "fx"] / height)


def check_prepared(folder, p):
    target, tol = p["sigma_iso"], p["sigma_tol"]
    s = wall_stresses(folder)
    for wall, got in s.items():
        assert abs(got - target) <= tol * target, (wall, got)
    sxx, syy = 0.5 * (s["left"] + s["right"]), 0.5 * (s["bottom"] + s["top"])
    assert abs(0.5 * (sxx + syy) - target) <= tol * target
    dep = read_summary(folder)
    assert dep["state"] == "prepared" and set(dep["phases"]) == {"isotropic"} and not dep["finished"]
    # the measured sigma_v and sigma_h are the top and side walls' stresses over the current spans
    assert dep["sigma_v"] == pytest.approx(s["top"], rel=1e-9)
    assert dep["sigma_h"] == pytest.approx(sxx, rel=1e-9)


# ------------------------------------------------------------------ the parameters


def test_bad_method_and_sigma_iso_are_refused_naming_them():
    with pytest.raises(params.ParameterError, match=r"method='rain' is not a method; choose one of "
                                                    r"deposition, isotropic, pluviation"):
        params.validate(dict(method="rain"))
    for bad in (0, -1.0e4):
        with pytest.raises(params.ParameterError, match=rf"sigma_iso={bad!r} must be > 0"):
            params.validate(dict(method="isotropic", sigma_iso=bad))
    # a parameter the method never reads is refused, not silently ignored
    with pytest.raises(params.ParameterError, match=r"sigma_iso=20000.0 is not read by method=deposition"):
        params.validate(dict(sigma_iso=2.0e4))
    assert params.validate(dict(method="isotropic", sigma_iso=2.0e4))["sigma_iso"] == 2.0e4
    assert params.validate(dict(sigma_iso=params.DEFAULTS["sigma_iso"]))["method"] == "deposition"


def test_the_default_method_keeps_row_names_and_isotropic_names_its_rows():
    assert params.DEFAULTS["method"] == "deposition"
    assert params.row_name(dict(b=0.1, method="deposition")) == params.row_name(dict(b=0.1)) \
        == "b=0.1_mu=0.36_n=19186_seed=1"
    assert params.row_name(dict(b=0.1, method="isotropic", sigma_iso=2e4)) == \
        "b=0.1_mu=0.36_n=19186_seed=1_method=isotropic_sigma_iso=20000.0"


def test_a_table_may_name_the_method_and_a_bad_one_stops_the_sweep_before_any_row(tmp_path):
    good = tmp_path / "good.table"
    good.write_text("description method b n seed dt\nrow-a 'isotropic' 0.0 30 1 1e-6\nrow-b * 0.1 = = =\n")
    t = sw.read_table(str(good))
    assert [params.validate(sw.row_values(r, "standin"))["method"] for r in t.rows] == ["isotropic", "deposition"]
    bad = tmp_path / "bad.table"
    bad.write_text("description method b n seed dt\nrow-a 'isotropic' 0.0 30 1 1e-6\nrow-b 'nope' 0.1 = = =\n")
    out = tmp_path / "sweep"
    r = runs.sweep_standin(bad, out)
    assert r.returncode == 2 and "bad.table:3: column method: 'nope' is not a method" in r.stderr, r.stderr
    assert not out.exists()


# ------------------------------------------------------------------ the phases, on the stand-in


def test_isotropic_declares_its_phases_and_the_deposition_ones_keep_the_gravity_bound(tmp_path):
    p = run_params(tmp_path, method="isotropic")
    declared = packing.PACKING.phases(p)
    assert [ph.name for ph in declared] == ISO_PHASES
    assert [ph.export for ph in declared if ph.export] == ["prepared"]
    assert [ph.name for ph in packing.PACKING.phases(run_params(tmp_path, method="isotropic", equilibrium="none"))] \
        == ISO_PHASES[:3]
    run = protocol.Protocol(p, RunFolder(str(tmp_path)))
    d_mean = 0.5 * (p["d_min"] + p["d_max"])
    # without gravity: a fraction ke_tol of the elastic energy of a disk confined by sigma_iso
    assert declared[0].steady_energy(run) == pytest.approx(p["ke_tol"] * (p["sigma_iso"] * d_mean) ** 2 / p["kn"])
    for ph in declared[1:] + packing.PACKING.phases(run_params(tmp_path)):
        assert ph.steady_energy is phases.lifting_energy, ph.name


def test_isotropic_runs_gravity_free_to_sigma_iso_then_loads_to_sigma_v(tmp_path):
    p = run_params(tmp_path, method="isotropic")
    folder = RunFolder(str(tmp_path))
    folder.lock()
    run = protocol.Protocol(p, folder)
    run.place()
    run.state["params"] = p
    run.run_phase()  # the isotropic phase
    assert run.engine.gravity == 0.0 and set(run.engine.servos) == set(phases.WALLS)
    check_prepared(tmp_path / "prepared", p)
    run.run_phase()  # settle: servos off, top wall gone, gravity on
    assert run.engine.gravity == p["gravity"] and not run.engine.servos and "top" not in run.engine.walls
    s = run.run()
    assert s["converged"] and s["method"] == "isotropic" and set(s["phases"]) == set(ISO_PHASES)
    h = pd.read_csv(tmp_path / "history.csv")
    assert list(dict.fromkeys(h["phase"])) == ISO_PHASES
    assert abs(s["sigma_v"] - p["sigma_v"]) <= p["sigma_tol"] * p["sigma_v"]


def test_resume_mid_isotropic_on_the_standin_gives_the_straight_run(tmp_path, monkeypatch):
    from test_phases import crash_then_resume, same_exports
    straight(tmp_path / "straight", method="isotropic")
    state = crash_then_resume(tmp_path / "crashed", monkeypatch, 5, method="isotropic")
    assert state["phase"] == "isotropic" and state["entered"]
    assert same_exports(tmp_path / "straight", tmp_path / "crashed", EXPORTS) == []


# ------------------------------------------------------------------ a small native run


@pytest.fixture(scope="module")
def native_iso(tmp_path_factory):
    """The small test packing (tests/runs.SMALL) by method=isotropic on the native engine, straight and
    killed in the middle of its isotropic phase then resumed (a checkpoint after every sample)."""
    d = tmp_path_factory.mktemp("iso")
    straight_out, killed = str(d / "straight"), str(d / "killed")
    r = runs.run(straight_out, method="isotropic")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    p = runs.start(killed, env=dict(ROLLPACK_KILL_AT="phase:isotropic"), method="isotropic",
                   checkpoint_interval=1e-9)
    assert p.wait(timeout=1800) == -9
    assert not os.path.exists(os.path.join(killed, "summary.json"))
    r = runs.run(killed, method="isotropic")
    assert r.returncode == 0 and "resumed from checkpoint" in r.stdout and "phase isotropic" in r.stdout, r.stdout
    return straight_out, killed


def test_native_isotropic_holds_sigma_iso_without_weight_then_carries_weight_and_sigma_v(native_iso):
    out = native_iso[0]
    p = params.validate(dict(runs.SMALL, method="isotropic"))
    check_prepared(os.path.join(out, "prepared"), p)
    # no gravity during it: floor and top wall carry the same force, far less apart than the disks weigh
    w = walls(os.path.join(out, "prepared"))
    weight = pd.read_csv(os.path.join(out, "particles.csv"))["mass"].sum() * p["gravity"]
    assert abs(-w.loc["bottom", "fy"] - w.loc["top", "fy"]) < 0.02 * weight
    # then the oedometric loading: sigma_v on target, the floor carries the weight plus the top wall's push
    s = read_summary(out)
    assert s["converged"] and set(s["phases"]) == set(ISO_PHASES)
    assert list(dict.fromkeys(pd.read_csv(os.path.join(out, "history.csv"))["phase"])) == ISO_PHASES
    assert abs(s["sigma_v"] - p["sigma_v"]) <= p["sigma_tol"] * p["sigma_v"]
    w = walls(out)
    assert -w.loc["bottom", "fy"] == pytest.approx(weight + w.loc["top", "fy"], rel=1e-2)
    # the side walls stayed where the isotropic phase left them
    prepared = walls(os.path.join(out, "prepared"))
    for side in ("left", "right", "bottom"):
        assert w.loc[side, "position"] == prepared.loc[side, "position"]
    assert s["width"] == pytest.approx(prepared.loc["right", "position"] - prepared.loc["left", "position"])


def test_native_isotropic_resumed_mid_phase_gives_the_straight_run_byte_for_byte(native_iso):
    from test_phases import same_exports
    assert same_exports(*native_iso, EXPORTS) == []
