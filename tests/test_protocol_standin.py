"""The protocol end to end on the stand-in engine (rollpack.engines.standin): phases,
steady test, exports, checkpoints and their refusals, in well under a second each.
The stand-in is a caricature, so these tests check the protocol's bookkeeping, never
physics."""
import json
import os

import numpy as np
import pandas as pd
import pytest

from rollpack import params, protocol, snapshot
from rollpack.engines.standin import StandInEngine
from rollpack.model import CheckpointMismatch, ContactModel, Dynamics
from rollpack.runfolder import OtherParameters, RunFolder
from runs import standin_params as run_params, straight_run, summary as read_summary

FILES = ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "summary.json")
MEASURES = ("volume_fraction", "coordination_number", "K", "sigma_v", "sigma_h", "steps", "simulated_time")


def stepwise(out, p):
    """A Protocol driven by hand on a locked folder (the caller closes the lock)."""
    os.makedirs(out, exist_ok=True)
    folder = RunFolder(str(out))
    folder.lock()
    proto = protocol.Protocol(p, folder)
    proto.place()
    proto.state["params"] = p
    return proto, folder


def stopped_after_deposition(out):
    """A run folder whose last checkpoint is the end of the deposition phase."""
    p = run_params(out)
    proto, folder = stepwise(out, p)
    proto.run_phase()
    folder._lock.close()
    assert proto.state["phase"] == "deposition_equilibrium" and not proto.state["entered"]
    return p


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    out = tmp_path_factory.mktemp("base")
    return str(out), straight_run(out)


def test_all_phases_in_order_converged_and_exported(base):
    out, s = base
    assert s["engine"] == "standin" and s["finished"] and s["state"] == "final" and s["converged"]
    assert set(s["phases"]) == set(protocol.PHASES)
    assert all(s["phases"][ph]["converged"] for ph in protocol.PHASES)
    history = pd.read_csv(os.path.join(out, "history.csv"))
    assert list(dict.fromkeys(history["phase"])) == list(protocol.PHASES)
    assert np.all(np.diff(history["step"]) > 0)
    for f in FILES:
        assert os.path.exists(os.path.join(out, f)), f
        assert os.path.exists(os.path.join(out, "deposited", f)), f
    for f in ("particles.vtk", "contacts.vtk", "walls.vtk"):  # the final state only
        assert os.path.exists(os.path.join(out, f)) and not os.path.exists(os.path.join(out, "deposited", f)), f
    dep = read_summary(os.path.join(out, "deposited"))
    assert dep["state"] == "deposited" and not dep["finished"] and dep["engine"] == "standin"
    assert set(dep["phases"]) == {"deposition", "deposition_equilibrium"}
    # the final state holds the servo's load, with contacts and wall forces to export
    # (the summary's sigma_v is the measured one; the target is the default parameter)
    target = params.DEFAULTS["sigma_v"]
    assert abs(s["sigma_v"] - target) <= s["sigma_tol"] * target and 0 < s["K"] < 1
    assert 0 < s["volume_fraction"] < 1 and s["coordination_number"] > 0 and s["max_particles_outside_box"] == 0
    contacts = pd.read_csv(os.path.join(out, "contacts.csv"))
    assert set(contacts["kind"]) == {"particle", "wall"} and (contacts["fn"] > 0).all()
    walls = pd.read_csv(os.path.join(out, "walls.csv")).set_index("name")
    assert set(walls.index) == {"bottom", "left", "right", "top"}
    assert walls.loc["top", "fy"] == pytest.approx(target * s["width"], rel=s["sigma_tol"])


def test_phase_ends_only_with_a_full_window_and_a_longer_window_lasts_longer(base, tmp_path):
    _, s = base
    window = s["steady_window"]
    for ph in protocol.PHASES:
        assert s["phases"][ph]["time"] >= window, ph
    s2 = straight_run(tmp_path / "window2", steady_window=2 * window)
    assert s2["converged"]
    for ph in protocol.PHASES:
        assert s2["phases"][ph]["time"] >= 2 * window, ph
        assert s2["phases"][ph]["time"] >= s["phases"][ph]["time"], ph


def test_resume_after_one_phase_gives_the_straight_run(base, tmp_path):
    _, s = base
    out = tmp_path / "resumed"
    p = stopped_after_deposition(out)
    state, _ = RunFolder(str(out)).load_checkpoint()
    assert state["engine"] == "standin" and state["phase"] == "deposition_equilibrium"
    assert protocol.main_run(p, str(out)) == 0
    r = read_summary(out)
    for k in MEASURES:
        assert r[k] == s[k], k
    assert r["phases"] == s["phases"]


