#!/usr/bin/python3
"""Run a yade-batch parameter table as a sweep, then aggregate it.

    /usr/bin/python3 scripts/sweep.py TABLE SWEEP_DIR [--jobs N] [--no-aggregate]
    /usr/bin/python3 scripts/sweep.py --check TABLE        # validate only

* The table is a yade-batch table, read by rollpack.table (YADE's format: #
  comments, a header line, description, '!' columns, '=' for the previous
  row's value, '*' for the default, values that are Python expressions). It is
  checked whole before anything runs: an unknown column, a row with too many or
  too few values, a value that is not a number where a number is needed stop
  the sweep with a message naming table, line and column.
* Each row runs scripts/pack.py (through yade-batch, one thread per job, as
  many jobs as cores) into SWEEP_DIR/<row name>/ (rollpack.params.row_name,
  from its parameters: the folder yade-batch alone would give it under
  runs/<table name>/); its log is SWEEP_DIR/logs/<name>.log.
* Rows whose folder holds a finished run are skipped; interrupted rows resume
  from their checkpoints; a row that fails (say, an invalid value) is reported
  at the end with its log and does not stop the others.
* Then ``python3 -m postproc aggregate SWEEP_DIR``.
Exit status: 0 all rows finished, 1 some row failed, 2 bad table.
"""
import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [HERE, os.path.join(ROOT, "yade-law"), ROOT]

import rollpack_io  # noqa: E402
from rollpack import table as tables  # noqa: E402
from rollpack.params import DEFAULTS  # noqa: E402
from rollpack.params import row_name as _row_name  # noqa: E402

PY = "/usr/bin/python3"
SET_BY_SWEEP = ("out",)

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
    return t


def row_name(row: tables.Row) -> str:
    """The row's folder below the sweep: rollpack.params.row_name, the name a table row gets
    wherever it runs (here, or by yade-batch under runs/<table name>/)."""
    return _row_name(row.values())


def finished(folder: str) -> bool:
    try:
        with open(os.path.join(folder, "summary.json")) as f:
            return bool(json.load(f).get("finished"))
    except (OSError, ValueError):
        return False


def pending_table(t: tables.Table, sweep: str) -> tuple:
    """Write SWEEP_DIR/.pending.table: the rows still to run, each with its out folder
    (values as written, '=' resolved, so a row never depends on one that is not there)."""
    cols = [c for c in t.header if c != "description"]
    todo, done = [], []
    for row in t.rows:
        name = row_name(row)
        (done if finished(os.path.join(sweep, name)) else todo).append((row.line, name, row))
    names = [n for _, n, _ in todo + done]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise TableError(f"rows share the parameters {sorted(dup)[0]}: give them different seeds")
    path = os.path.join(sweep, ".pending.table")
    lines = ["description " + " ".join(cols + ["out"])]
    for _, name, row in todo:
        out = repr(os.path.join(sweep, name))
        lines.append(" ".join([name] + [row.texts[c] for c in cols] + [out]))
    rollpack_io.atomic_write(path, "\n".join(lines) + "\n")
    return path, todo, done


def last_error(log: str) -> str:
    try:
        with open(log, errors="replace") as f:
            lines = [ln.strip() for ln in f if ln.strip()]
    except OSError:
        return "no log"
    for ln in reversed(lines):
        if "error" in ln.lower() or "Error" in ln:
            return ln
    return lines[-1] if lines else "empty log"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("table")
    ap.add_argument("sweep", nargs="?")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--check", action="store_true", help="only validate the table")
    ap.add_argument("--no-aggregate", action="store_true")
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
        path, todo, done = pending_table(t, sweep)
    except TableError as e:
        print(f"sweep: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"sweep: error: sweep folder {a.sweep} cannot be written: {e.strerror}", file=sys.stderr)
        return 2
    if not a.report:
        print(f"sweep: {len(rows)} rows in {a.table}: {len(done)} finished already, {len(todo)} to run "
              f"({a.jobs} at a time) -> {sweep}", flush=True)
    if todo and not a.report:
        env = dict(os.environ)
        env.pop("YADE_BATCH", None)
        cmd = ["yade-batch", f"--jobs={a.jobs}", "--job-threads=1", "--nice=0",
               f"--log={logs}/@.log", f"--global-log={logs}/yade-batch.log", path,
               os.path.join(HERE, "pack.py")]
        subprocess.run(cmd, env=env, cwd=ROOT, stdin=subprocess.DEVNULL)
    failed = [(k, n) for k, n, _ in todo if not finished(os.path.join(sweep, n))]
    for k, name in failed:
        log = os.path.join(logs, name + ".log")
        print(f"sweep: FAILED row at {a.table}:{k} ({name}): {last_error(log)}\n       log: {log}", flush=True)
    print(f"sweep: {len(rows) - len(failed)} of {len(rows)} rows finished", flush=True)
    if not a.no_aggregate and len(rows) > len(failed):
        subprocess.run([PY, "-m", "postproc", "aggregate", sweep], cwd=ROOT)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
