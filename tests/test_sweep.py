"""scripts/sweep.py: its own runner (no YADE needed for native rows), the yade-batch runner,
--engine, and stopping on a signal. Tiny tables (30 disks) on the default native engine;
nothing is timed: an interrupted sweep is interrupted while its rows are frozen at a named
point (rollpack.faults), so it cannot finish first."""
import os
import re
import signal
import subprocess

import pandas as pd
import pytest

import runs
from rollpack import sweep as sw

SWEEP = os.path.join(runs.ROOT, "scripts", "sweep.py")
ROWS = {"b=0.0_mu=0.36_n=30_seed=1_dt=1e-06": 2, "b=0.1_mu=0.36_n=30_seed=1_dt=1e-06": 3}


def two_rows(tmp_path, engine_column=""):
    table = tmp_path / "tiny.table"
    head, value = (" engine", f" {engine_column}") if engine_column else ("", "")
    table.write_text(f"description b mu n seed dt{head}\n"
                     f"tiny-a 0.0 0.36 30 1 1e-6{value}\n"
                     f"tiny-b 0.1 = = = ={' =' if value else ''}\n")
    return table


def sweep(*args, env=None, timeout=1200):
    return subprocess.run([runs.PY, SWEEP, *map(str, args)], capture_output=True, text=True, cwd=runs.ROOT,
                          env=env, stdin=subprocess.DEVNULL, timeout=timeout)


def logs_of(folder):
    return "\n".join(f"--- {p.name}\n{p.read_text()[-1500:]}" for p in (folder / "logs").glob("*.log"))


def test_a_native_sweep_runs_its_rows_itself_and_needs_no_yade(tmp_path):
    """The default runner starts scripts/pack.py per row (YADE_BATCH=pending table:line); with
    every import of yade refused, in the sweep and in its rows, the sweep still finishes."""
    blocker = tmp_path / "noyade"
    blocker.mkdir()
    (blocker / "sitecustomize.py").write_text(
        "import sys\n"
        "class _NoYade:\n"
        "    @staticmethod\n"
        "    def find_spec(name, path=None, target=None):\n"
        "        if name == 'yade' or name.startswith('yade.'):\n"
        "            raise ImportError('YADE is blocked in this test')\n"
        "sys.meta_path.insert(0, _NoYade)\n")
    env = dict(os.environ, PYTHONPATH=str(blocker))
    probe = subprocess.run([runs.PY, "-c", "import yade"], capture_output=True, text=True, env=env)
    assert probe.returncode != 0 and "YADE is blocked" in probe.stderr  # the blocker works
    table = two_rows(tmp_path)
    out = tmp_path / "sweep"
    r = sweep(table, out, "--jobs", "2", env=env)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:] + logs_of(out)
    assert "0 finished already, 2 to run" in r.stdout
    ends = re.findall(r"sweep: \[(\d)/2\] row (\S+) finished in [0-9.]+ s", r.stdout)
    assert sorted(k for k, _ in ends) == ["1", "2"] and sorted(n for _, n in ends) == sorted(ROWS), r.stdout
    for name, line in ROWS.items():
        s = runs.summary(str(out / name))
        assert s["finished"] and s["engine"] == "native" and s["yade_version"] is None and s["n"] == 30
        assert s["yade_batch"] == f"{out / '.pending.table'}:{line}"  # as yade-batch would set it
        log = (out / "logs" / f"{name}.log").read_text()
        assert log.startswith(f"sweep: row {name}") and "parameters from table" in log
    assert len(pd.read_csv(out / "summary.csv")) == 2
    # run again: nothing to do, nothing redone
    mtimes = {n: os.path.getmtime(out / n / "summary.json") for n in ROWS}
    r = sweep(table, out, "--jobs", "2", "--no-aggregate", env=env)
    assert r.returncode == 0 and "2 finished already, 0 to run" in r.stdout, r.stdout + r.stderr
    assert {n: os.path.getmtime(out / n / "summary.json") for n in ROWS} == mtimes


def test_the_yade_batch_runner_still_runs_a_table(tmp_path):
    table = two_rows(tmp_path)
    out = tmp_path / "sweep"
    r = sweep(table, out, "--jobs", "2", "--runner", "yade-batch", "--no-aggregate")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:] + logs_of(out)
    assert "by yade-batch" in r.stdout and "2 of 2 rows finished" in r.stdout
    assert (out / "logs" / "yade-batch.log").exists()
    for name, line in ROWS.items():
        s = runs.summary(str(out / name))
        assert s["finished"] and s["engine"] == "native" and s["n"] == 30, logs_of(out)
        assert s["yade_batch"] == f"{out / '.pending.table'}:{line}"
        assert (out / "logs" / f"{name}.log").exists()


def test_engine_yade_runs_a_table_without_an_engine_column_on_yade(tmp_path):
    table = tmp_path / "one.table"
    table.write_text("description b mu n seed dt\none 0.05 0.36 30 1 1e-6\n")
    out = tmp_path / "sweep"
    r = sweep(table, out, "--jobs", "1", "--engine", "yade")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:] + logs_of(out)
    name = "b=0.05_mu=0.36_n=30_seed=1_dt=1e-06_engine=yade"  # a non-default engine is in the name
    assert [p.name for p in out.iterdir() if p.name.startswith("b=")] == [name]
    s = runs.summary(str(out / name))
    assert s["finished"] and s["engine"] == "yade" and s["yade_version"], logs_of(out)
    assert len(pd.read_csv(out / "summary.csv")) == 1


