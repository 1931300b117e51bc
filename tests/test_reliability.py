"""Bad input, interruption, failure in a sweep, two runs on one folder, provenance."""
import glob
import json
import os
import re
import signal
import subprocess

import pandas as pd
import pytest

import runs
from rollpack import params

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
    (["seed=-1"], "parameter seed=-1 must be >= 0"),
    (["seed=1.5"], "parameter seed must be an integer"),
    (["dt=0"], "parameter dt=0 must be > 0"),
    (["dt=1e-5"], "above the stability limit"),
    (["sigma_v=0"], "parameter sigma_v=0 must be > 0"),
    (["sigma_v=-1e5"], "parameter sigma_v=-100000.0 must be > 0"),
    (["mu=abc"], "parameter mu must be a finite number"),
    (["damping=1"], "parameter damping=1 must lie in [0, 1)"),
    (["gravity=-9.81"], "parameter gravity=-9.81 must be >= 0"),
    (["kn=0"], "parameter kn=0 must be > 0"),
    (["ks=-1"], "parameter ks=-1 must be > 0"),
    (["areal_density=0"], "parameter areal_density=0 must be > 0"),
    (["d_min=0"], "parameter d_min=0 must be > 0"),
    (["d_max=4e-4"], "parameter d_max=0.0004 must be >= d_min"),
    (["checkpoint_interval=0"], "parameter checkpoint_interval=0 must be > 0"),
    (["progress_interval=-5"], "parameter progress_interval=-5 must be > 0"),
    (["sample_interval=0"], "parameter sample_interval=0 must be > 0"),
    (["steady_window=1e-3"], "parameter steady_window=0.001 must span at least two samples"),
    (["nu_tol=0"], "parameter nu_tol=0 must be > 0"),
    (["z_tol=0"], "parameter z_tol=0 must be > 0"),
    (["ke_tol=-1e-4"], "parameter ke_tol=-0.0001 must be > 0"),
    (["sigma_tol=0"], "parameter sigma_tol=0 must be > 0"),
    (["max_phase_time=0.04"], "parameter max_phase_time=0.04 must exceed steady_window"),
    (["servo_speed=0"], "parameter servo_speed=0 must be > 0"),
    (["engine=foo"], "parameter engine='foo' is not an engine"),
    (["scenario=isotropic"], "parameter scenario='isotropic' is not a scenario; choose one of avalanche, biaxial, packing, repose"),
    (["threads=0"], "parameter threads=0 must be >= 1"),
    (["threads=1.5"], "parameter threads must be an integer"),
    (["neighbour_skin=0"], "parameter neighbour_skin=0 must be nonzero"),
    (["native_rotation=euler"], "parameter native_rotation='euler' must be quaternion or angle"),
    (["equilibrium=static"], "parameter equilibrium='static' must be whole_force or none"),
    (["method=rain"], "parameter method='rain' is not a method; choose one of deposition, isotropic, pluviation"),
    (["size_distribution=tri"], "parameter size_distribution='tri' must be one of uniform, bidisperse"),
    (["size_distribution=bidisperse", "small_fraction=0"], "parameter small_fraction=0 must lie in (0, 1)"),
    (["small_fraction=0.3"], "parameter small_fraction=0.3 is not read by size_distribution=uniform"),
    (["method=isotropic", "sigma_iso=0"], "parameter sigma_iso=0 must be > 0"),
    (["sigma_iso=2e4"], "parameter sigma_iso=20000.0 is not read by method=deposition"),
    (["method=pluviation", "pluviation_rate=0"], "parameter pluviation_rate=0 must be > 0"),
    (["verlet_dist=0"], "parameter verlet_dist=0 must be nonzero"),
    (["scenario=biaxial", "sigma_confining=0"], "parameter sigma_confining=0 must be > 0"),
    (["scenario=biaxial", "strain_rate=-1"], "parameter strain_rate=-1 must be > 0"),
    (["scenario=biaxial", "strain_rate=20"], "parameter strain_rate=20 shears at an inertial number"),
    (["scenario=biaxial", "axial_strain_max=1"], "parameter axial_strain_max=1 must lie in (0, 0.9)"),
    (["strain_rate=2"], "parameter strain_rate=2 is not read by scenario=packing (only by scenario=biaxial)"),
    (["column_width=0"], "parameter column_width=0 must be nonzero"),
    (["column_width=0.02"], "parameter column_width=0.02 is not read by scenario=packing"),
    (["base_length=0"], "parameter base_length=0 must be nonzero"),
    (["scenario=repose", "n=200", "base_length=0.05"], "parameter base_length=0.05 (0.05 m) is too short"),
    (["scenario=repose", "method=isotropic"], "parameter method='isotropic' is not read by scenario=repose"),
    (["scenario=avalanche", "tilt_rate=0"], "parameter tilt_rate=0 must be > 0 [deg/s]"),
    (["scenario=avalanche", "tilt_rate=2"], "parameter tilt_rate=2 deg/s tilts the box only 10 deg"),
    (["scenario=avalanche", "layer_aspect=-4"], "parameter layer_aspect=-4 must be > 0"),
    (["scenario=avalanche", "avalanche_drop=0"], "parameter avalanche_drop=0 must be > 0 [deg]"),
    (["tilt_rate=5"], "parameter tilt_rate=5 is not read by scenario=packing (only by scenario=avalanche)"),
    (["out="], "parameter out must be a folder name"),
    (["d_max=5e-3", "d_min=4e-3", "n=500"], "cannot take n=500 disks"),
    (["out=/proc/rollpack-cannot-write"], "output folder '/proc/rollpack-cannot-write' cannot be written"),
    (["b"], "is not of the form name=value"),
]


