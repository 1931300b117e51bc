"""The report: RESULTS.md and results.csv, rewritten after every section.

A sitting keeps whatever it has measured: the files are written atomically as each section is
done, so a bench that is stopped, or whose later section fails, leaves every finished section
on disk; a section that raises is reported as failed, with its error, in its place, and the
sections after it still run. Only a complete sitting's report carries the closing lines.
"""
from __future__ import annotations

import csv
import io
import os
import platform
import sys
import traceback

import plan
from rollpack.export import atomic_write_text

#: the closing paragraph of a complete report
DROPPED = ("Dropped from the YADE-only bench: YADE with 2 threads (the reference runs one thread, whose summation "
           "order is reproducible), the kr pass share of real runs (they are native now: no kr pass; section 2 "
           "gives its share of YADE's stepping), the partial 19,186-disk YADE run and the study projected from "
           "its parts (the full-size run is measured whole, section 5).")


def machine(versions: dict, load_start: float) -> str:
    cpu = platform.processor() or platform.machine()
    try:
        cpu = next(ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo") if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{cpu}, {os.cpu_count()} cores, load average {load_start:.2f} at the start; Python "
            f"{platform.python_version()}; " + ", ".join(f"{k} {v}" for k, v in versions.items()))


def versions(native: str, tp: dict, full: int, have_lammps: bool) -> dict:
    """The engines' versions as the throughput measurements (tp, so far) report them."""
    out = {"native": native, "YADE": next((r[0]["version"] for k, r in tp.get(full, {}).items()
                                           if k.startswith("yade") and r), "2023.02a")}
    settings = next((r[0].get("settings") for t in tp.values() for k, r in t.items() if k == "native" and r), None)
    if settings:  # the native adapter's own choices (e.g. its rotation arithmetic)
        out["native"] += " (" + ", ".join(f"{k} {v}" for k, v in settings.items()) + ")"
    if have_lammps and tp:
        lammps = next(iter(tp.values())).get("lammps")
        if lammps:
            out["LAMMPS"] = lammps[0]["version"]
    return out


def header(a, versions: dict, load_start: float, have_lammps: bool, recs: dict) -> list:
    """The report's opening lines: the machine, the command, and what makes the numbers less
    than a measurement (a busy machine, LAMMPS missing, runs of another build)."""
    cmd = " ".join(["/usr/bin/python3 bench/bench.py", *a.argv])
    md = ["# rollpack benchmarks", "", f"Machine: {machine(versions, load_start)}.", "",
          f"Command: `{cmd}`; every ratio is the median of {a.reps} alternated repetitions on the same state; "
          f"every process one thread unless said.", ""]
    if load_start > plan.QUIET_LOAD:
        md += [f"**The machine was not quiet** (load average {load_start:.2f} at the start): the numbers below are "
               f"not measurements to quote.", ""]
    if not have_lammps:
        md += ["LAMMPS was not measured: `lmp` is not installed (`apt-get install lammps`; `make bench` does it).", ""]
    if any(r.get("stale") for r in recs.values()):
        md += ["**Some real runs were made by another native build** (--keep-runs): section 5 is not of the "
               "current build.", ""]
    return md


def failed(key: str, number: int, title: str, error: BaseException) -> tuple:
    """A section that raised: its place in the report, saying so, and one csv row."""
    what = "".join(traceback.format_exception_only(type(error), error)).strip()
    frames = traceback.extract_tb(error.__traceback__)
    where = f" (in {frames[-1].name}, {os.path.basename(frames[-1].filename)} line {frames[-1].lineno})" if frames else ""
    md = [f"## {number}. {title}: failed", "",
          f"This section raised{where}; the sections measured before and after it are kept:", "",
          "```", what, "```", ""]
    return md, [dict(section=key, variant="failed", error=what)]


def write_report(out: str, md: list, rows: list) -> None:
    os.makedirs(out, exist_ok=True)
    atomic_write_text(os.path.join(out, "RESULTS.md"), "\n".join(md) + "\n")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=sorted({k for r in rows for k in r}))
    w.writeheader()
    w.writerows(rows)
    atomic_write_text(os.path.join(out, "results.csv"), buf.getvalue())


class Report:
    """The sections in report order, each written as soon as it is done.

    head: a callable giving the opening lines (called at every write: the engines' versions
    come with the measurements); titles: {key: (number, title)} of every section the sitting
    will report, in order, so a partial report says which are still to come."""

    def __init__(self, out: str, head, titles: dict):
        self.out, self.head, self.titles = out, head, dict(titles)
        self.done = {}  # key -> (markdown lines, csv rows), in the order done
        self.failures = []

    def section(self, key: str, make) -> bool:
        """Run make() -> (markdown lines, csv rows) for section `key` and write the report;
        a section that raises is reported as failed. True when it succeeded."""
        number, title = self.titles[key]
        try:
            md, rows = make()
            ok = True
        except (Exception, plan.BenchError) as e:  # BenchError is a SystemExit: a failed measurement
            print(f"bench: section {number} ({title}) failed:", file=sys.stderr, flush=True)
            traceback.print_exception(type(e), e, e.__traceback__, file=sys.stderr)
            md, rows = failed(key, number, title, e)
            self.failures.append(key)
            ok = False
        self.done[key] = (md, rows)
        self.write()
        return ok

    def lines(self, closing: list | None = None) -> tuple:
        md, rows = list(self.head()), []
        for m, r in self.done.values():
            md += m
            rows += r
        if closing is not None:
            md += closing
        else:
            rest = [str(self.titles[k][0]) for k in self.titles if k not in self.done]
            if rest:
                which = f"section {rest[0]}" if len(rest) == 1 else f"sections {', '.join(rest)}"
                md += [f"**This report is not complete**: {which} had not been measured when it was written "
                       "(the bench was still running, or stopped).", ""]
        return md, rows

    def write(self, closing: list | None = None) -> list:
        """Write RESULTS.md and results.csv as they stand (closing: the complete report's last
        lines); returns the report's lines."""
        md, rows = self.lines(closing)
        write_report(self.out, md, rows)
        return md

    def close(self, minutes: float) -> list:
        """The complete report, with its closing lines."""
        return self.write([DROPPED, "", f"The benchmark took {minutes:.0f} min (real runs already in bench/work/ are "
                                        f"reused, new ones kept there)."])
