"""The frictionless limit (mu = 0, b = 0): the best-known answer of the field, and the energy
books that show where a frictionless pile's kinetic energy comes from.

* A frictionless packing at rest is isostatic: with each contact one constraint and each
  disk two degrees of freedom, a rigid packing has 2(M_pp + M_wall)/N >= 4 over its
  backbone, and a packing that has just come to rest under its own weight sits at 4; under
  sigma_v it is pushed past 4 (jamming's Z - 4 ~ sqrt(overlap/d)). Counting only particle
  contacts gives a Z below 4 in a small box, because the walls hold part of the packing.
* Energy: local damping and the contacts can only take energy out of the disks (friction
  takes more; without friction the springs give back what they store, up to the leapfrog's
  error), so total energy falls; and the leapfrog's kinetic energy changes by exactly the
  works of the forces the engine reports, on both engines (rollpack.budget, run by
  scripts/energy_budget.py).
"""
import json
import os
import subprocess

import numpy as np
import pytest

import runs
from rollpack import budget, engines
from rollpack.model import ContactModel, Dynamics
from rollpack.placement import place_disks

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def frictionless(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("frictionless") / "run")
    done = runs.run(out, b=0.0, mu=0.0)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    post = subprocess.run([runs.PY, "-m", "postproc", "analyze", out], capture_output=True, text=True, cwd=ROOT)
    assert post.returncode == 0, post.stderr[-3000:]
    return out


def analysis(folder):
    with open(os.path.join(folder, "analysis.json")) as f:
        return json.load(f)


def test_a_frictionless_packing_comes_to_rest_in_every_phase(frictionless):
    s = runs.summary(frictionless)
    assert s["converged"], s["phases"]
    assert all(ph["converged"] for ph in s["phases"].values())


def test_a_frictionless_packing_at_rest_under_its_weight_is_isostatic(frictionless):
    a = analysis(os.path.join(frictionless, "deposited"))
    n = a["n_particles"] - a["n_rattlers"]
    # 2(M_pp + M_wall)/N = 4 to within a constraint or two of the whole packing
    assert abs(a["coordination_number_with_walls"] - 4.0) <= 4.0 / n, a["coordination_number_with_walls"]
    # the walls carry part of the constraints: particle contacts alone fall short of 4
    assert a["coordination_number"] < 4.0


def test_a_frictionless_packing_under_load_is_hyperstatic(frictionless):
    a = analysis(frictionless)
    assert 4.0 < a["coordination_number_with_walls"] < 4.5, a["coordination_number_with_walls"]
    # and denser than the same packing under its weight alone
    assert a["volume_fraction"] > analysis(os.path.join(frictionless, "deposited"))["volume_fraction"]


def test_the_constraint_count_of_a_small_network():
    """A row of disks on the floor keeps every disk (the floor holds the ends); the same row
    without the floor is stripped end by end to nothing."""
    from postproc import measures
    # a row of 4 disks resting on a wall, each touching its neighbours: 3 contacts + 4 wall
    ids = np.arange(4)
    w = measures.coordination_with_walls(ids, [0, 1, 2], [1, 2, 3], [0, 1, 2, 3])
    assert w == pytest.approx(2 * (3 + 4) / 4)
    # no wall contacts: the ends have degree 1 and go, then the rest: an empty backbone
    assert np.isnan(measures.coordination_with_walls(ids, [0, 1, 2], [1, 2, 3], []))


def _heap(engine, mu):
    width, height = 0.009, 0.0085
    x, y, r = place_disks(40, width, height, 0.474e-3, 1.423e-3, seed=5)
    e = engines.create(engine, ContactModel.study(b=0.0, mu=mu), Dynamics(dt=1e-6, gravity=9.81, damping=0.2))
    e.add_disks(x, y, r)
    for wall, pos in (("bottom", 0.0), ("left", 0.0), ("right", width)):
        e.add_wall(wall, pos)
    e.start()
    return e


def _books(engine, mu):
    """A 40-disk heap collapsing: 3,000 steps with damping sparing gravity, then 3,000 with
    the whole force damped, every force's work booked step by step."""
    e = _heap(engine, mu)
    e.run(20000)

    def energies():
        b = e.snapshot(contacts=False).bodies
        ke = 0.5 * float(np.sum(b["mass"] * (b["vx"] ** 2 + b["vy"] ** 2) + b["inertia"] * b["omega"] ** 2))
        return ke, e.elastic_energy(), float(np.sum(b["mass"] * 9.81 * b["y"]))

    ke0, el0, pe0 = energies()
    books = budget.BudgetEngine(e, 9.81, 1e-6)
    books.run(3000)
    books.set_damp_gravity(True)
    books.run(3000)
    ke1, el1, pe1 = energies()
    w = books.work
    return dict(kinetic=ke1 - ke0, total=(ke1 + el1 + pe1) - (ke0 + el0 + pe0), damping=w["damping"],
                bookkeeping=(ke1 - ke0) - (w["contact"] + w["gravity"] + w["damping"]),
                contact_loss=-(w["contact"] + el1 - el0) + w["walls"], scale=sum(abs(v) for v in w.values()))


@pytest.fixture(scope="module")
def books():
    return {(eng, mu): _books(eng, mu) for eng in ("native", "yade") for mu in (0.0, 0.36)}


@pytest.mark.parametrize("engine", ["native", "yade"])
@pytest.mark.parametrize("mu", [0.0, 0.36])
def test_the_kinetic_energy_changes_by_the_works_of_the_reported_forces(books, engine, mu):
    b = books[(engine, mu)]
    assert abs(b["bookkeeping"]) <= 1e-10 * b["scale"], b


@pytest.mark.parametrize("engine", ["native", "yade"])
@pytest.mark.parametrize("mu", [0.0, 0.36])
def test_damping_and_contacts_only_take_energy_out(books, engine, mu):
    b = books[(engine, mu)]
    assert b["damping"] < 0
    assert b["total"] < 0
    assert b["contact_loss"] >= -1e-3 * abs(b["damping"]), b
    if mu == 0:  # frictionless springs give back what they store, up to the leapfrog's error
        assert b["contact_loss"] <= 1e-2 * abs(b["damping"]), b
    else:  # friction takes out a share of its own
        assert b["contact_loss"] >= 1e-2 * abs(b["damping"]), b


@pytest.mark.parametrize("mu", [0.0, 0.36])
def test_both_engines_keep_the_same_books(books, mu):
    a, b = books[("native", mu)], books[("yade", mu)]
    for k in ("kinetic", "total", "damping", "contact_loss"):
        assert a[k] == pytest.approx(b[k], rel=1e-6, abs=1e-12 * a["scale"]), k