@pytest.mark.parametrize("args,message", BAD_RUNS, ids=[" ".join(a) for a, _ in BAD_RUNS])
def test_bad_input_is_refused_before_simulating(tmp_path, args, message):
    out = tmp_path / "run"
    words = [f"out={out}"] + args if not any(a.startswith("out=") for a in args) else args
    r = subprocess.run([runs.PY, runs.PACK, *words], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr, r.stderr
    assert "placed" not in r.stdout  # no simulation started
    assert not (out / "checkpoint").exists() and not (out / "summary.json").exists()
    assert not (tmp_path / "runs").exists()  # nor any other folder made


def parameters_with_a_rule() -> set:
    """Every parameter that validate() refuses some value of, found by trying values of the
    parameter's own type (numbers for a number, words for a word) and keeping the refusals
    that name the parameter itself: derived from the code, not listed here."""
    found = set()
    for k, default in params.DEFAULTS.items():
        probes = ["", "foo"] if isinstance(default, str) else [0, -1, -0.5, 0.5, 1.5, 1e6]
        for v in probes:
            try:
                params.validate({k: v})
            except params.ParameterError as e:
                if re.match(rf"parameter {re.escape(k)}\b", str(e)):
                    found.add(k)
    return found


def test_every_parameter_with_a_rule_has_a_bad_input_case():
    """A rule added to params.validate without a case above fails here, naming the parameter."""
    covered = set()
    for args, message in BAD_RUNS:
        m = re.match(r"parameter (\w+)", message)
        if m and any(a.split("=")[0] == m.group(1) for a in args):
            covered.add(m.group(1))
    ruled = parameters_with_a_rule()
    assert {"engine", "threads", "neighbour_skin", "out"} <= ruled  # the probe finds string rules and new ones
    assert ruled - covered == set(), f"parameters with a rule but no bad-input case: {sorted(ruled - covered)}"


BAD_TABLES = [
    ("b mu\n0.1\n", "1 values for 2 columns"),
    ("b mu\n0.1 0.3 0.5\n", "3 values for 2 columns"),
    ("b mu\n0.1 lots\n", "column mu needs a number"),
    ("b speed\n0.1 3\n", "unknown column(s) speed"),
    ("b mu out\n0.1 0.3 'x'\n", "column out is set by the sweep"),
    ("b scenario\n0.1 'isotropic'\n", "column scenario: 'isotropic' is not a scenario"),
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


def test_table_reader_reads_what_yade_batch_reads(tmp_path):
    """rollpack.table on YADE's format: comments anywhere, blank lines counted, a header,
    '=' for the previous row's value, '*' for the default, Python expressions over math,
    '!' columns for yade-batch, descriptions made as YADE makes them."""
    from rollpack import table
    t = tmp_path / "t.table"
    t.write_text("# a comment line\n\nb! mu !THREADS n   # the header\n"
                 "0.1 0.36 1 30\n\n# between rows\n= 2*0.04 = =   # '=': the row above\n"
                 "sqrt(0.01) * 1 30\n")
    tab = table.read(str(t))
    assert tab.header == ["b", "mu", "!THREADS", "n"] and tab.header_line == 3
    assert [r.line for r in tab.rows] == [4, 7, 8]
    assert [r.description for r in tab.rows] == ["b=0.1", "b=0.1__line=7__", "b=sqrt(0.01)"]
    assert tab.row(4).values() == {"b": 0.1, "mu": 0.36, "n": 30}
    assert tab.row(7).values() == {"b": 0.1, "mu": 0.08, "n": 30}
    assert tab.row(8).values() == {"b": pytest.approx(0.1), "n": 30}  # '*': mu is left to its default
    assert table.parse_batch(f"{t}:7") == (str(t), 7)
    bad = tmp_path / "bad.table"
    bad.write_text("description engine\nx native\n")  # YADE evaluates values: a string needs quotes
    with pytest.raises(table.TableError, match=r"bad.table:2: column engine: 'native' is not a Python"):
        table.read(str(bad)).row(2).values()
    bad.write_text("b mu\n= 0.3\n")
    with pytest.raises(table.TableError, match="bad.table:2: column b is '='"):
        table.read(str(bad))


def test_yade_batch_on_a_table_without_out_runs_every_row_in_its_own_folder(tmp_path):
    """`yade-batch TABLE scripts/pack.py`, the real command: each row runs in
    runs/<table name>/<row name>/, the folder `make sweep` would give it."""
    table = tmp_path / "tiny.table"
    table.write_text("description b mu n seed dt engine\n"
                     "tiny-a 0.0 0.36 30 1 1e-6 'native'\n"
                     "tiny-b 0.1 = = = = =\n")
    env = {k: v for k, v in os.environ.items() if k != "YADE_BATCH"}
    r = subprocess.run(["yade-batch", "--jobs=2", "--job-threads=1", "--nice=0", f"--log={tmp_path}/@.log",
                        str(table), runs.PACK], capture_output=True, text=True, cwd=tmp_path, env=env,
                       stdin=subprocess.DEVNULL, timeout=900)
    logs = {n: (tmp_path / f"{n}.log").read_text() if (tmp_path / f"{n}.log").exists() else "no log"
            for n in ("tiny-a", "tiny-b")}
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    for desc, name in (("tiny-a", "b=0.0_mu=0.36_n=30_seed=1_dt=1e-06"),
                       ("tiny-b", "b=0.1_mu=0.36_n=30_seed=1_dt=1e-06")):
        folder = tmp_path / "runs" / "tiny" / name
        assert (folder / "summary.json").exists(), logs[desc][-2000:]
        s = runs.summary(str(folder))
        assert s["finished"] and s["engine"] == "native" and s["n"] == 30, logs[desc][-2000:]
        assert s["yade_batch"] == f"{table}:{2 if desc == 'tiny-a' else 3}"
    assert sorted(p.name for p in (tmp_path / "runs" / "tiny").iterdir()) == [
        "b=0.0_mu=0.36_n=30_seed=1_dt=1e-06", "b=0.1_mu=0.36_n=30_seed=1_dt=1e-06"]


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


def killed_at(out, point, **params):
    """A run on `out` that kills itself (SIGKILL) on reaching the named point (rollpack.faults):
    however fast the engine, it dies exactly there."""
    p = runs.start(out, env=dict(ROLLPACK_KILL_AT=point), **params)
    code = p.wait(timeout=900)
    assert code == -signal.SIGKILL, f"the run did not die at {point} (exit {code}): " + open(out + ".log").read()[-2000:]
    complete_files_parse(out)


def stopped_at(out, point, **params):
    """A run on `out` frozen (SIGSTOP) at the named point, holding what it holds there;
    returns its Popen once it has stopped (the caller kills it)."""
    p = runs.start(out, env=dict(ROLLPACK_STOP_AT=point), **params)
    pid, status = os.waitpid(p.pid, os.WUNTRACED)  # returns when the run stops (or, wrongly, ends)
    if not os.WIFSTOPPED(status):
        p.returncode = os.waitstatus_to_exitcode(status)
        raise AssertionError(f"the run ended before reaching {point}: " + open(out + ".log").read()[-2000:])
    return p


def test_killed_runs_resume_to_a_complete_converged_result(tmp_path, packed):
    """SIGKILL during placement, while a checkpoint scene and its state are being
    written, during deposition, while the deposited export is written, and during
    compression; each restart on the same folder goes on, and the last finishes."""
    out = str(tmp_path / "run")
    points = ("placement", "scene", "state.json", "phase:deposition", "contacts.csv", "phase:compression")
    for point in points:
        killed_at(out, point)
        if point == "contacts.csv":  # killed inside the deposited export: not complete, so not there
            assert os.path.exists(os.path.join(out, "deposited", "particles.csv"))
            assert not os.path.exists(os.path.join(out, "deposited", "summary.json"))
        if point == "phase:compression":  # the deposited state was exported whole before compression
            assert runs.summary(os.path.join(out, "deposited"))["state"] == "deposited"
            assert checkpointed(out)["phase"] == "compression"
    r = runs.run(out)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "resumed from checkpoint" in r.stdout and "phase compression" in r.stdout
    s = runs.summary(out)
    assert s["finished"] and s["converged"]
    assert not glob.glob(os.path.join(out, "**", "*.tmp*"), recursive=True)
    for f in ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "deposited/summary.json"):
        assert os.path.exists(os.path.join(out, f))
    h = pd.read_csv(os.path.join(out, "history.csv"))
    assert h["step"].is_monotonic_increasing  # resumed history continues, nothing replayed twice
    assert list(dict.fromkeys(h["phase"])) == ["deposition", "deposition_equilibrium", "compression",
                                               "compression_equilibrium"]
    # the native engine's checkpoint holds its whole state, so six kills and resumes later
    # the run is the uninterrupted one, bit for bit: the same files, byte for byte
    for f in ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "deposited/contacts.csv"):
        with open(os.path.join(out, f)) as a, open(os.path.join(packed["base"], f)) as b:
            assert a.read() == b.read(), f
    assert s["sigma_v"] == pytest.approx(1e5, rel=0.01)
    # started again on the finished folder, it does nothing and says so
    again = runs.run(out)
    assert again.returncode == 0 and "nothing to do" in again.stdout


