"""Scenarios made of phases (rollpack.scenarios): the packing study's phases, a scenario
declared here and run end to end, the `scenario` parameter, scripts/run.py. On the
stand-in engine (rollpack.engines.standin), a second or so a run."""
import filecmp
import json
import os
import subprocess
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

import runs
from rollpack import sweep as sw
from rollpack import params, protocol, scenarios
from rollpack.scenarios import packing, phases
from rollpack.engines.standin import StandInEngine
from rollpack.runfolder import RunFolder
from runs import standin_params as run_params, straight_run as straight, summary as read_summary

#: the exported files that must agree byte for byte between runs that should be the same
EXPORTS = ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "particles.vtk",
           "deposited/particles.csv", "deposited/contacts.csv", "deposited/walls.csv", "deposited/history.csv")
#: summary keys that differ between two runs of the same parameters (clock, command, folder)
RUN_TO_RUN = {"wall_clock_seconds", "seconds_in_engine", "seconds_outside_engine", "seconds_in_kr_pass",
              "engine_seconds", "command", "out"}


def walls(folder) -> pd.DataFrame:
    return pd.read_csv(os.path.join(folder, "walls.csv")).set_index("name")


def same_exports(a, b, files=EXPORTS):
    differ = [f for f in files if os.path.exists(os.path.join(a, f))
              and not filecmp.cmp(os.path.join(a, f), os.path.join(b, f), shallow=False)]
    missing = [f for f in files if os.path.exists(os.path.join(a, f)) != os.path.exists(os.path.join(b, f))]
    return differ + missing


def crash_then_resume(out, monkeypatch, crash_at, **kw):
    """A run whose engine raises at its `crash_at`-th run() call (checkpointing after every
    sample), then the same run resumed by main_run from the last checkpoint."""
    class Crash(Exception):
        pass

    calls, run = [], StandInEngine.run

    def crashing_run(self, steps):
        calls.append(steps)
        if len(calls) == crash_at:
            raise Crash
        run(self, steps)

    os.makedirs(out, exist_ok=True)
    monkeypatch.setattr(StandInEngine, "run", crashing_run)
    p = run_params(out, checkpoint_interval=1e-9, **kw)
    folder = RunFolder(str(out))
    folder.lock()
    proto = protocol.Protocol(p, folder)
    proto.place()
    proto.state["params"] = p
    with pytest.raises(Crash):
        proto.run()
    folder._lock.close()
    monkeypatch.setattr(StandInEngine, "run", run)
    state, _ = RunFolder(str(out)).load_checkpoint()
    assert protocol.main_run(run_params(out, **kw), str(out)) == 0
    return state


# ------------------------------------------------------------------ the packing study


@pytest.mark.parametrize("equilibrium, names, exported_after", [
    ("whole_force", ["deposition", "deposition_equilibrium", "compression", "compression_equilibrium"],
     "deposition_equilibrium"),
    ("none", ["deposition", "compression"], "deposition")])
def test_packing_runs_its_phases_in_order_and_each_does_what_it_declares(tmp_path, equilibrium, names,
                                                                         exported_after):
    p = run_params(tmp_path, equilibrium=equilibrium)
    declared = packing.PACKING.phases(p)
    assert [ph.name for ph in declared] == names
    assert [ph.name for ph in declared if ph.export] == [exported_after]
    s = straight(tmp_path, equilibrium=equilibrium)
    assert s["scenario"] == "packing" and s["converged"] and set(s["phases"]) == set(names)
    h = pd.read_csv(tmp_path / "history.csv")
    assert list(dict.fromkeys(h["phase"])) == names
    # the deposited state is the end of the phase that exports it: the phases up to it, no top wall,
    # and its last history sample is the final history's last sample of that phase
    dep = read_summary(tmp_path / "deposited")
    assert set(dep["phases"]) == set(names[:names.index(exported_after) + 1]) and dep["state"] == "deposited"
    assert "top" not in walls(tmp_path / "deposited").index
    hd = pd.read_csv(tmp_path / "deposited" / "history.csv")
    assert hd["step"].iloc[-1] == h[h["phase"] == exported_after]["step"].iloc[-1]
    # unloaded phases have no top wall to push on; the loaded ones end holding sigma_v
    target, tol = p["sigma_v"], p["sigma_tol"]
    for ph in names:
        rows = h[h["phase"] == ph]
        if ph.startswith("deposition"):
            assert (rows["sigma_v"] == 0).all(), ph
        else:
            assert abs(rows["sigma_v"].iloc[-1] - target) <= tol * target, ph
    # the compression's entry action put the top wall on the highest disk: its first sample's
    # top is no higher than the deposited packing's top
    first = h[h["phase"] == "compression"].iloc[0]
    assert first["top_y"] <= hd["top_y"].iloc[-1] + 1e-12


