"""Run a yade-batch parameter table as a sweep, then aggregate it (the command is scripts/sweep.py).

    /usr/bin/python3 scripts/sweep.py TABLE SWEEP_DIR [--jobs N] [--engine native|yade]
                                      [--runner own|yade-batch] [--no-aggregate]
    /usr/bin/python3 scripts/sweep.py --check TABLE        # validate only

* The table is a yade-batch table, read by rollpack.table (YADE's format: #
  comments, a header line, description, '!' columns, '=' for the previous
  row's value, '*' for the default, values that are Python expressions). It is
  checked whole before anything runs: an unknown column, a row with too many or
  too few values, a value that is not a number where a number is needed, an
  engine or a scenario that does not exist stop the sweep with a message naming table, line
  and column.
* The engine: a table with an ``engine`` column keeps its values; the rows of a
  table without one run on ``--engine`` (default: rollpack.params' default,
  native). A row's folder is SWEEP_DIR/<row name>/ (rollpack.params.row_name,
  from its parameters, the folder yade-batch alone would give it under
  runs/<table name>/): the default engine is not in the name, another one is
  (``..._engine=yade``), so the same table on two engines never shares folders.
* Each row still to run is one ``/usr/bin/python3 scripts/pack.py`` with
  YADE_BATCH=SWEEP_DIR/.pending.table:<line>, as yade-batch would start it (the
  row is read by rollpack's own table reader: a native sweep needs no YADE at
  all), OMP_NUM_THREADS=1, ``--jobs`` rows at a time (default: the number of
  cores); its output goes to SWEEP_DIR/logs/<row name>.log and a line
  ``sweep: [k/N] row ... finished|FAILED in X s`` is printed as each row ends.
  ``--runner yade-batch`` runs the same pending table through yade-batch
  instead (YADE's batch runner: one thread per job, its own logs in the same
  place); the '!' columns of a table are for yade-batch only.
* Rows whose folder holds a finished run are skipped (and, with ``--published
  DIR``, rows finished and published in DIR/<row name>/ by ``postproc publish``:
  what a sweep spanning several machines or checkouts has committed); interrupted rows resume
  from their checkpoints; a row that fails (say, an invalid value) is reported
  at the end with its log and does not stop the others.
* Ctrl-C (SIGINT), SIGTERM or SIGHUP stops the running rows (their process
  groups get SIGTERM, then SIGKILL after a grace period; a second signal kills at
  once) and exits with 128 + the signal number, saying how to resume: run the
  same command again (finished rows are kept, the others resume from their last
  checkpoints). Rows started by the sweep itself also die with it if it is killed
  outright.
* Then ``python3 -m postproc aggregate SWEEP_DIR``.
Exit status: 0 all rows finished, 1 some row failed, 2 bad table, 128 + signal
number when interrupted.
"""
import argparse
import os
import shlex
import signal
import subprocess
import sys
import time

from . import table as tables
from .engines import ENGINES  # the names only: no engine is imported
from .io import atomic_write
from .params import DEFAULTS, ParameterError, validate
from .params import row_name as _row_name
from .runfolder import differences, read_summary
from .scenarios import SCENARIOS  # the declarations only: nothing runs
from .scenarios.packing import METHODS

#: the scripts' folder (the entry points a row runs) and the repository's root
HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROOT = os.path.dirname(HERE)

PY = "/usr/bin/python3"
#: the columns whose values are names from a fixed list: column -> (what a value is, the names)
CHOICES = {"engine": ("an engine", ENGINES), "method": ("a method", tuple(METHODS)),
           "scenario": ("a scenario", tuple(sorted(SCENARIOS)))}
PACK = os.path.join(HERE, "pack.py")
SET_BY_SWEEP = ("out",)
RUNNERS = ("own", "yade-batch")
#: seconds a stopped row gets to end after SIGTERM before it is killed
GRACE = 30.0
#: the first line of one attempt in a row's log (the report reads the last attempt's error)
ATTEMPT_MARKERS = ("sweep: row ", "slurm job ")

TableError = tables.TableError