def test_a_run_killed_in_a_static_phase_resumes_to_the_same_result(tmp_path, packed):
    """Killed once the packing is at rest (compression_equilibrium), the resumed
    run ends where the uninterrupted one did, to roundoff."""
    out = str(tmp_path / "run")
    killed_at(out, "phase:compression_equilibrium")
    assert checkpointed(out)["phase"] == "compression_equilibrium"
    r = runs.run(out)
    assert r.returncode == 0 and "resumed from checkpoint" in r.stdout
    a, b = runs.summary(out), runs.summary(packed["base"])
    assert a["volume_fraction"] == pytest.approx(b["volume_fraction"], rel=1e-9)
    assert a["K"] == pytest.approx(b["K"], rel=1e-6)
    assert a["coordination_number"] == b["coordination_number"]


def test_a_second_run_on_the_same_folder_refuses_and_a_crash_leaves_no_stuck_lock(tmp_path):
    out = str(tmp_path / "run")
    first = stopped_at(out, "phase:deposition")  # alive, mid-deposition, holding the folder's lock
    try:
        second = runs.run(out)
        assert second.returncode == 2
        assert "is in use by pid" in second.stderr and str(first.pid) in second.stderr
    finally:
        first.kill()
        first.wait(timeout=60)
    # the kernel dropped the killed run's lock: the next run takes the folder and resumes
    third = runs.run(out)
    assert third.returncode == 0, third.stdout[-2000:] + third.stderr[-2000:]
    assert "resumed from checkpoint" in third.stdout
    assert runs.summary(out)["finished"]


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
        assert s["engine"] == "native" and s["engine_version"]  # the default engine, and which build of it
        assert s["yade_version"] is None  # recorded for engine=yade only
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
    assert all(runs.summary(str(p))["engine"] == "native" for p in rows)  # ENGINE=native, the default
    assert "sweep: [3/3] row " in r.stdout
    # half-finished: one row loses its result (its checkpoint stays), the others are untouched
    (rows[0] / "summary.json").unlink()
    kept = {p.name: os.path.getmtime(p / "summary.json") for p in rows[1:]}
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=runs.ROOT, timeout=1500)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "2 finished already, 1 to run" in r.stdout
    assert runs.summary(str(rows[0]))["finished"]
    assert all(os.path.getmtime(sweep / name / "summary.json") == t for name, t in kept.items())
    assert "resumed from checkpoint" in open(sweep / "logs" / (rows[0].name + ".log")).read()
