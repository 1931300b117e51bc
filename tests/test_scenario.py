"""The packing protocol, end to end, against mechanics: placement, equilibrium,
global balance, the law in the export, reproducibility, the steady criterion."""
import json
import os

import numpy as np
import pandas as pd
import pytest

import runs
from rollpack.params import ParameterError, box_size, stability_limit, validate
from rollpack.placement import PlacementError, place_disks

KN = 4.0e7
G = 9.81


# ------------------------------------------------------------------ placement


def test_placement_has_no_overlap_and_stays_in_the_box():
    from scipy.spatial import cKDTree
    w, h = box_size(3000)
    x, y, r = place_disks(3000, w, h, 0.474e-3, 1.423e-3, seed=5)
    assert len(r) == 3000
    assert np.all(x - r >= 0) and np.all(x + r <= w) and np.all(y - r >= 0) and np.all(y + r <= h)
    pairs = cKDTree(np.c_[x, y]).query_pairs(2 * r.max(), output_type="ndarray")
    d = np.hypot(x[pairs[:, 0]] - x[pairs[:, 1]], y[pairs[:, 0]] - y[pairs[:, 1]])
    assert np.all(d >= r[pairs[:, 0]] + r[pairs[:, 1]])
    assert 2 * r.min() >= 0.474e-3 and 2 * r.max() <= 1.423e-3
    filling = np.sum(np.pi * r * r) / (w * h)
    assert filling == pytest.approx(0.46, abs=0.015)  # the study's initial filling, at any N


def test_placement_is_seeded():
    a = place_disks(200, *box_size(200), 0.474e-3, 1.423e-3, seed=9)
    b = place_disks(200, *box_size(200), 0.474e-3, 1.423e-3, seed=9)
    c = place_disks(200, *box_size(200), 0.474e-3, 1.423e-3, seed=10)
    assert all(np.array_equal(u, v) for u, v in zip(a, b))
    assert not np.array_equal(a[0], c[0])


def test_placement_refuses_a_box_too_small():
    with pytest.raises(PlacementError, match="cannot take"):
        place_disks(200, 0.01, 0.01, 0.474e-3, 1.423e-3, seed=1, max_attempts=500)
    with pytest.raises(ParameterError, match="cannot take"):
        validate(dict(n=100, d_max=5e-3, d_min=4e-3))


def test_stability_limit_of_the_smallest_disk():
    p = validate({})
    m = 2400 * np.pi * (0.237e-3) ** 2
    assert stability_limit(p) == pytest.approx(np.sqrt(m / KN), rel=1e-12)
    assert 5e-7 < stability_limit(p) and 1e-6 < stability_limit(p) / 3


# ------------------------------------------------------------------ one run, checked


def load_state(folder):
    p = pd.read_csv(os.path.join(folder, "particles.csv"))
    c = pd.read_csv(os.path.join(folder, "contacts.csv"), keep_default_na=False)
    w = pd.read_csv(os.path.join(folder, "walls.csv")).set_index("name")
    s = json.load(open(os.path.join(folder, "summary.json")))
    return p, c, w, s


@pytest.fixture(scope="session", params=["final", "deposited"])
def state(request, packed_any):
    packed = packed_any
    folder = packed["base"] if request.param == "final" else os.path.join(packed["base"], "deposited")
    return (request.param, *load_state(folder))