def test_a_checkpoint_from_before_scenarios_resumes_as_the_packing(tmp_path):
    straight_out = tmp_path / "straight"
    straight(straight_out)
    out = tmp_path / "old"
    os.makedirs(out)
    p = run_params(out)
    folder = RunFolder(str(out))
    folder.lock()
    proto = protocol.Protocol(p, folder)
    proto.place()
    proto.state["params"] = p
    proto.run_phase()
    folder._lock.close()
    state_file = out / "checkpoint" / "state.json"
    state = json.loads(state_file.read_text())
    assert state["phase"] == "deposition_equilibrium"  # the phase is recorded by name
    del state["params"]["scenario"]  # written before the parameter existed
    state_file.write_text(json.dumps(state))
    assert protocol.main_run(p, str(out)) == 0
    assert same_exports(straight_out, out) == []


def test_resume_mid_compression_without_equilibrium_phases_gives_the_straight_run(tmp_path, monkeypatch):
    straight(tmp_path / "straight", equilibrium="none")
    h = pd.read_csv(tmp_path / "straight" / "history.csv")
    crash_at = int((h["phase"] == "deposition").sum()) + 5  # five samples into the compression
    state = crash_then_resume(tmp_path / "crashed", monkeypatch, crash_at, equilibrium="none")
    assert state["phase"] == "compression" and state["entered"]
    assert same_exports(tmp_path / "straight", tmp_path / "crashed") == []


# ------------------------------------------------------------------ the parameter