def read_table(path: str) -> tables.Table:
    """The yade-batch table at `path` (rollpack.table), checked whole for the sweep: known
    columns, none set by the sweep, every row's values of the right kind, at least one row."""
    t = tables.read(path)
    t.check_columns(DEFAULTS)
    set_here = [c for c in t.header if c in SET_BY_SWEEP]
    if set_here:
        raise TableError(f"{path}:{t.header_line}: column {set_here[0]} is set by the sweep (each row gets "
                         f"its own folder); remove it")
    if not t.rows:
        raise TableError(f"table {path} has no rows")
    for row in t.rows:
        for c, v in row.texts.items():
            if not tables.is_parameter(c) or v == "*":
                continue
            want = DEFAULTS[c]
            try:
                got = tables.evaluate(v)
            except Exception:
                got = None
            if isinstance(want, (int, float)) and not isinstance(want, bool):
                if isinstance(got, bool) or not isinstance(got, (int, float)):
                    raise TableError(f"{path}:{row.line}: column {c} needs a number, got {v!r}")
            elif isinstance(want, str) and not isinstance(got, str):
                raise TableError(f"{path}:{row.line}: column {c} needs a quoted string, got {v!r}")
            if c in CHOICES and got not in CHOICES[c][1]:
                what, known = CHOICES[c]
                raise TableError(f"{path}:{row.line}: column {c}: {got!r} is not {what}; choose one of "
                                 f"{', '.join(known)}")
    return t


def row_values(row: tables.Row, engine: str = None) -> dict:
    """The row's parameters as it runs in a sweep: its own values, plus `engine` when its table
    has no engine column (a '*' in that column is the default engine, as everywhere)."""
    values = row.values()
    if engine is not None and "engine" not in row.texts:
        values["engine"] = engine
    return values


def row_name(row: tables.Row, engine: str = None) -> str:
    """The row's folder below the sweep: rollpack.params.row_name, the name a table row gets
    wherever it runs (here, or by yade-batch under runs/<table name>/); an engine other than
    the default is part of it."""
    return _row_name(row_values(row, engine))


def row_parameters(row: tables.Row, engine: str = None) -> dict | None:
    """The parameters the row runs with (validated; out is operational, so left out), or None
    when they are not valid: then it is run, and its run says what is wrong."""
    try:
        return validate(row_values(row, engine))
    except ParameterError:
        return None


def row_done(folder: str, row: tables.Row, engine: str = None) -> bool:
    """The row has its finished run, made with its parameters, in `folder`: a finished folder made with
    others is not this row's result, so its row is run, and refuses (rollpack.runfolder), and is
    reported failed."""
    asked = row_parameters(row, engine)
    return asked is not None and differences(read_summary(folder), asked) == []


def pending_table(t: tables.Table, sweep: str, engine: str = None, published: str = None) -> tuple:
    """Write SWEEP_DIR/.pending.table: the rows still to run, each with its out folder
    (values as written, '=' resolved, so a row never depends on one that is not there) and,
    when the table has no engine column, `engine`. Row k of `todo` is at line k + 2 of it."""
    cols = [c for c in t.header if c != "description"]
    add_engine = engine is not None and "engine" not in t.header
    todo, done = [], []
    for row in t.rows:
        name = row_name(row, engine)
        is_done = row_done(os.path.join(sweep, name), row, engine) or bool(
            published and row_done(os.path.join(published, name), row, engine))
        (done if is_done else todo).append((row.line, name, row))
    names = [n for _, n, _ in todo + done]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise TableError(f"rows share the parameters {sorted(dup)[0]}: give them different seeds")
    path = os.path.join(sweep, ".pending.table")
    lines = ["description " + " ".join(cols + (["engine"] if add_engine else []) + ["out"])]
    for _, name, row in todo:
        out = repr(os.path.join(sweep, name))
        lines.append(" ".join([name] + [row.texts[c] for c in cols] + ([repr(engine)] if add_engine else [])
                              + [out]))
    atomic_write(path, "\n".join(lines) + "\n")
    return path, todo, done


def last_error(log: str) -> str:
    """The last line naming an error in the last attempt recorded in `log` (or its last line)."""
    try:
        with open(log, errors="replace") as f:
            lines = [ln.strip() for ln in f if ln.strip()]
    except OSError:
        return "no log"
    starts = [i for i, ln in enumerate(lines) if ln.startswith(ATTEMPT_MARKERS)]
    if starts:
        lines = lines[starts[-1] + 1:] or lines[starts[-1]:]
    for ln in reversed(lines):
        if "error" in ln.lower():
            return ln
    return lines[-1] if lines else "empty log"


# ------------------------------------------------------------------ running the rows


