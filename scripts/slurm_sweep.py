#!/usr/bin/python3
"""Run a yade-batch parameter table on a SLURM cluster as a job array.

    /usr/bin/python3 scripts/slurm_sweep.py TABLE SWEEP_DIR [--engine native|yade] [--partition P]
                                            [--time 24:00:00] [--mem 2G] [--wait]

One array task per row still to run (finished rows are skipped, interrupted
ones resume from their checkpoints), each running scripts/pack.py on its row
exactly as yade-batch would (YADE_BATCH=table:line), one thread each (rows of
a table without an engine column on --engine, default native; folders named
as by scripts/sweep.py, so the two can finish each other's sweeps); then an
aggregation job that depends on the whole array (afterany, so it runs even if
a row fails) and reports failed rows with their logs. Job scripts and the job
ids go to SWEEP_DIR/slurm/; logs to SWEEP_DIR/logs/<row>.log.
"""
import argparse
import os
import shlex
import subprocess
import sys
import time

from rollpack import sweep as sw
from rollpack.io import atomic_write

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def sbatch_header(name: str, a, extra: list) -> list:
    lines = ["#!/bin/bash", f"#SBATCH --job-name={name}", "#SBATCH --cpus-per-task=1", "#SBATCH --ntasks=1"]
    for flag, value in (("partition", a.partition), ("time", a.time), ("mem", a.mem)):
        if value:
            lines.append(f"#SBATCH --{flag}={value}")
    return lines + extra


def write(path: str, lines: list) -> None:
    """A job script (or list) written atomically by rollpack's one writer, executable."""
    atomic_write(path, "\n".join(lines) + "\n", mode=0o755)


def submit(script: str, *flags) -> str:
    r = subprocess.run(["sbatch", "--parsable", *flags, script], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"slurm_sweep: sbatch {script} failed: {r.stderr.strip()}")
    return r.stdout.strip().split(";")[0]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("table")
    ap.add_argument("sweep")
    ap.add_argument("--engine", choices=sw.ENGINES, default=sw.DEFAULTS["engine"],
                    help="engine of the rows of a table without an engine column (default: %(default)s)")
    ap.add_argument("--partition", default="")
    ap.add_argument("--time", default="")
    ap.add_argument("--mem", default="")
    ap.add_argument("--wait", action="store_true", help="wait for the aggregation job and report")
    a = ap.parse_args(argv)
    try:
        t = sw.read_table(a.table)
        rows = t.rows
        sweep = os.path.abspath(a.sweep)
        logs, jobs = os.path.join(sweep, "logs"), os.path.join(sweep, "slurm")
        os.makedirs(logs, exist_ok=True)
        os.makedirs(jobs, exist_ok=True)
        pending, todo, done = sw.pending_table(t, sweep, a.engine)
    except sw.TableError as e:
        print(f"slurm_sweep: error: {e}", file=sys.stderr)
        return 2
    print(f"slurm_sweep: {len(rows)} rows: {len(done)} finished already, {len(todo)} to submit -> {sweep}")
    names = os.path.join(jobs, "names.txt")
    write(names, [n for _, n, _ in todo])
    report = [sys.executable if os.path.exists(sys.executable) else "/usr/bin/python3",
              os.path.join(HERE, "sweep.py"), "--report", "--engine", a.engine, os.path.abspath(a.table), sweep]
    agg = os.path.join(jobs, "aggregate.sh")
    write(agg, sbatch_header("rollpack-aggregate", a, [f"#SBATCH --output={logs}/aggregate.log",
                                                       f"cd {shlex.quote(ROOT)}", " ".join(map(shlex.quote, report))]))
    deps = []
    if todo:
        array = os.path.join(jobs, "array.sh")
        write(array, sbatch_header("rollpack", a, [
            f"#SBATCH --array=0-{len(todo) - 1}", "#SBATCH --output=/dev/null",
            "export OMP_NUM_THREADS=1",
            f"NAME=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {shlex.quote(names)})",
            f"exec >> {shlex.quote(logs)}/\"$NAME\".log 2>&1",
            "echo \"slurm job $SLURM_ARRAY_JOB_ID task $SLURM_ARRAY_TASK_ID on $(hostname): $NAME\"",
            f"cd {shlex.quote(ROOT)}",
            # the pending table's header is line 1, its rows lines 2...
            f"YADE_BATCH={shlex.quote(pending)}:$((SLURM_ARRAY_TASK_ID + 2)) exec /usr/bin/python3 scripts/pack.py"]))
        array_id = submit(array)
        deps = [f"--dependency=afterany:{array_id}"]
        print(f"slurm_sweep: job array {array_id} ({len(todo)} tasks)")
    agg_id = submit(agg, *deps)
    with open(os.path.join(jobs, "jobs.txt"), "a") as f:
        f.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} array={deps[0].split(':')[1] if deps else '-'} "
                f"aggregate={agg_id}\n")
    print(f"slurm_sweep: aggregation job {agg_id}; results in {sweep}/summary.csv, logs in {logs}")
    if not a.wait:
        return 0
    while True:
        q = subprocess.run(["squeue", "-h", "-j", agg_id], capture_output=True, text=True)
        if q.returncode == 0 and not q.stdout.strip():
            break
        time.sleep(2)
    print(open(os.path.join(logs, "aggregate.log")).read())
    return 0 if all(sw.row_done(os.path.join(sweep, n), row, a.engine) for _, n, row in todo + done) else 1


if __name__ == "__main__":
    sys.exit(main())