def test_an_unknown_scenario_is_refused_naming_it_and_the_known_ones(tmp_path):
    with pytest.raises(params.ParameterError, match=r"scenario='isotropic' is not a scenario; choose one of "
                                                    r".*packing"):
        params.validate(dict(scenario="isotropic"))
    with pytest.raises(params.ParameterError, match="scenario=3 is not a scenario"):
        params.validate(dict(scenario=3))
    out = tmp_path / "never"
    r = subprocess.run([runs.PY, os.path.join(runs.ROOT, "scripts", "run.py"), "scenario=isotropic",
                        "engine=standin", f"out={out}"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "scenario='isotropic' is not a scenario" in r.stderr, r.stderr
    assert not out.exists()  # refused before the run folder is made


def test_the_default_scenario_keeps_row_names_and_another_one_names_its_rows(monkeypatch):
    assert params.row_name(dict(b=0.1, scenario="packing")) == params.row_name(dict(b=0.1)) \
        == "b=0.1_mu=0.36_n=19186_seed=1"
    monkeypatch.setitem(scenarios.SCENARIOS, "other", packing.PACKING)
    assert params.row_name(dict(b=0.1, scenario="other")) == "b=0.1_mu=0.36_n=19186_seed=1_scenario=other"
    # every published row of every committed table is still found under the name its table gives it
    # (params/<study>-<variant>.table publishes in results/<study>/<variant>/; tests/test_results_layout.py
    # checks every study target's table against its folder)
    checked = 0
    for table in sorted(f for f in os.listdir(os.path.join(runs.ROOT, "params")) if f.endswith(".table")):
        docs = os.path.join(runs.ROOT, "results", *table[:-len(".table")].split("-"))
        published = {d for d in (os.listdir(docs) if os.path.isdir(docs) else [])
                     if d.startswith("b=") and os.path.exists(os.path.join(docs, d, "summary.json"))}
        names = {sw.row_name(row, "native") for row in sw.read_table(os.path.join(runs.ROOT, "params", table)).rows}
        assert published <= names, (table, sorted(published - names)[:3])
        checked += len(published)
    assert checked > 100


def test_a_table_may_name_the_scenario_and_a_bad_one_stops_the_sweep_before_any_row(tmp_path):
    good = tmp_path / "good.table"
    good.write_text("description scenario b n seed dt\nrow-a 'packing' 0.0 30 1 1e-6\nrow-b * 0.1 = = =\n")
    t = sw.read_table(str(good))
    assert [sw.row_name(r, "standin") for r in t.rows] == ["b=0.0_mu=0.36_n=30_seed=1_dt=1e-06_engine=standin",
                                                          "b=0.1_mu=0.36_n=30_seed=1_dt=1e-06_engine=standin"]
    for row in t.rows:
        assert params.validate(sw.row_values(row, "standin"))["scenario"] == "packing"
    bad = tmp_path / "bad.table"
    bad.write_text("description scenario b n seed dt\nrow-a 'packing' 0.0 30 1 1e-6\nrow-b 'nope' 0.1 = = =\n")
    out = tmp_path / "sweep"
    r = runs.sweep_standin(bad, out)
    assert r.returncode == 2 and "bad.table:3: column scenario: 'nope' is not a scenario" in r.stderr, r.stderr
    assert not out.exists()  # not even row-a ran


# ------------------------------------------------------------------ the entry points


def test_run_py_and_pack_py_give_the_same_run(tmp_path):
    words = ["engine=standin", "n=30", "dt=1e-6", "seed=2", "b=0.1", "progress_interval=1e9"]
    for script in ("run.py", "pack.py"):
        r = subprocess.run([runs.PY, os.path.join(runs.ROOT, "scripts", script), *words,
                            f"out={tmp_path / script}"], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    a, b = tmp_path / "run.py", tmp_path / "pack.py"
    assert same_exports(a, b) == []
    for sub in ("", "deposited"):
        sa, sb = read_summary(a / sub), read_summary(b / sub)
        assert sa["finished"] == (sub == "") and sa["scenario"] == "packing"
        assert {k: v for k, v in sa.items() if k not in RUN_TO_RUN | {"parameters"}} == \
            {k: v for k, v in sb.items() if k not in RUN_TO_RUN | {"parameters"}}
        assert dict(sa["parameters"], out=None) == dict(sb["parameters"], out=None)


# ------------------------------------------------------------------ a new experiment is a declaration


@dataclass(frozen=True)
class PhaseLasts:
    """An end condition of this test's own: the phase has lasted `seconds` of simulated time."""
    seconds: float
    off = "too early"

    def holds(self, run, m):
        return m["time"] - run.state["phase_t0"] >= self.seconds


@dataclass(frozen=True)
class CountSamples:
    """A control of this test's own: counts the samples of its phase, in the run's state
    (so a checkpoint carries the count)."""

    def apply(self, run, m):
        run.state["press_samples"] = run.state.get("press_samples", 0) + 1


PRESS_TIME = 0.1  # [s]: more than twice what the steady test alone lets the stand-in's press last

SETTLE_PRESS = phases.Scenario("settle_press", build=packing.box_of_disks, smallest=packing.SMALLEST,
                                geometry=packing.box_geometry, check=packing.check, phases=lambda p: (
    phases.Phase("settle", on_entry=(phases.DampGravity(True),), export="settled"),
    phases.Phase("press", on_entry=(phases.AddTopWall(), phases.StartTopServo()),
                   control=(CountSamples(),), until=(phases.SigmaVOnTarget(), PhaseLasts(PRESS_TIME))),
))


@pytest.fixture
def settle_press(monkeypatch):
    with pytest.raises(params.ParameterError, match="settle_press"):
        params.validate(dict(scenario="settle_press"))  # unknown until declared
    monkeypatch.setitem(scenarios.SCENARIOS, SETTLE_PRESS.name, SETTLE_PRESS)


def test_a_two_phase_scenario_declared_here_runs_end_to_end(tmp_path, settle_press):
    s = straight(tmp_path, scenario="settle_press")
    assert s["finished"] and s["converged"] and s["scenario"] == "settle_press"
    assert set(s["phases"]) == {"settle", "press"}
    h = pd.read_csv(tmp_path / "history.csv")
    assert list(dict.fromkeys(h["phase"])) == ["settle", "press"]
    # the declared export: the settled state, at rest with the whole force damped from the
    # start, so the floor carries the weight of the disks; no top wall yet
    settled = tmp_path / "settled"
    dep = read_summary(settled)
    assert dep["state"] == "settled" and set(dep["phases"]) == {"settle"} and not dep["finished"]
    w = walls(settled)
    weight = pd.read_csv(settled / "particles.csv")["mass"].sum() * s["gravity"]
    assert "top" not in w.index and -w.loc["bottom", "fy"] == pytest.approx(weight, rel=1e-2)
    assert not (tmp_path / "deposited").exists()
    # the press: its own end condition held it past the steady test; it ends holding sigma_v,
    # and the floor now carries the weight plus the wall's push
    assert s["phases"]["press"]["time"] >= PRESS_TIME
    target = params.DEFAULTS["sigma_v"]
    assert abs(s["sigma_v"] - target) <= s["sigma_tol"] * target
    w = walls(tmp_path)
    assert -w.loc["bottom", "fy"] == pytest.approx(weight + w.loc["top", "fy"], rel=1e-2)
    assert s["volume_fraction"] > dep["volume_fraction"]
    # the control ran once per sample of its phase, and only there
    state = json.loads((tmp_path / "checkpoint" / "state.json").read_text())
    assert state["press_samples"] == int((h["phase"] == "press").sum())


def test_the_declared_scenario_resumed_mid_phase_gives_the_straight_run(tmp_path, settle_press, monkeypatch):
    straight(tmp_path / "straight", scenario="settle_press")
    h = pd.read_csv(tmp_path / "straight" / "history.csv")
    crash_at = int((h["phase"] == "settle").sum()) + 10  # ten samples into the press
    state = crash_then_resume(tmp_path / "crashed", monkeypatch, crash_at, scenario="settle_press")
    assert state["phase"] == "press" and state["entered"] and state["press_samples"] == 9
    files = ("particles.csv", "contacts.csv", "walls.csv", "history.csv",
             "settled/particles.csv", "settled/contacts.csv", "settled/walls.csv")
    assert same_exports(tmp_path / "straight", tmp_path / "crashed", files) == []
    a, b = (json.loads((tmp_path / d / "checkpoint" / "state.json").read_text()) for d in ("straight", "crashed"))
    assert a["press_samples"] == b["press_samples"]  # the control's count came through the checkpoint


SETTLE_SHEAR = phases.Scenario("settle_shear", build=packing.box_of_disks, smallest=packing.SMALLEST,
                                geometry=packing.box_geometry, check=packing.check, phases=lambda p: (
    phases.Phase("settle", on_entry=(phases.DampGravity(True),)),
    phases.Phase("shear", until=(PhaseLasts(PRESS_TIME),), needs_steady=False),
))


def test_a_phase_that_need_not_be_steady_waits_only_for_its_own_end(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(scenarios.SCENARIOS, SETTLE_SHEAR.name, SETTLE_SHEAR)
    s = straight(tmp_path, scenario="settle_shear", progress_interval=1e-9)  # a line every sample
    assert s["finished"] and s["phases"]["shear"]["time"] >= PRESS_TIME
    lines = capsys.readouterr().out.splitlines()
    settle = [ln for ln in lines if ln.startswith("rollpack: [settle]")]
    shear = [ln for ln in lines if ln.startswith("rollpack: [shear]")]
    assert settle and shear
    # the settling phase starts with an empty window: its line says the steady test waits
    assert "waiting for: a full window" in settle[0]
    # the shear's lines name its own end condition and nothing of the steady test
    assert all(ln.split("waiting for: ")[1].split("  (")[0] == PhaseLasts.off for ln in shear[:-1])
    assert not any("full window" in ln or "dnu " in ln.split("waiting for")[-1] for ln in shear)


def test_the_readme_shows_the_packing_declaration_as_it_is():
    import re
    with open(os.path.join(runs.ROOT, "docs", "manual", "guide", "protocol.md")) as f:
        readme = f.read()
    with open(packing.__file__) as f:
        code = f.read()
    shown = re.search(r"```python\n(DEPOSITION = .*?)```", readme, re.S)
    assert shown and "PACKING = Scenario(" in shown.group(1)
    assert shown.group(1) in code


# ------------------------------------------------------------------ an experiment is one declaration and one line

TINY_KICK = __import__("rollpack.parameter", fromlist=["Param"]).Param(
    "kick_time", 0.05, "s", "how long the tiny experiment presses", "must be > 0", lambda p: p["kick_time"] > 0)


def _tiny_check(p):
    if p["sigma_v"] > 1e6:
        raise params.ParameterError(f"parameter sigma_v={p['sigma_v']!r} is more than the tiny experiment takes")


TINY = phases.Scenario(
    "tiny", build=packing.box_of_disks, geometry=packing.box_geometry, check=_tiny_check, parameters=(TINY_KICK,),
    smallest=phases.Smallest(40, "the tiny experiment wants forty disks"),
    phases=lambda p: (phases.Phase("settle", on_entry=(phases.DampGravity(True),)),
                      phases.Phase("press", on_entry=(phases.AddTopWall(), phases.StartTopServo()),
                                   until=(phases.SigmaVOnTarget(),))))


def test_an_experiment_declared_here_is_one_line_in_the_table_and_runs_through_run_py(tmp_path, monkeypatch):
    """The scenario above is the whole experiment; one entry in the table makes it a run that the
    entry point of scripts/run.py (rollpack.cli.main) takes, checks and runs."""
    from rollpack import cli
    monkeypatch.setitem(scenarios.SCENARIOS, TINY.name, TINY)
    merged = {q.name: q for q in params._merge().values()}  # its own parameter joins the declarations
    assert merged["kick_time"].scope == "scenario=tiny" and merged["kick_time"].unit == "s"
    words = ["scenario=tiny", "engine=standin", "dt=1e-6", "progress_interval=1e9"]
    assert cli.main(words + ["n=39", f"out={tmp_path / 'small'}"]) == 2  # its own smallest run
    assert not (tmp_path / "small").exists()
    assert cli.main(words + ["n=40", "sigma_v=2e6", f"out={tmp_path / 'bad'}"]) == 2  # its own check
    assert cli.main(words + ["n=40", f"out={tmp_path / 'run'}"]) == 0
    s = read_summary(tmp_path / "run")
    assert s["finished"] and s["scenario"] == "tiny" and set(s["phases"]) == {"settle", "press"}
    assert abs(s["sigma_v"] - s["parameters"]["sigma_v"]) <= s["sigma_tol"] * s["parameters"]["sigma_v"]