class Interrupted(Exception):
    def __init__(self, signum):
        super().__init__(signum)
        self.signum = signum


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _raise_interrupted(signum, frame):
    raise Interrupted(signum)


def _die_with_parent():
    """In the child, before exec: its own process group (a terminal's Ctrl-C reaches the sweep
    only, which then stops its rows), and SIGKILL when the sweep dies, however it dies."""
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except Exception:
        pass


def start(cmd, env, log_path=None) -> subprocess.Popen:
    log = open(log_path, "a") if log_path else None
    try:
        return subprocess.Popen(cmd, env=env, cwd=ROOT, stdin=subprocess.DEVNULL,
                                stdout=log, stderr=subprocess.STDOUT if log else None,
                                process_group=0, preexec_fn=_die_with_parent)
    finally:
        if log:
            log.close()


def _signal_group(p: subprocess.Popen, sig) -> None:
    try:
        os.killpg(p.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop(procs: list, grace: float = GRACE) -> None:
    """Stop the running rows: SIGTERM (and SIGCONT, for a row that is stopped) to each one's
    process group, SIGKILL to what is left after `grace` seconds or on a second signal."""
    procs = [p for p in procs if p.returncode is None]

    def kill_now(signum, frame):
        for p in procs:
            _signal_group(p, signal.SIGKILL)

    for s in STOP_SIGNALS:
        signal.signal(s, kill_now)
    for p in procs:
        _signal_group(p, signal.SIGTERM)
        _signal_group(p, signal.SIGCONT)
    deadline = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for p in procs:
        if p.returncode is None:
            _signal_group(p, signal.SIGKILL)
            p.wait()


def row_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k != "YADE_BATCH"}
    env["OMP_NUM_THREADS"] = "1"
    return env


def run_own(pending: str, todo: list, sweep: str, jobs: int, running: dict, engine: str = None) -> None:
    """Run the pending table's rows, `jobs` at a time, each a scripts/pack.py with
    YADE_BATCH=pending:line; `running` ({pid: (Popen, ...)}) is the caller's, so that an
    interrupt can stop what runs."""
    logs = os.path.join(sweep, "logs")
    queue = list(enumerate(todo))
    rows = {name: row for _, name, row in todo}
    total, ended = len(todo), 0
    while queue or running:
        while queue and len(running) < max(1, jobs):
            k, (line, name, _row) = queue.pop(0)
            env = row_env()
            env["YADE_BATCH"] = f"{pending}:{k + 2}"  # the pending table's header is line 1
            log = os.path.join(logs, name + ".log")
            with open(log, "a") as f:
                f.write(f"sweep: row {name} (table line {line}) started {time.strftime('%Y-%m-%d %H:%M:%S')}: "
                        f"YADE_BATCH={env['YADE_BATCH']} {PY} {PACK}\n")
            p = start([PY, PACK], env, log)
            running[p.pid] = (p, name, time.monotonic())
            print(f"sweep: row {name} started (pid {p.pid})", flush=True)
        pid, status = os.waitpid(-1, 0)
        if pid not in running:
            continue
        p, name, t0 = running.pop(pid)
        p.returncode = os.waitstatus_to_exitcode(status)
        ended += 1
        took = time.monotonic() - t0
        if row_done(os.path.join(sweep, name), rows[name], engine):
            print(f"sweep: [{ended}/{total}] row {name} finished in {took:.1f} s", flush=True)
        else:
            how = f"killed by signal {-p.returncode}" if p.returncode < 0 else f"exit {p.returncode}"
            print(f"sweep: [{ended}/{total}] row {name} FAILED in {took:.1f} s ({how}; "
                  f"log: {os.path.join(logs, name + '.log')})", flush=True)


def run_yade_batch(pending: str, sweep: str, jobs: int, running: dict) -> None:
    logs = os.path.join(sweep, "logs")
    cmd = ["yade-batch", f"--jobs={jobs}", "--job-threads=1", "--nice=0",
           f"--log={logs}/@.log", f"--global-log={logs}/yade-batch.log", pending, PACK]
    try:
        p = start(cmd, row_env())
    except FileNotFoundError:
        print("sweep: error: yade-batch is not installed (run `make setup`, or use the default runner)",
              file=sys.stderr, flush=True)
        return
    running[p.pid] = (p, "yade-batch", time.monotonic())
    p.wait()
    running.pop(p.pid, None)