# the deposition takes 33 samples, every later phase 21: crash a few samples into a phase
@pytest.mark.parametrize("crash_at, phase", [(40, "deposition_equilibrium"), (60, "compression")])
def test_resume_mid_phase_after_a_crash_gives_the_straight_run(base, tmp_path, monkeypatch, crash_at, phase):
    out_base, s = base
    out = tmp_path / "crashed"

    class Crash(Exception):
        pass

    calls = []
    run = StandInEngine.run

    def crashing_run(self, steps):
        calls.append(steps)
        if len(calls) == crash_at:
            raise Crash
        run(self, steps)

    monkeypatch.setattr(StandInEngine, "run", crashing_run)
    p = run_params(out, checkpoint_interval=1e-9)  # a checkpoint after every sample
    proto, folder = stepwise(out, p)
    with pytest.raises(Crash):
        proto.run()
    folder._lock.close()
    monkeypatch.setattr(StandInEngine, "run", run)
    state, _ = RunFolder(str(out)).load_checkpoint()
    assert state["phase"] == phase and state["entered"] and len(state["steady"]) > 2
    assert protocol.main_run(run_params(out), str(out)) == 0  # checkpoint_interval may change
    r = read_summary(out)
    for k in MEASURES:
        assert r[k] == s[k], k
    assert r["phases"] == s["phases"]
    pd.testing.assert_frame_equal(pd.read_csv(os.path.join(out, "history.csv")),
                                  pd.read_csv(os.path.join(out_base, "history.csv")))


def test_checkpoint_of_another_law_or_time_step_is_refused(base):
    out, s = base
    state, scene = RunFolder(out).load_checkpoint()
    assert scene.endswith(StandInEngine.checkpoint_suffix)
    dyn = Dynamics(dt=s["dt"], gravity=s["gravity"], damping=s["damping"])
    same = StandInEngine.load(scene, ContactModel.study(b=s["b"], mu=s["mu"]), dyn)
    assert same.iter == s["steps"] and same.time == s["simulated_time"]
    with pytest.raises(CheckpointMismatch, match="law") as e:
        StandInEngine.load(scene, ContactModel.study(b=0.1, mu=s["mu"]), dyn)
    assert "b: saved 0.0, run 0.1" in str(e.value)
    with pytest.raises(CheckpointMismatch, match="dynamics"):
        StandInEngine.load(scene, ContactModel.study(b=s["b"], mu=s["mu"]), Dynamics(dt=5e-7))


def test_checkpoint_of_another_engine_is_refused(tmp_path):
    out = tmp_path / "partial"
    p = stopped_after_deposition(out)
    state, scene = RunFolder(str(out)).load_checkpoint()
    assert state["engine"] == "standin"
    other = dict(p, engine="native")
    with pytest.raises(CheckpointMismatch, match="written by engine standin"):
        protocol.Protocol(other, RunFolder(str(out))).resume(state, scene)
    # a state.json from before the engine was recorded was YADE's
    legacy = {k: v for k, v in state.items() if k != "engine"}
    with pytest.raises(CheckpointMismatch, match="engine yade"):
        protocol.Protocol(p, RunFolder(str(out))).resume(legacy, scene)
    # main_run refuses it earlier still: the recorded parameters name another engine
    with pytest.raises(OtherParameters, match=r"engine='standin' \(asked 'native'\)"):
        protocol.main_run(other, str(out))
    # and the stand-in refuses a scene that is not its own
    fake = tmp_path / "scene.standin.json"
    with open(scene) as f:
        fake.write_text(json.dumps(dict(json.load(f), engine="native")))
    model, dyn = ContactModel.study(b=p["b"], mu=p["mu"]), Dynamics(dt=p["dt"])
    with pytest.raises(CheckpointMismatch, match="engine 'native'"):
        StandInEngine.load(str(fake), model, dyn)


def test_standin_offers_the_seam():
    model, dyn = ContactModel.study(b=0.2), Dynamics(dt=1e-6)
    eng = StandInEngine(model, dyn)
    x, y, r = np.array([1e-3, 3e-3, 2e-3, 4e-3]), np.array([1e-3, 2e-3, 4e-3, 3e-3]), np.full(4, 0.5e-3)
    eng.add_disks(x, y, r)
    for name, pos in (("bottom", 0.0), ("left", 0.0), ("right", 5e-3)):
        eng.add_wall(name, pos)
    eng.start()
    eng.run(10000)
    eng.add_wall("top", 4e-3)
    eng.start_top_servo(10.0, 0.05)
    eng.set_damp_gravity(True)
    eng.run(30000)
    assert eng.iter == 40000 and eng.time == pytest.approx(0.04) and eng.timings() == {}
    s = eng.snapshot()
    assert set(s.bodies) == set(snapshot.BODY_COLUMNS) and set(s.contacts) == set(snapshot.CONTACT_COLUMNS)
    assert set(s.walls) == {"bottom", "left", "right", "top"}
    part = s.contacts["kind"] == "particle"
    assert part.any() and (s.contacts["fn"] > 0).all()
    assert np.allclose(s.contacts["kr"][part], model.kr(0.5e-3, 0.5e-3))
    weight = float(np.sum(s.bodies["mass"])) * dyn.gravity
    assert s.walls["top"]["fy"] == pytest.approx(10.0, rel=1e-3)
    assert -s.walls["bottom"]["fy"] == pytest.approx(weight + s.walls["top"]["fy"])
    assert s.walls["left"]["fx"] == pytest.approx(-s.walls["right"]["fx"]) and s.walls["left"]["fx"] < 0
    assert snapshot.unbalanced_force(s, dyn.gravity) < 1e-3
    assert eng.snapshot(contacts=False).contacts is None


