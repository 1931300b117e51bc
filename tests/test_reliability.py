"""Bad input, interruption, failure in a sweep, two runs on one folder, provenance."""
import glob
import json
import os
import signal
import subprocess
import time

import pandas as pd
import pytest

import runs

SWEEP = os.path.join(runs.ROOT, "scripts", "sweep.py")

# ------------------------------------------------------------------ bad input

BAD_RUNS = [
    (["speed=3"], "unknown parameter(s) speed"),
    (["b=-0.1"], "parameter b=-0.1 must lie in [0, 1]"),
    (["b=1.5"], "parameter b=1.5 must lie in [0, 1]"),
    (["mu=-0.2"], "parameter mu=-0.2 must be >= 0"),
    (["n=0"], "parameter n=0 must be a positive integer"),
    (["n=-5"], "parameter n=-5 must be a positive integer"),
    (["n=12.5"], "parameter n must be an integer"),
    (["dt=0"], "parameter dt=0 must be > 0"),
    (["dt=1e-5"], "above the stability limit"),
    (["sigma_v=0"], "parameter sigma_v=0 must be > 0"),
    (["sigma_v=-1e5"], "parameter sigma_v=-100000.0 must be > 0"),
    (["mu=abc"], "parameter mu must be a finite number"),
    (["d_max=5e-3", "d_min=4e-3", "n=500"], "cannot take n=500 disks"),
    (["out=/proc/rollpack-cannot-write"], "output folder '/proc/rollpack-cannot-write' cannot be written"),
    (["b"], "is not of the form name=value"),
]


