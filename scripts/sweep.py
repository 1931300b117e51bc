#!/usr/bin/python3
"""Run a yade-batch parameter table as a sweep, then aggregate it.

    /usr/bin/python3 scripts/sweep.py TABLE SWEEP_DIR [--jobs N] [--no-aggregate]
    /usr/bin/python3 scripts/sweep.py --check TABLE        # validate only

* The table is checked whole before anything runs: a missing or unknown
  column, a row with too many or too few values, a value that is not a number
  where a number is needed stop the sweep with a message naming table, line
  and column.
* Each row runs scripts/pack.py (through yade-batch, one thread per job, as
  many jobs as cores) into SWEEP_DIR/<name from its parameters>/; its log is
  SWEEP_DIR/logs/<name>.log.
* Rows whose folder holds a finished run are skipped; interrupted rows resume
  from their checkpoints; a row that fails (say, an invalid value) is reported
  at the end with its log and does not stop the others.
* Then ``python3 -m postproc aggregate SWEEP_DIR``.
Exit status: 0 all rows finished, 1 some row failed, 2 bad table.
"""
import argparse
import ast
import json
import math
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [HERE, os.path.join(ROOT, "yade-law")]

from rollpack.params import DEFAULTS  # noqa: E402

PY = "/usr/bin/python3"
#: parameters that name a row's folder, in this order; others are appended when not default
NAME_KEYS = ("b", "mu", "n", "seed")
SET_BY_SWEEP = ("out",)


class TableError(ValueError):
    pass


def _value(text: str):
    """A table value the way readParamsFromTable reads it (a Python expression over math)."""
    try:
        return eval(text, dict(math.__dict__, __builtins__={}))  # noqa: S307 (the same rule as YADE's)
    except Exception:
        try:
            return ast.literal_eval(text)
        except Exception:
            return text


def read_table(path: str) -> list:
    """[(line number, {column: text})] of a yade-batch table, checked for shape and types."""
    try:
        with open(path) as f:
            raw = f.read().splitlines()
    except OSError as e:
        raise TableError(f"table {path} cannot be read: {e.strerror}") from None
    header, rows = None, []
    for k, line in enumerate(raw, start=1):
        text = re.sub(r"#.*", "", line).strip()
        if not text:
            continue
        fields = text.split()
        if header is None:
            header = fields
            bad = [c for c in header if c != "description" and not c.startswith("!") and c not in DEFAULTS]
            if bad:
                raise TableError(f"{path}:{k}: unknown column(s) {', '.join(bad)}; known: "
                                 f"{', '.join(sorted(DEFAULTS))}")
            set_here = [c for c in header if c in SET_BY_SWEEP]
            if set_here:
                raise TableError(f"{path}:{k}: column {set_here[0]} is set by the sweep (each row gets "
                                 f"its own folder); remove it")
            if len(set(header)) != len(header):
                raise TableError(f"{path}:{k}: a column appears twice")
            continue
        if len(fields) != len(header):
            raise TableError(f"{path}:{k}: {len(fields)} values for {len(header)} columns "
                             f"({' '.join(header)})")
        row = dict(zip(header, fields))
        for c, v in row.items():
            if c == "description" or c.startswith("!") or v == "*":
                continue
            want = DEFAULTS[c]
            got = _value(v)
            if isinstance(want, (int, float)) and not isinstance(want, bool):
                if isinstance(got, bool) or not isinstance(got, (int, float)):
                    raise TableError(f"{path}:{k}: column {c} needs a number, got {v!r}")
            elif isinstance(want, str) and not isinstance(got, str):
                raise TableError(f"{path}:{k}: column {c} needs a quoted string, got {v!r}")
        rows.append((k, row))
    if header is None:
        raise TableError(f"table {path} has no header line")
    if not rows:
        raise TableError(f"table {path} has no rows")
    return header, rows


def row_name(row: dict) -> str:
    vals = {c: _value(v) for c, v in row.items() if c in DEFAULTS and v != "*"}
    parts = [f"{k}={vals.get(k, DEFAULTS[k])}" for k in NAME_KEYS]
    parts += [f"{k}={vals[k]}" for k in sorted(vals) if k not in NAME_KEYS and vals[k] != DEFAULTS[k]]
    return "_".join(parts).replace("/", "-")


def finished(folder: str) -> bool:
    try:
        with open(os.path.join(folder, "summary.json")) as f:
            return bool(json.load(f).get("finished"))
    except (OSError, ValueError):
        return False


def pending_table(header, rows, sweep: str) -> tuple:
    """Write SWEEP_DIR/.pending.table: the rows still to run, each with its out folder."""
    cols = [c for c in header if c != "description"]
    todo, done = [], []
    for k, row in rows:
        name = row_name(row)
        (done if finished(os.path.join(sweep, name)) else todo).append((k, name, row))
    names = [n for _, n, _ in todo + done]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise TableError(f"rows share the parameters {sorted(dup)[0]}: give them different seeds")
    path = os.path.join(sweep, ".pending.table")
    lines = ["description " + " ".join(cols + ["out"])]
    for _, name, row in todo:
        out = repr(os.path.join(sweep, name))
        lines.append(" ".join([name] + [row[c] for c in cols] + [out]))
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, path)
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
        header, rows = read_table(a.table)
    except TableError as e:
        print(f"sweep: error: {e}", file=sys.stderr)
        return 2
    if a.check:
        print(f"sweep: {a.table}: {len(rows)} rows, columns {' '.join(header)}: ok")
        return 0
    if not a.sweep:
        ap.error("SWEEP_DIR is required")
    sweep = os.path.abspath(a.sweep)
    logs = os.path.join(sweep, "logs")
    try:
        os.makedirs(logs, exist_ok=True)
        path, todo, done = pending_table(header, rows, sweep)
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