def test_equilibrium_none_exports_each_state_when_its_phase_is_steady(base, tmp_path):
    s = straight_run(tmp_path / "none", equilibrium="none")
    assert set(s["phases"]) == {"deposition", "compression"} and s["converged"] and s["finished"]
    history = pd.read_csv(tmp_path / "none" / "history.csv")
    assert list(dict.fromkeys(history["phase"])) == ["deposition", "compression"]
    dep = read_summary(tmp_path / "none" / "deposited")
    assert set(dep["phases"]) == {"deposition"} and dep["equilibrium"] == "none"
    # deposition itself is the same phase either way, step for step
    assert dep["phases"]["deposition"] == base[1]["phases"]["deposition"]
    assert s["steps"] < base[1]["steps"]
    with pytest.raises(params.ParameterError, match="equilibrium='static' must be whole_force or none"):
        run_params(tmp_path, equilibrium="static")


def test_a_checkpoint_from_before_a_new_parameter_resumes_as_its_default(tmp_path):
    p = stopped_after_deposition(tmp_path)
    state_file = os.path.join(str(tmp_path), "checkpoint", "state.json")
    with open(state_file) as f:
        state = json.load(f)
    del state["params"]["equilibrium"]  # written before the parameter existed
    with open(state_file, "w") as f:
        json.dump(state, f)
    assert protocol.main_run(p, str(tmp_path)) == 0
    assert read_summary(tmp_path)["finished"]
    q = stopped_after_deposition(tmp_path / "third")
    with open(os.path.join(str(tmp_path / "third"), "checkpoint", "state.json")) as f:
        assert json.load(f)["params"]["equilibrium"] == "whole_force"
    with pytest.raises(OtherParameters, match=r"equilibrium='whole_force' \(asked 'none'\)"):
        protocol.main_run(dict(q, equilibrium="none"), str(tmp_path / "third"))


def test_the_revision_is_marked_modified_by_code_changes_not_by_published_results(tmp_path):
    import subprocess
    from rollpack.runfolder import revision
    git = lambda *a: subprocess.run(["git", "-C", str(tmp_path), *a], check=True, capture_output=True)
    git("init", "-q")
    (tmp_path / "results" / "paper").mkdir(parents=True)
    (tmp_path / "docs").mkdir()
    for f in ("results/paper/summary.csv", "docs/manual.md", "law.py"):
        (tmp_path / f).write_text("a\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c")
    head = subprocess.run(["git", "-C", str(tmp_path), "rev-parse", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    assert revision(str(tmp_path)) == head
    (tmp_path / "results" / "paper" / "summary.csv").write_text("b\n")  # a sweep publishing its rows
    (tmp_path / "results" / "new.md").write_text("untracked\n")
    (tmp_path / "docs" / "manual.md").write_text("b\n")  # prose, not code
    assert revision(str(tmp_path)) == head
    (tmp_path / "law.py").write_text("b\n")
    assert revision(str(tmp_path)) == head + "+modified"


def test_the_revision_recorded_is_the_code_that_ran_each_part(tmp_path, monkeypatch):
    from rollpack import runfolder
    monkeypatch.setattr(runfolder, "PROCESS_REVISION", "aaaa")
    p = stopped_after_deposition(tmp_path)  # started (and stopped) by revision aaaa...
    monkeypatch.setattr(runfolder, "PROCESS_REVISION", "bbbb")  # ...resumed after a new commit
    assert protocol.main_run(p, str(tmp_path)) == 0
    s = read_summary(tmp_path)
    assert s["rollpack_revision"] == "aaaa" and s["rollpack_revisions"] == ["aaaa", "bbbb"]
    s = straight_run(tmp_path / "straight")
    assert s["rollpack_revisions"] == [s["rollpack_revision"]] == ["bbbb"]