@pytest.mark.parametrize("args,message", BAD_RUNS, ids=[" ".join(a) for a, _ in BAD_RUNS])
def test_bad_input_is_refused_before_simulating(tmp_path, args, message):
    out = tmp_path / "run"
    words = [f"out={out}"] + args if not any(a.startswith("out=") for a in args) else args
    t0 = time.time()
    r = subprocess.run([runs.PY, runs.PACK, *words], capture_output=True, text=True, cwd=runs.ROOT, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr, r.stderr
    assert "placed" not in r.stdout  # no simulation started
    assert not (out / "checkpoint").exists() and not (out / "summary.json").exists()
    assert time.time() - t0 < 60


def test_all_bad_inputs_counted():
    assert len(BAD_RUNS) >= 14


BAD_TABLES = [
    ("b mu\n0.1\n", "1 values for 2 columns"),
    ("b mu\n0.1 0.3 0.5\n", "3 values for 2 columns"),
    ("b mu\n0.1 lots\n", "column mu needs a number"),
    ("b speed\n0.1 3\n", "unknown column(s) speed"),
    ("b mu out\n0.1 0.3 'x'\n", "column out is set by the sweep"),
    ("# only a comment\n", "has no header line"),
    ("b mu\n", "has no rows"),
]


@pytest.mark.parametrize("text,message", BAD_TABLES, ids=[m for _, m in BAD_TABLES])
def test_malformed_table_is_refused_before_simulating(tmp_path, text, message):
    table = tmp_path / "bad.table"
    table.write_text(text)
    r = subprocess.run([runs.PY, SWEEP, str(table), str(tmp_path / "sweep")], capture_output=True, text=True,
                       cwd=runs.ROOT, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr and "bad.table" in r.stderr, r.stderr
    assert not glob.glob(str(tmp_path / "sweep" / "*" / "checkpoint"))


def test_unknown_column_through_yade_batch_is_refused(tmp_path):
    table = tmp_path / "t.table"
    table.write_text(f"b speed out\n0.1 3 '{tmp_path / 'r'}'\n")
    r = subprocess.run([runs.PY, runs.PACK], capture_output=True, text=True, cwd=runs.ROOT, timeout=120,
                       env=dict(os.environ, YADE_BATCH=f"{table}:2"))
    assert r.returncode == 2
    assert "speed" in r.stderr and "t.table" in r.stderr


# ------------------------------------------------------------------ interruption


def complete_files_parse(folder):
    """Every final-named file parses whole: no reader ever sees a truncated file."""
    for f in glob.glob(os.path.join(folder, "**", "*.csv"), recursive=True):
        pd.read_csv(f)
    for f in glob.glob(os.path.join(folder, "**", "*.json"), recursive=True):
        json.load(open(f))


def checkpointed(out):
    """The run's last checkpointed protocol state (phase, history), or an empty one."""
    try:
        return json.load(open(os.path.join(out, "checkpoint", "state.json")))
    except (OSError, ValueError):
        return {"phase": "", "history": []}


def kill_when(proc, predicate, timeout=600):
    assert runs.wait_for(lambda: predicate() or proc.poll() is not None, timeout)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()


def test_killed_runs_resume_to_a_complete_converged_result(tmp_path, packed):
    """SIGKILL during placement, while a checkpoint scene and its state are being
    written, during deposition, while the deposited export is written, and during
    compression; each restart on the same folder goes on, and the last finishes."""
    out = str(tmp_path / "run")

    def phase():
        return checkpointed(out)["phase"]

    def simulated():
        h = checkpointed(out)["history"]
        return h[-1]["time"] if h else 0.0

    kills = 0
    for fault in ("placement", "scene", "state.json"):  # self-inflicted, at the worst moments
        p = runs.start(out, env=dict(ROLLPACK_KILL_AT=fault), checkpoint_interval=2)
        assert p.wait(timeout=600) == -signal.SIGKILL, fault
        complete_files_parse(out)
        kills += 1
    p = runs.start(out, checkpoint_interval=2)
    kill_when(p, lambda: phase() == "deposition" and simulated() > 0.03)
    kills += 1
    complete_files_parse(out)
    p = runs.start(out, env=dict(ROLLPACK_KILL_AT="contacts.csv"), checkpoint_interval=2)
    assert p.wait(timeout=600) == -signal.SIGKILL
    assert not os.path.exists(os.path.join(out, "deposited", "summary.json"))  # not yet complete
    complete_files_parse(out)
    kills += 1
    p = runs.start(out, checkpoint_interval=2)
    kill_when(p, lambda: phase() == "compression")
    kills += 1
    complete_files_parse(out)
    r = runs.run(out, checkpoint_interval=2)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "resumed from checkpoint" in r.stdout
    assert kills == 6
    s = runs.summary(out)
    assert s["finished"] and s["converged"]
    assert not glob.glob(os.path.join(out, "**", "*.tmp*"), recursive=True)
    for f in ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "deposited/summary.json"):
        assert os.path.exists(os.path.join(out, f))
    h = pd.read_csv(os.path.join(out, "history.csv"))
    assert h["step"].is_monotonic_increasing  # resumed history continues, nothing replayed twice
    # killed while the disks were still moving, the resumed run is the same packing
    # process but not the same packing: YADE's save/load reorders the force sums,
    # and the difference at roundoff grows in a dynamic phase as a new seed would
    # (README: over 5 seeds at 150 disks nu spreads from 0.730 to 0.781, std 0.021)
    base = runs.summary(packed["base"])
    assert abs(s["volume_fraction"] - base["volume_fraction"]) < 0.03
    assert s["sigma_v"] == pytest.approx(1e5, rel=0.01)
    # started again on the finished folder, it does nothing and says so
    again = runs.run(out)
    assert again.returncode == 0 and "nothing to do" in again.stdout


def test_a_run_killed_in_a_static_phase_resumes_to_the_same_result(tmp_path, packed):
    """Killed once the packing is at rest (compression_equilibrium), the resumed
    run ends where the uninterrupted one did, to roundoff."""
    out = str(tmp_path / "run")
    p = runs.start(out, checkpoint_interval=2)
    kill_when(p, lambda: checkpointed(out)["phase"] == "compression_equilibrium")
    r = runs.run(out, checkpoint_interval=2)
    assert r.returncode == 0 and "resumed from checkpoint" in r.stdout
    a, b = runs.summary(out), runs.summary(packed["base"])
    assert a["volume_fraction"] == pytest.approx(b["volume_fraction"], rel=1e-9)
    assert a["K"] == pytest.approx(b["K"], rel=1e-6)
    assert a["coordination_number"] == b["coordination_number"]


def test_a_second_run_on_the_same_folder_refuses_and_a_crash_leaves_no_stuck_lock(tmp_path):
    out = str(tmp_path / "run")
    first = runs.start(out, checkpoint_interval=2)
    assert runs.wait_for(lambda: os.path.exists(os.path.join(out, "checkpoint", "state.json")), 300)
    second = runs.run(out)
    assert second.returncode == 2
    assert "is in use by pid" in second.stderr
    first.send_signal(signal.SIGKILL)
    first.wait()
    third = runs.start(out, checkpoint_interval=2)
    assert runs.wait_for(lambda: "resumed from checkpoint" in open(out + ".log").read(), 120)
    third.send_signal(signal.SIGKILL)
    third.wait()


# ------------------------------------------------------------------ a sweep with a failing row


def test_a_failing_row_does_not_stop_the_sweep_and_a_rerun_redoes_only_it(tmp_path):
    table = tmp_path / "t.table"
    sweep = tmp_path / "sweep"
    row = "{b} 0.36 80 1 1e-6"
    table.write_text("description b mu n seed dt\n" + "good " + row.format(b=0.05) + "\n"
                     + "bad " + row.format(b=-0.1) + "\n")
    r = subprocess.run([runs.PY, SWEEP, str(table), str(sweep), "--jobs", "2"], capture_output=True, text=True,
                       cwd=runs.ROOT, timeout=1200)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "FAILED row at" in r.stdout and "b=-0.1" in r.stdout and "must lie in [0, 1]" in r.stdout
    good = sweep / "b=0.05_mu=0.36_n=80_seed=1_dt=1e-06"
    assert runs.summary(str(good))["finished"]
    log = [ln for ln in r.stdout.splitlines() if ln.strip().startswith("log:")][0].split("log:")[1].strip()
    assert os.path.exists(log) and "must lie in [0, 1]" in open(log).read()
    assert os.path.exists(sweep / "summary.csv")
    mtime = os.path.getmtime(good / "summary.json")
    table.write_text(table.read_text().replace("-0.1", "0.1"))
    r = subprocess.run([runs.PY, SWEEP, str(table), str(sweep), "--jobs", "2"], capture_output=True, text=True,
                       cwd=runs.ROOT, timeout=1200)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "1 finished already, 1 to run" in r.stdout
    assert os.path.getmtime(good / "summary.json") == mtime  # the finished row was not redone
    assert runs.summary(str(sweep / "b=0.1_mu=0.36_n=80_seed=1_dt=1e-06"))["finished"]
    s = pd.read_csv(sweep / "summary.csv")
    assert len(s) == 2


# ------------------------------------------------------------------ provenance


def test_every_finished_folder_records_its_provenance(packed):
    for folder in (packed["base"], os.path.join(packed["base"], "deposited")):
        s = runs.summary(folder)
        for k, v in runs.SMALL.items():
            assert s[k] == v, k
        assert s["yade_version"] == "2023.02a"
        assert len(s["rollpack_revision"].split("+")[0]) in (40, 7) or s["rollpack_revision"] == "unknown"
        assert "scripts/pack.py" in s["command"] and "seed=3" in s["command"]


# ------------------------------------------------------------------ make sweep on the smoke table


def test_make_sweep_on_the_smoke_table_then_a_rerun_completes_only_what_is_missing(tmp_path):
    sweep = tmp_path / "smoke"
    cmd = ["make", "--no-print-directory", "sweep", "TABLE=params/smoke.table", f"SWEEP={sweep}", "JOBS=2"]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=runs.ROOT, timeout=1500)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    s = pd.read_csv(sweep / "summary.csv")
    assert len(s) == 3 and s["converged"].all()
    assert (sweep / "figures" / "nu_vs_b.pdf").exists() and (sweep / "comparison.md").exists()
    rows = sorted(p for p in sweep.iterdir() if p.name.startswith("b="))
    assert len(rows) == 3 and all((p / "summary.json").exists() for p in rows)
    # half-finished: one row loses its result (its checkpoint stays), the others are untouched
    (rows[0] / "summary.json").unlink()
    kept = {p.name: os.path.getmtime(p / "summary.json") for p in rows[1:]}
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=runs.ROOT, timeout=1500)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "2 finished already, 1 to run" in r.stdout
    assert runs.summary(str(rows[0]))["finished"]
    assert all(os.path.getmtime(sweep / name / "summary.json") == t for name, t in kept.items())
    assert "resumed from checkpoint" in open(sweep / "logs" / (rows[0].name + ".log")).read()