def resume_command(argv) -> str:
    words = [PY, os.path.relpath(os.path.abspath(__file__), os.getcwd())] + list(sys.argv[1:] if argv is None
                                                                                 else argv)
    return shlex.join(words)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("table")
    ap.add_argument("sweep", nargs="?")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--engine", choices=ENGINES, default=DEFAULTS["engine"],
                    help="engine of the rows of a table without an engine column (default: %(default)s)")
    ap.add_argument("--runner", choices=RUNNERS, default="own",
                    help="own: scripts/pack.py subprocesses, no YADE needed (default); yade-batch: YADE's runner")
    ap.add_argument("--check", action="store_true", help="only validate the table")
    ap.add_argument("--no-aggregate", action="store_true")
    ap.add_argument("--published", metavar="DIR",
                    help="rows already finished and published there (postproc publish: DIR/<row>/summary.json) "
                         "are done too: a sweep spanning machines resumes from its committed results")
    ap.add_argument("--report", action="store_true",
                    help="run nothing: report finished and failed rows, then aggregate (the SLURM aggregation job)")
    a = ap.parse_args(argv)
    try:
        t = read_table(a.table)
    except TableError as e:
        print(f"sweep: error: {e}", file=sys.stderr)
        return 2
    rows = t.rows
    if a.check:
        print(f"sweep: {a.table}: {len(rows)} rows, columns {' '.join(t.header)}: ok")
        return 0
    if not a.sweep:
        ap.error("SWEEP_DIR is required")
    sweep = os.path.abspath(a.sweep)
    logs = os.path.join(sweep, "logs")
    try:
        os.makedirs(logs, exist_ok=True)
        path, todo, done = pending_table(t, sweep, a.engine, a.published)
    except TableError as e:
        print(f"sweep: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"sweep: error: sweep folder {a.sweep} cannot be written: {e.strerror}", file=sys.stderr)
        return 2
    engine = "engine column" if "engine" in t.header else f"engine {a.engine}"
    if todo and not a.report:
        running = {}
        previous = {s: signal.signal(s, _raise_interrupted) for s in STOP_SIGNALS}
        try:
            print(f"sweep: {len(rows)} rows in {a.table} ({engine}): {len(done)} finished already, "
                  f"{len(todo)} to run ({a.jobs} at a time, by {'yade-batch' if a.runner == 'yade-batch' else 'pack.py'})"
                  f" -> {sweep}", flush=True)
            if a.runner == "own":
                if any(c.startswith("!") for c in t.header):
                    print("sweep: note: the table's '!' columns are yade-batch's; each row here runs on one thread "
                          "(--runner yade-batch acts on them)", flush=True)
                run_own(path, todo, sweep, a.jobs, running, a.engine)
            else:
                run_yade_batch(path, sweep, a.jobs, running)
        except Interrupted as e:
            n = len(running)
            stop([p for p, _, _ in running.values()])
            name = signal.Signals(e.signum).name
            for _, row, _ in running.values():
                log = os.path.join(logs, row + ".log")
                if os.path.exists(log):
                    with open(log, "a") as f:
                        f.write(f"sweep: stopped: the sweep was interrupted by {name} "
                                f"{time.strftime('%Y-%m-%d %H:%M:%S')}; running it again resumes this row\n")
            print(f"sweep: interrupted by {name}: stopped {n} running row(s); nothing is lost but their work since "
                  f"their last checkpoint.\nsweep: to resume, run the same command again (finished rows are "
                  f"skipped, the others resume from their checkpoints):\n       {resume_command(argv)}",
                  file=sys.stderr, flush=True)
            return 128 + e.signum
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
    elif not a.report:
        print(f"sweep: {len(rows)} rows in {a.table} ({engine}): {len(done)} finished already, 0 to run -> {sweep}",
              flush=True)
    failed = [(k, n) for k, n, row in todo if not row_done(os.path.join(sweep, n), row, a.engine)]
    for k, name in failed:
        log = os.path.join(logs, name + ".log")
        print(f"sweep: FAILED row at {a.table}:{k} ({name}): {last_error(log)}\n       log: {log}", flush=True)
    print(f"sweep: {len(rows) - len(failed)} of {len(rows)} rows finished", flush=True)
    here = [n for _, n, row in todo + done if row_done(os.path.join(sweep, n), row, a.engine)]
    if not a.no_aggregate and here:
        subprocess.run([PY, "-m", "postproc", "aggregate", sweep], cwd=ROOT)
    return 1 if failed else 0