def test_engine_column_keeps_its_values_and_the_default_engine_keeps_the_names(tmp_path):
    """No run: the pending table and the folder names, for --engine against an engine column."""
    from rollpack import params
    plain = sw.read_table(str(two_rows(tmp_path)))
    for row in plain.rows:  # the default engine, given or not, names rows as params.row_name does
        assert sw.row_name(row, "native") == sw.row_name(row) == params.row_name(row.values())
    assert [sw.row_name(r, "yade") for r in plain.rows] == [n + "_engine=yade" for n in ROWS]
    path, todo, done = sw.pending_table(plain, str(tmp_path / "a"), "yade")
    text = open(path).read().splitlines()
    assert text[0].split() == ["description", "b", "mu", "n", "seed", "dt", "engine", "out"]
    assert all(ln.split()[6] == "'yade'" for ln in text[1:]) and len(todo) == 2 and not done
    columned = tmp_path / "col"
    columned.mkdir()
    pinned = sw.read_table(str(two_rows(columned, "'native'")))
    assert [sw.row_name(r, "yade") for r in pinned.rows] == list(ROWS)  # its own column wins
    path, todo, _ = sw.pending_table(pinned, str(tmp_path / "b"), "yade")
    text = open(path).read().splitlines()
    assert text[0].split().count("engine") == 1 and "'yade'" not in "\n".join(text)
    bad = tmp_path / "bad.table"
    bad.write_text("b engine\n0.1 'lammps'\n")
    r = sweep(bad, tmp_path / "c")
    assert r.returncode == 2 and "bad.table:2: column engine: 'lammps' is not an engine" in r.stderr, r.stderr
    r = sweep(bad, tmp_path / "c", "--engine", "lammps")
    assert r.returncode == 2 and "--engine" in r.stderr


def test_a_signal_stops_the_running_rows_and_says_how_to_resume(tmp_path):
    """SIGINT (Ctrl-C) while both rows are running or frozen at the start of compression: the
    rows are stopped, the sweep exits 130 and says how to resume; run again, it finishes."""
    table = two_rows(tmp_path)
    out = tmp_path / "sweep"
    env = dict(os.environ, ROLLPACK_STOP_AT="phase:compression")  # the rows never end on their own
    p = subprocess.Popen([runs.PY, SWEEP, str(table), str(out), "--jobs", "2"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, cwd=runs.ROOT, env=env, stdin=subprocess.DEVNULL)
    pids = []
    for line in p.stdout:
        m = re.search(r"started \(pid (\d+)\)", line)
        if m:
            pids.append(int(m.group(1)))
        if len(pids) == 2:
            break
    assert len(pids) == 2
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=600)
    assert p.returncode == 128 + signal.SIGINT, stdout + stderr
    assert "interrupted by SIGINT: stopped 2 running row(s)" in stderr
    assert "to resume, run the same command again" in stderr and str(out) in stderr
    for pid in pids:  # stopped and reaped
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    for name in ROWS:
        assert "sweep: stopped: the sweep was interrupted by SIGINT" in (out / "logs" / f"{name}.log").read_text()
        assert not (out / name / "summary.json").exists()
    assert not (out / "summary.csv").exists()  # no aggregation of an interrupted sweep
    r = sweep(table, out, "--jobs", "2")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:] + logs_of(out)
    assert "0 finished already, 2 to run" in r.stdout and "2 of 2 rows finished" in r.stdout
    assert all(runs.summary(str(out / n))["finished"] for n in ROWS)


def test_a_fresh_checkout_resumes_from_the_published_rows(tmp_path):
    """What `make paper` does across sessions: runs/ is gone, results/ holds the published rows;
    only the rows missing there run, and publishing adds them beside the old ones."""
    table = two_rows(tmp_path)
    first = tmp_path / "first"
    r = sweep(table, first, "--jobs", "2", "--no-aggregate")
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    docs = tmp_path / "results" / "paper"
    gone = "b=0.1_mu=0.36_n=30_seed=1_dt=1e-06"
    import shutil
    shutil.rmtree(first / gone)  # as if this row had not finished before the machine stopped
    p = subprocess.run([runs.PY, "-m", "postproc", "publish", str(first), str(docs)], cwd=runs.ROOT,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in docs.iterdir() if x.is_dir() and x.name != "figures") == [
        "b=0.0_mu=0.36_n=30_seed=1_dt=1e-06"]
    fresh = tmp_path / "fresh"  # a new checkout: no runs/ at all
    r = sweep(table, fresh, "--jobs", "2", "--published", docs)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    assert "1 finished already, 1 to run" in r.stdout
    assert sorted(x.name for x in fresh.iterdir() if (x / "summary.json").exists()) == [gone]
    p = subprocess.run([runs.PY, "-m", "postproc", "publish", str(fresh), str(docs)], cwd=runs.ROOT,
                       capture_output=True, text=True)
    assert p.returncode == 0 and "is published but not in" in p.stderr, p.stderr
    assert len(pd.read_csv(docs / "summary.csv")) == 2
    r = sweep(table, tmp_path / "third", "--published", docs)
    assert r.returncode == 0 and "2 finished already, 0 to run" in r.stdout, r.stdout + r.stderr


@pytest.mark.parametrize("table", sorted(p for p in os.listdir(os.path.join(runs.ROOT, "params"))
                                         if p.endswith(".table")))
def test_every_committed_table_is_a_sweep_whose_rows_are_valid_and_distinct(table):
    """Each make target's table (params/*.table) must pass the checks a sweep makes before it
    starts, and so must each row's parameters; two rows with one folder would overwrite each
    other's run."""
    from rollpack import params
    t = sw.read_table(os.path.join(runs.ROOT, "params", table))
    for row in t.rows:
        params.validate(sw.row_values(row, "native"))
    names = [sw.row_name(row, "native") for row in t.rows]
    assert len(set(names)) == len(names), f"{table}: rows share a folder"
