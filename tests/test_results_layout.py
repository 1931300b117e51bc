"""results/, the committed study outputs: one folder per make target, every row of the target's
tables published under the name its table gives it, and every committed table redrawn identically
from the committed run files alone by the very commands the target runs.

The commands are the Makefile's own (``make -n TARGET``), so a target and its folder cannot drift
apart; nothing is simulated (the sweep finds every row published and runs none)."""
import filecmp
import os
import re
import shlex
import shutil
import subprocess

import pytest

import runs
from rollpack import sweep as sw

RESULTS = os.path.join(runs.ROOT, "results")

#: the study targets that publish sweeps in results/ (each README names its target)
STUDY_TARGETS = ("paper", "seeds", "methods", "biaxial", "biaxial-damping", "repose", "repose-damping",
                 "repose-d0.2", "size", "plateau", "choices", "validation-engines", "validation-methods",
                 "validation-scenarios", "validation-repose")
#: targets whose folder holds no published row: make demo's rows were run before rows were published
#: (results/demo/yade/ keeps only its comparison.md and figures); make frictionless copies two runs'
#: budgets and make figures two runs' figures, they aggregate nothing
NO_ROWS = ("demo", "frictionless", "figures")
#: the folder of a target that publishes no sweep
COPIES_INTO = {"frictionless": "results/frictionless", "figures": "results/figures"}


def make_commands(target: str) -> tuple[list, list]:
    """What `make TARGET` would run on the native engine: its sweeps as (table, sweep folder,
    published folder), and its postproc commands as argument lists (paths relative to the root)."""
    p = subprocess.run(["make", "-n", "--no-print-directory", target, "ENGINE=native", "JOBS=1"],
                       cwd=runs.ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    text = p.stdout.replace("\\\n", " ")
    sweeps = re.findall(r"scripts/sweep\.py (\S+) (\S+) .*?--published ([^\s;]+)", text)
    commands = [shlex.split(m) for m in re.findall(r"-m postproc ([^;|\n]+)", text)]
    return sweeps, commands


def written(commands: list) -> list:
    """The folders the postproc commands write: publish's DOCS_DIR, the others' OUT_DIR."""
    out = []
    for c in commands:
        folder = c[2] if c[0] == "publish" else (c[c.index("--out") + 1].rsplit("/", 1)[0]
                                                  if c[0] == "compare-engines" else
                                                  next(a for a in c[1:] if not a.startswith("-")
                                                       and not re.fullmatch(r"[\d.]+", a)))
        if folder not in out:
            out.append(folder)
    return out


def own_files(folder: str) -> list:
    """The files a folder's aggregation writes: everything below it but README.md, run folders'
    files and the folders of the studies inside it (a subfolder with its own summary.csv)."""
    found = []
    for root, dirs, files in os.walk(folder):
        if root != folder and "summary.json" in files:
            dirs[:] = []
            continue
        dirs[:] = sorted(d for d in dirs if not os.path.isfile(os.path.join(root, d, "summary.csv"))
                         and not os.path.isfile(os.path.join(root, d, "summary.json")))
        found += [os.path.relpath(os.path.join(root, f), folder) for f in files
                  if not (root == folder and f == "README.md")]
    return sorted(found)


def published_runs(folder: str) -> set:
    """Run folders below `folder`, relative to it, not those of a study inside it."""
    out = set()
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if not os.path.isfile(os.path.join(root, d, "summary.csv"))
                         and d not in ("figures", "deposited"))
        if "summary.json" in files:
            out.add(os.path.relpath(root, folder))
            dirs[:] = []
    return out


@pytest.mark.parametrize("target", STUDY_TARGETS)
def test_every_row_of_a_study_table_is_published_under_its_row_name(target):
    """A fresh checkout's `make TARGET` finds every row published (`--published`) and runs none,
    and no published run is a row its table does not have (a folder named otherwise)."""
    sweeps, _ = make_commands(target)
    assert sweeps, f"make {target} runs no sweep"
    for table, _, published in sweeps:
        t = sw.read_table(os.path.join(runs.ROOT, table))
        names = [sw.row_name(row, "native") for row in t.rows]
        missing = [sw.row_name(row, "native") for row in t.rows
                   if not sw.row_done(os.path.join(runs.ROOT, published, sw.row_name(row, "native")), row, "native")]
        assert not missing, f"{table}: rows not published in {published}: {missing[:3]} ({len(missing)})"
        stray = published_runs(os.path.join(runs.ROOT, published)) - set(names)
        assert not stray, f"{published}: runs that are no row of {table}: {sorted(stray)[:3]}"