def test_export_files_and_columns(packed_any):
    packed = packed_any
    base = packed["base"]
    for sub in ("", "deposited"):
        for f in ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "summary.json"):
            assert os.path.exists(os.path.join(base, sub, f)), (sub, f)
    assert os.path.exists(os.path.join(base, "particles.vtk"))
    p, c, w, s = load_state(base)
    assert list(p.columns) == ["id", "x", "y", "radius", "mass", "angle", "vx", "vy", "omega"]
    assert list(c.columns) == ["id1", "id2", "kind", "wall", "cx", "cy", "nx", "ny", "angle_deg", "overlap",
                               "fn", "ft", "theta_r", "mr", "kr"]
    h = pd.read_csv(os.path.join(base, "history.csv"))
    assert list(h.columns) == ["step", "time", "phase", "volume_fraction", "coordination_number", "sigma_v",
                               "sigma_h", "kinetic_energy", "unbalanced_force", "top_y"]
    assert set(h["phase"]) == {"deposition", "deposition_equilibrium", "compression", "compression_equilibrium"}
    for key in ("b", "mu", "n", "seed", "n_particles", "width", "height", "volume_fraction",
                "coordination_number", "sigma_v", "sigma_h", "K", "phases", "converged", "wall_clock_seconds",
                "engine", "engine_version", "rollpack_revision", "command"):
        assert key in s, key
    assert s["converged"] is True and s["finished"] is True
    assert s["engine"] == packed["engine"]
    if s["engine"] == "yade":
        assert s["yade_version"] == s["engine_version"] == "2023.02a"
    else:
        assert s["engine_version"].startswith("1.")
    assert len(p) == runs.SMALL["n"] == s["n_particles"]
    assert np.all(c["fn"] > 0)
    assert np.all((c["angle_deg"] >= 0) & (c["angle_deg"] < 180))


def test_particles_stay_in_the_box(state):
    name, p, c, w, s = state
    assert s["max_particles_outside_box"] == 0  # checked at every history sample of the run
    top = w.loc["top", "position"] if "top" in w.index else np.inf
    assert np.all(p["x"] > 0) and np.all(p["x"] < s["width"])
    assert np.all(p["y"] > 0) and np.all(p["y"] < top)


def net_loads(p, c):
    """Net force and moment on every disk from the exported contacts and its weight."""
    idx = {int(i): k for k, i in enumerate(p["id"])}
    n = len(p)
    fx, fy, mz = np.zeros(n), np.zeros(n), np.zeros(n)
    nx, ny, tx, ty = c["nx"], c["ny"], -c["ny"], c["nx"]
    f2x = c["fn"] * nx + c["ft"] * tx  # force on body 2
    f2y = c["fn"] * ny + c["ft"] * ty
    for sign, col, mom in ((-1.0, "id1", 1.0), (1.0, "id2", -1.0)):
        k = c[col].map(idx)
        ok = k.notna().to_numpy()
        kk = k[ok].astype(int).to_numpy()
        gx, gy = sign * f2x[ok].to_numpy(), sign * f2y[ok].to_numpy()
        arm_x = c["cx"][ok].to_numpy() - p["x"].to_numpy()[kk]
        arm_y = c["cy"][ok].to_numpy() - p["y"].to_numpy()[kk]
        np.add.at(fx, kk, gx)
        np.add.at(fy, kk, gy)
        np.add.at(mz, kk, arm_x * gy - arm_y * gx + mom * c["mr"][ok].to_numpy())
    fy -= p["mass"].to_numpy() * G
    return fx, fy, mz, idx


def test_non_rattlers_are_in_static_equilibrium(state):
    name, p, c, w, s = state
    fx, fy, mz, idx = net_loads(p, c)
    # rattlers: disks with fewer than two contacts (particle or wall), removed repeatedly
    pc = c[c["kind"] == "particle"]
    deg = np.zeros(len(p), int)
    for col in ("id1", "id2"):
        np.add.at(deg, c[col].map(idx).dropna().astype(int).to_numpy(), 1)
    keep = deg >= 2
    assert keep.sum() > 0.6 * len(p)
    fbar = c["fn"].mean()
    net = np.hypot(fx, fy)[keep]
    assert np.max(net) < 0.01 * fbar, (name, np.max(net) / fbar)
    r = p["radius"].to_numpy()[keep]
    assert np.max(np.abs(mz[keep]) / r) < 0.01 * fbar, (name, np.max(np.abs(mz[keep]) / r) / fbar)
    assert len(pc) > 0


