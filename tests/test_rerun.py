"""A run folder answers only for the parameters it was run with, and a scenario refuses a run too
small to measure anything: both before anything is simulated or written.

The stand-in runs are the real entry point (scripts/run.py) in a subprocess, as a user runs it;
the native ones are the two commands a new user tried."""
import json
import math
import os
import subprocess

import pytest

import runs
from rollpack import params, scenarios
from rollpack.scenarios import avalanche, packing, phases
from rollpack.runfolder import differences, recorded_parameters

RUN = os.path.join(runs.ROOT, "scripts", "run.py")
STANDIN = dict(engine="standin", n=30, dt=1e-6, progress_interval=1e9)


def run_py(out, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([runs.PY, RUN, *runs.words(dict(kw, out=str(out)))], capture_output=True, text=True,
                          cwd=runs.ROOT, env=dict(os.environ, OMP_NUM_THREADS="1"), timeout=900)


def files_of(folder) -> dict:
    """Every file below `folder`, path -> bytes (the lock file too: a refused run writes nothing)."""
    out = {}
    for d, _, fs in os.walk(folder):
        for f in fs:
            p = os.path.join(d, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = fh.read()
    return out


def rewrite_summary(folder, change):
    path = os.path.join(folder, "summary.json")
    with open(path) as f:
        s = json.load(f)
    change(s)
    with open(path, "w") as f:
        json.dump(s, f)


# ------------------------------------------------------------------ a finished folder and other parameters


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished stand-in packing, seed 1, mu 0.36."""
    out = tmp_path_factory.mktemp("rerun") / "x"
    r = run_py(out, seed=1, **STANDIN)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    return out


def test_a_finished_folder_asked_for_other_parameters_refuses_naming_both_values(finished):
    before = files_of(finished)
    r = run_py(finished, **dict(STANDIN, seed=2, mu=0.7))
    assert r.returncode == 2, r.stdout[-2000:] + r.stderr[-2000:]
    assert "holds a finished run with other parameters" in r.stderr
    assert "mu=0.36 (asked 0.7)" in r.stderr and "seed=1 (asked 2)" in r.stderr
    assert "nothing to do" not in r.stdout and "placed" not in r.stdout  # nothing ran
    assert files_of(finished) == before  # byte for byte, the lock file included


def test_the_same_parameters_are_nothing_to_do_whatever_the_operational_ones(finished):
    before = files_of(finished)
    r = run_py(finished, **dict(STANDIN, seed=1, threads=2, progress_interval=5.0, checkpoint_interval=1.0))
    assert r.returncode == 0 and "already holds a finished run; nothing to do" in r.stdout, r.stderr
    after = files_of(finished)
    # only the lock names the process that held it last
    assert {k: v for k, v in after.items() if k != ".lock"} == {k: v for k, v in before.items() if k != ".lock"}


def test_a_summary_records_its_parameters_apart_from_its_measures(finished):
    s = runs.summary(str(finished))
    asked = params.validate(dict(STANDIN, seed=1, out=str(finished)))
    assert recorded_parameters(s) == asked
    # the summary's sigma_v is the measured stress; the parameter is the target
    assert s["parameters"]["sigma_v"] == params.DEFAULTS["sigma_v"] and s["sigma_v"] != s["parameters"]["sigma_v"]


def test_a_parameter_added_since_the_run_counts_as_its_default(tmp_path, finished):
    folder = tmp_path / "older"
    os.makedirs(folder)
    for name, data in files_of(finished).items():
        os.makedirs(os.path.dirname(folder / name), exist_ok=True)
        (folder / name).write_bytes(data)
    rewrite_summary(folder, lambda s: s["parameters"].pop("ke_tol"))  # a run from before ke_tol existed
    assert differences(runs.summary(str(folder)), params.validate(dict(STANDIN, seed=1))) == []
    r = run_py(folder, **dict(STANDIN, seed=1, ke_tol=2e-4))
    assert r.returncode == 2 and "ke_tol=0.0001 (asked 0.0002)" in r.stderr, r.stderr


def test_an_old_summary_without_its_parameters_is_read_from_its_top_level(tmp_path, finished):
    """Before summaries kept ``parameters``, every parameter stood at the top level, where sigma_v
    holds the measured stress: the rest still decide, sigma_v is taken as asked."""
    old = runs.summary(str(finished))
    old.pop("parameters")
    asked = params.validate(dict(STANDIN, seed=1))
    assert differences(old, asked) == []
    assert differences(old, dict(asked, seed=5)) == [("seed", 1, 5)]
    assert differences(dict(old, finished=False), asked) is None  # an unfinished run is the checkpoint's to judge


def test_the_two_commands_of_a_new_user_on_the_native_engine(tmp_path):
    out = tmp_path / "x"
    first = run_py(out, n=50, seed=1, dt=1e-6)
    assert first.returncode == 0, first.stdout[-2000:] + first.stderr[-2000:]
    s = runs.summary(str(out))
    assert s["converged"] and s["engine"] == "native" and s["seed"] == 1
    before = files_of(out)
    second = run_py(out, n=50, seed=2, mu=0.7, dt=1e-6)
    assert second.returncode == 2 and "seed=1 (asked 2)" in second.stderr and "mu=0.36 (asked 0.7)" in second.stderr
    assert files_of(out) == before


# ------------------------------------------------------------------ a sweep's row whose folder holds another run


def test_a_sweep_row_whose_folder_holds_other_parameters_fails_with_the_message(tmp_path):
    table = tmp_path / "one.table"
    table.write_text("description n seed dt\nrow 30 1 1e-6\n")
    sweep = tmp_path / "sweep"
    name = "b=0.0_mu=0.36_n=30_seed=1_dt=1e-06_engine=standin"
    # the row's folder holds a finished run of another mu (made with an explicit out)
    r = run_py(sweep / name, **dict(STANDIN, mu=0.5))
    assert r.returncode == 0, r.stderr
    before = files_of(sweep / name)
    r = runs.sweep_standin(table, sweep)
    assert r.returncode == 1, r.stdout + r.stderr
    assert "0 finished already, 1 to run" in r.stdout
    assert f"FAILED row at {table}:2 ({name})" in r.stdout and "mu=0.5 (asked 0.36)" in r.stdout
    assert "sweep: 0 of 1 rows finished" in r.stdout
    assert files_of(sweep / name) == before


def test_a_published_row_made_with_other_parameters_is_not_counted_done(tmp_path, finished):
    table = tmp_path / "one.table"
    table.write_text("description n seed dt\nrow 30 1 1e-6\n")
    name = "b=0.0_mu=0.36_n=30_seed=1_dt=1e-06_engine=standin"
    published = tmp_path / "published"
    os.makedirs(published / name)
    s = runs.summary(str(finished))
    s["parameters"]["mu"] = 0.5  # published from a run of another mu
    (published / name / "summary.json").write_text(json.dumps(s))
    from rollpack import sweep as sw
    t = sw.read_table(str(table))
    assert sw.row_done(str(published / name), t.rows[0], "standin") is False
    s["parameters"]["mu"] = 0.36
    (published / name / "summary.json").write_text(json.dumps(s))
    assert sw.row_done(str(published / name), t.rows[0], "standin") is True


# ------------------------------------------------------------------ the smallest run a scenario can measure


@pytest.mark.parametrize("name", sorted(scenarios.SCENARIOS))
def test_every_scenario_refuses_a_run_below_its_smallest_naming_n_and_the_bound(tmp_path, name):
    sc = scenarios.SCENARIOS[name]
    bound = sc.smallest.bound(params.validate(dict(scenario=name)))
    assert bound > 1 and sc.smallest.why
    out = tmp_path / "small"
    r = run_py(out, **dict(STANDIN, scenario=name, n=bound - 1))
    assert r.returncode == 2, r.stdout + r.stderr
    assert (f"parameter n={bound - 1} is below the smallest run scenario={name} can measure, n >= {bound}"
            in r.stderr)
    assert not os.path.exists(out) or not os.listdir(out)  # refused before the folder was even made
    params.validate(dict(scenario=name, n=bound))  # the bound itself is a run


def test_a_three_disk_biaxial_test_is_refused():
    with pytest.raises(params.ParameterError, match=r"n=3 is below the smallest run scenario=biaxial"):
        params.validate(dict(scenario="biaxial", n=3))


@pytest.mark.parametrize("aspect", [1.0, 2.0, 4.0, 8.0])
def test_the_tilted_layer_bound_is_the_fewest_disks_whose_surface_windows_hold_their_columns(aspect):
    """At the bound each surface window is WINDOW_COLUMNS columns of d_max wide or more, one disk
    fewer and it is not: the bound is the geometry's, at any layer_aspect."""
    def columns(n):
        p = params.validate(dict(scenario="avalanche", layer_aspect=aspect, n=max(n, 1000)))
        p["n"] = n
        lo, hi = avalanche.SURFACE_WINDOW
        return (hi - lo) * avalanche.layer_geometry(p)["width"] / p["d_max"]
    p = dict(params.DEFAULTS, scenario="avalanche", layer_aspect=aspect)
    bound = avalanche.smallest_layer(p)
    assert columns(bound) >= avalanche.WINDOW_COLUMNS > columns(bound - 1)
    assert not math.isclose(columns(bound - 1), avalanche.WINDOW_COLUMNS)


def test_only_the_asked_engine_s_own_parameters_and_what_old_native_runs_ran_with_decide():
    """native_rotation means nothing to a YADE run; an old native summary without it turned disks by
    quaternions (the only rotation before the angle variant)."""
    yade = params.validate(dict(engine="yade"))
    assert params.differing(dict(yade, native_rotation="quaternion"), yade) == []
    native = params.validate(dict(engine="native"))
    assert params.differing(dict(native, native_rotation="quaternion"), native) == [
        ("native_rotation", "quaternion", "angle")]
    old = {k: v for k, v in native.items() if k != "native_rotation"}
    old.update(finished=True)
    assert differences(old, native) == [("native_rotation", "quaternion", "angle")]
    assert differences(old, dict(native, native_rotation="quaternion")) == []