def test_a_folder_named_otherwise_is_not_found_published(tmp_path):
    """The check above can fail: a row published under another name is a row to run again."""
    table = tmp_path / "t.table"
    table.write_text("description b mu n seed dt\nrow 0.0 0.36 30 1 1e-6\n")
    row = sw.read_table(str(table)).rows[0]
    (tmp_path / "pub" / "engine=native_b=0.0_mu=0.36_seed=1").mkdir(parents=True)
    (tmp_path / "pub" / "engine=native_b=0.0_mu=0.36_seed=1" / "summary.json").write_text('{"finished": true}')
    assert not sw.row_done(str(tmp_path / "pub" / sw.row_name(row, "native")), row, "native")
    assert published_runs(str(tmp_path / "pub")) == {"engine=native_b=0.0_mu=0.36_seed=1"}


@pytest.mark.parametrize("target", STUDY_TARGETS + NO_ROWS)
def test_each_study_folder_has_a_readme_naming_the_target_that_makes_it(target):
    sweeps, commands = make_commands(target)
    folders = {p for _, _, p in sweeps} | set(written(commands))
    if target in COPIES_INTO:
        folders = {COPIES_INTO[target]}
    assert folders and all(f.startswith("results/") for f in folders), folders
    for f in folders:
        readme = os.path.join(runs.ROOT, f, "README.md")
        assert os.path.isfile(readme), f"{f} has no README.md"
        assert f"make {target}" in open(readme).read(), f"{readme} does not name `make {target}`"


def test_every_folder_of_results_has_a_readme():
    """Every folder but a run's own (summary.json) and figures/ says what it holds and what makes it."""
    bare = []
    for root, dirs, files in os.walk(RESULTS):
        dirs[:] = [d for d in dirs if d != "figures" or root == RESULTS]
        if "summary.json" in files:
            dirs[:] = []
            continue
        if "README.md" not in files:
            bare.append(os.path.relpath(root, runs.ROOT))
    assert not bare, bare


@pytest.mark.parametrize("target", STUDY_TARGETS)
def test_the_committed_tables_redraw_identically_from_the_committed_runs(target, tmp_path):
    """The target's postproc commands, run on a copy of results/ with no runs/ at all (a fresh
    clone), write every committed table byte for byte and redraw every committed figure."""
    _, commands = make_commands(target)
    folders = written(commands)
    copy = tmp_path / "root"
    used = {a.split("/")[1] for c in commands for a in c if a.startswith("results/")}
    for top in used:
        shutil.copytree(os.path.join(RESULTS, top), copy / "results" / top)
    committed = {}
    for f in folders:
        committed[f] = own_files(os.path.join(runs.ROOT, f))
        assert any(n.endswith((".csv", ".md")) for n in committed[f]), f"{f}: no table committed"
        for name in committed[f]:  # what the target writes must come back, not be left over
            os.remove(copy / f / name)
    (copy / "runs").mkdir()
    for c in commands:
        argv = [str(copy / a) if a.startswith(("results/", "runs/")) else a for a in c]
        if c[0] == "publish":
            os.makedirs(argv[1], exist_ok=True)  # the sweep's folder: runs/ is gone in a fresh clone
        p = subprocess.run([runs.PY, "-m", "postproc", *argv], cwd=runs.ROOT, capture_output=True,
                           text=True, timeout=600)
        assert p.returncode == 0, (c, p.stderr[-3000:])
    for f in folders:
        assert own_files(str(copy / f)) == committed[f], f"{f}: other files written than committed"
        tables = [n for n in committed[f] if not n.endswith(".png")]
        _, differ, errors = filecmp.cmpfiles(os.path.join(runs.ROOT, f), copy / f, tables, shallow=False)
        assert not differ and not errors, f"{f}: tables that do not redraw identically: {differ + errors}"


def test_a_study_published_inside_another_is_left_out_of_its_tables(tmp_path):
    """results/repose/damping/ lies inside results/repose/: its runs are not repose's, and a folder
    below holding its own summary.csv says so; a plain subfolder of runs is still searched."""
    from postproc import runs as postproc_runs
    for run in ("a", "damping/b", "group/c", "yade/d"):
        (tmp_path / run).mkdir(parents=True)
        (tmp_path / run / "summary.json").write_text("{}")
        (tmp_path / run / "analysis.json").write_text("{}")
    (tmp_path / "damping" / "summary.csv").write_text("run\nb\n")
    (tmp_path / "yade" / "summary.csv").write_text("run\nd\n")
    assert [p.relative_to(tmp_path).as_posix() for p in postproc_runs.find_runs(tmp_path)] == ["a", "group/c"]
    assert [p.name for p in postproc_runs.find_runs(tmp_path / "damping")] == ["b"]
    assert published_runs(str(tmp_path)) == {"a", "group/c"}