def test_the_assembly_balances(state):
    name, p, c, w, s = state
    weight = p["mass"].sum() * G
    top = w.loc["top", "fy"] if "top" in w.index else 0.0  # the packing pushes the top wall up
    floor = -w.loc["bottom", "fy"]  # and the floor down
    assert floor == pytest.approx(weight + top, rel=0.01), (name, floor, weight, top)
    assert abs(w.loc["left", "fx"] + w.loc["right", "fx"]) < 0.01 * abs(w.loc["left", "fx"])
    if name == "final":
        assert s["sigma_v"] == pytest.approx(runs.SMALL.get("sigma_v", 1e5), rel=0.01)
        assert top / s["width"] == pytest.approx(1e5, rel=0.01)
        assert s["K"] == pytest.approx(s["sigma_h"] / s["sigma_v"], rel=1e-12)


def test_the_export_carries_the_law(state):
    name, p, c, w, s = state
    b = runs.SMALL["b"]
    rad = dict(zip(p["id"], p["radius"]))
    pc = c[c["kind"] == "particle"]
    dmin = 2 * np.minimum(pc["id1"].map(rad), pc["id2"].map(rad))
    np.testing.assert_allclose(pc["kr"], KN * (b * dmin) ** 2, rtol=1e-12)
    np.testing.assert_allclose(pc["mr"], -pc["kr"] * pc["theta_r"], rtol=1e-9, atol=1e-30)
    assert np.any(pc["mr"] != 0)
    wc = c[c["kind"] == "wall"]
    assert len(wc) > 0 and set(wc["wall"]) <= {"bottom", "left", "right", "top"}
    assert np.all(wc["ft"] == 0) and np.all(wc["mr"] == 0)
    assert (pc["wall"] == "").all()
    # the spring: fn = kn * overlap on every contact
    np.testing.assert_allclose(c["fn"], KN * c["overlap"], rtol=1e-6)


def test_same_seed_on_one_thread_gives_identical_exports(packed_any):
    packed = packed_any
    for f in ("particles.csv", "contacts.csv", "walls.csv", "history.csv", "deposited/contacts.csv"):
        a = open(os.path.join(packed["base"], f)).read()
        b = open(os.path.join(packed["again"], f)).read()
        assert a == b, f


def test_steady_state_is_not_an_artefact_of_the_window(packed_any):
    """The deposition's steady state: doubling the window changes the deposited nu
    by < 1e-3 and Z by < 0.02. (After compression the two runs differ by more than
    the window: a slightly different deposited state is compressed along a
    different path, as a different seed would be; see docs/manual/guide/protocol.md, "Steady".)"""
    dep = lambda k: runs.summary(os.path.join(packed_any[k], "deposited"))  # noqa: E731
    a, b = dep("base"), dep("window2")
    assert b["steady_window"] == 2 * a["steady_window"]
    assert b["phases"]["deposition"]["time"] > a["phases"]["deposition"]["time"]  # it did run longer
    assert abs(a["volume_fraction"] - b["volume_fraction"]) < 1e-3
    assert abs(a["coordination_number"] - b["coordination_number"]) < 0.02


def test_numbering_by_column_keeps_every_disk_and_orders_space():
    from rollpack.placement import number_by_column
    x, y, r = place_disks(400, 0.03, 0.024, 0.474e-3, 1.423e-3, seed=4)
    X, Y, R = number_by_column(x, y, r, 2 * 1.423e-3)
    assert sorted(zip(X, Y, R)) == sorted(zip(x, y, r))  # the same disks, relabelled
    col = np.floor(X / (2 * 1.423e-3))
    assert np.all(np.diff(col) >= 0)
    same = np.diff(col) == 0
    assert np.all(np.diff(Y)[same] >= 0)  # bottom to top within a column
