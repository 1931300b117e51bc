"""Synthetic rollpack run folders and networks whose answers are known.

Used by tests/test_postproc.py; reusable by other tests, e.g.::

    from synthetic import write_run, write_sweep
    expected = write_run(tmp_path / "run", b=0.05, mu=0.36, seed=1)

A synthetic run is *not* a mechanically consistent packing: particles sit on
a jittered triangular lattice, a random fraction of its Delaunay edges are
contacts, normal forces follow fn = f0 (1 - A cos 2θ) X with X ~ Gamma(2,
1/2), wall forces are set so that K is the requested value, and the box
height is chosen to give the requested volume fraction.  The defaults make
ν, Z and K fall and A grow with b, more so at larger μ, with K close to the
paper's K = 0.997 - 1.391 A, so the sweep trends come out as in the paper.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import Delaunay

#: YADE-like numbering: walls are bodies 0-3, particles start at 4.
WALL_IDS = {"bottom": 0, "left": 1, "right": 2, "top": 3}
FIRST_PARTICLE_ID = 4


# --------------------------------------------------------------------------
# networks
# --------------------------------------------------------------------------

def periodic_hex_network(nx: int = 10, ny: int = 8, radius: float = 1e-3):
    """Periodic triangular lattice of equal disks, every disk has 6 contacts.

    Returns (particles, contacts, width, height) with width = 2 r nx and
    height = sqrt(3) r ny, so the exact area fraction is pi / (2 sqrt 3).
    ``ny`` must be even for the lattice to close periodically.
    """
    assert ny % 2 == 0
    i, k = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    i, k = i.ravel(), k.ravel()
    x = radius * (1 + 2 * i + (k % 2))
    y = radius * (1 + math.sqrt(3) * k)
    idx = lambda ii, kk: (kk % ny) * nx + (ii % nx)  # noqa: E731
    odd = k % 2
    # Forward neighbours only (right, upper-left, upper-right) so that each
    # contact is listed once: 3 per particle, M = 3N, Z = 6.
    id1 = np.concatenate([idx(i, k)] * 3)
    id2 = np.concatenate([idx(i + 1, k), idx(i - 1 + odd, k + 1), idx(i + odd, k + 1)])
    angle = np.repeat([0.0, 120.0, 60.0], len(i))
    particles = pd.DataFrame({"id": np.arange(nx * ny), "x": x, "y": y,
                              "radius": radius})
    contacts = pd.DataFrame({"id1": id1, "id2": id2, "kind": "particle", "wall": "",
                             "angle_deg": angle, "fn": 1.0})
    return particles, contacts, 2 * radius * nx, math.sqrt(3) * radius * ny


def finite_hex_positions(nx: int, ny: int, radius: float = 1e-3) -> np.ndarray:
    """(N, 2) centres of an nx-by-ny patch of a triangular lattice (m)."""
    i, k = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    i, k = i.ravel(), k.ravel()
    return np.stack([radius * (1 + 2 * i + (k % 2)),
                     radius * (1 + math.sqrt(3) * k)], axis=1)


def network_with_rattlers(nx: int = 6, ny: int = 6):
    """Rigid periodic hex core plus known rattlers and one non-rattler bridge.

    Returns (particle_ids, id1, id2, expected) where expected has
    coordination_number, coordination_number_all and rattler_fraction.
    """
    parts, cont, _, _ = periodic_hex_network(nx, ny)
    ids = list(parts["id"])
    e1, e2 = list(cont["id1"]), list(cont["id2"])
    n_core, m_core = len(ids), len(e1)
    nxt = n_core
    rattlers = 0
    # Dangling chains of length 1..4: each needs as many removal passes.
    for length, anchor in zip((1, 2, 3, 4), (0, 5, 11, 17)):
        prev = anchor
        for _ in range(length):
            ids.append(nxt)
            e1.append(prev)
            e2.append(nxt)
            prev = nxt
            nxt += 1
        rattlers += length
    # A Y-shaped dangling tree: the branch point has 3 contacts at first.
    ids += [nxt, nxt + 1, nxt + 2]
    e1 += [3, nxt, nxt]
    e2 += [nxt, nxt + 1, nxt + 2]
    nxt += 3
    rattlers += 3
    # Isolated particles (no contact at all).
    ids += [nxt, nxt + 1]
    nxt += 2
    rattlers += 2
    # A bridge held by exactly two core particles stays in the backbone.
    ids.append(nxt)
    e1 += [1, 2]
    e2 += [nxt, nxt]
    nxt += 1
    n_all, m_all = len(ids), len(e1)
    expected = {
        "coordination_number": 2 * (m_core + 2) / (n_core + 1),
        "coordination_number_all": 2 * m_all / n_all,
        "rattler_fraction": rattlers / n_all,
        "n_rattlers": rattlers,
    }
    return np.array(ids), np.array(e1), np.array(e2), expected


def cos2_forces(n: int, A: float, rng, mean: float = 1.0, angles=None):
    """Angles (deg) and forces fn = mean (1 - A cos 2θ) X, X ~ Gamma(2, 1/2)."""
    theta = rng.uniform(0.0, 180.0, n) if angles is None else np.asarray(angles)
    x = rng.gamma(2.0, 0.5, len(theta))
    return theta, mean * (1.0 - A * np.cos(np.radians(2 * theta))) * x


def anisotropic_angles(n: int, a_c: float, theta_c: float, rng) -> np.ndarray:
    """Angles (deg) in [0,180) with density ∝ 1 + a_c cos 2(θ - θ_c), |a_c| ≤ 1."""
    out = np.empty(0)
    while len(out) < n:  # rejection sampling
        t = rng.uniform(0.0, 180.0, 2 * n)
        keep = rng.uniform(0.0, 1.0 + abs(a_c), 2 * n) < \
            1.0 + a_c * np.cos(np.radians(2 * (t - theta_c)))
        out = np.concatenate([out, t[keep]])
    return out[:n]


# --------------------------------------------------------------------------
# run folders
# --------------------------------------------------------------------------

def model(b: float, mu: float) -> dict:
    """Target ν, contact keep-fraction, A and K of a synthetic run."""
    s = b / (b + 0.05)
    A = 0.12 + 0.45 * mu * s
    return {"nu": 0.835 - 0.09 * mu * s, "keep": 0.68 - 0.22 * mu * s,
            "A": A, "K": 0.997 - 1.391 * A}


def write_run(path, b: float = 0.05, mu: float = 0.36, seed: int = 0,
              nx: int = 18, ny: int = 18, radius: float = 1e-3,
              nu: float | None = None, A: float | None = None, K: float | None = None,
              keep: float | None = None, sigma_v: float = 1.0e4,
              top_force: bool = True, angle_column: bool = True,
              deposited: bool = False, engine: str | None = None) -> dict:
    """Write a synthetic run folder; returns the values it was built with.

    Returns a dict with nu, A, K, sigma_v, sigma_h (N/m), width, height (m),
    n_particles.  ``top_force=False`` writes a top wall that carries no force
    (as after deposition); ``angle_column=False`` omits contacts.angle_deg.
    """
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([seed, int(round(b * 1e4)), int(round(mu * 1e4))])
    target = model(b, mu)
    nu = target["nu"] + rng.normal(0, 0.002) if nu is None else nu
    A = target["A"] + rng.normal(0, 0.01) if A is None else A
    K = target["K"] + rng.normal(0, 0.005) if K is None else K
    keep = target["keep"] if keep is None else keep

    xy = finite_hex_positions(nx, ny, radius)
    xy = xy + rng.uniform(-0.9, 0.9, xy.shape) * radius
    r = radius * rng.uniform(0.8, 1.0, len(xy))
    n = len(xy)
    ids = np.arange(n) + FIRST_PARTICLE_ID
    width = 2 * radius * nx + radius
    height = float(np.pi * np.sum(r ** 2) / (width * nu))

    # Delaunay edges of the jittered lattice: ~6 neighbours per particle with
    # continuously spread directions (long hull edges dropped).
    simplices = Delaunay(xy).simplices
    edges = np.sort(np.concatenate([simplices[:, [0, 1]], simplices[:, [1, 2]],
                                    simplices[:, [0, 2]]]), axis=1)
    pairs = np.unique(edges, axis=0)
    pairs = pairs[np.linalg.norm(xy[pairs[:, 1]] - xy[pairs[:, 0]], axis=1) < 3.0 * radius]
    pairs = pairs[rng.uniform(size=len(pairs)) < keep]
    d = xy[pairs[:, 1]] - xy[pairs[:, 0]]
    normal = d / np.linalg.norm(d, axis=1)[:, None]
    angle = np.degrees(np.arctan2(normal[:, 1], normal[:, 0])) % 180.0
    _, fn = cos2_forces(len(pairs), A, rng, mean=sigma_v * radius, angles=angle)

    # Wall contacts for the particles nearest each wall.
    wall_rows = []
    for name, axis, side in (("bottom", 1, 0), ("left", 0, 0), ("right", 0, 1), ("top", 1, 1)):
        coord = xy[:, axis]
        sel = np.flatnonzero(coord < coord.min() + radius) if side == 0 else \
            np.flatnonzero(coord > coord.max() - radius)
        nvec = np.zeros((len(sel), 2))
        nvec[:, axis] = -1.0 if side == 0 else 1.0
        wall_rows.append(pd.DataFrame({
            "id1": ids[sel], "id2": WALL_IDS[name], "kind": "wall", "wall": name,
            "cx": xy[sel, 0], "cy": xy[sel, 1], "nx": nvec[:, 0], "ny": nvec[:, 1],
            "angle_deg": np.degrees(np.arctan2(nvec[:, 1], nvec[:, 0])) % 180.0,
            "fn": 0.0 if (name == "top" and not top_force) else sigma_v * radius,
        }))
    contacts = pd.DataFrame({
        "id1": ids[pairs[:, 0]], "id2": ids[pairs[:, 1]], "kind": "particle", "wall": "",
        "cx": xy[pairs, 0].mean(axis=1), "cy": xy[pairs, 1].mean(axis=1),
        "nx": normal[:, 0], "ny": normal[:, 1], "angle_deg": angle, "fn": fn})
    # contacts.csv lists force-carrying contacts only.
    contacts = pd.concat([contacts] + [w[w["fn"] > 0] for w in wall_rows],
                         ignore_index=True)
    m = len(contacts)
    contacts = contacts.assign(overlap=1e-3 * radius, ft=0.1 * contacts["fn"],
                               theta_r=rng.normal(0, 1e-3, m), kr=1e-3,
                               mr=rng.normal(0, 1e-6, m))
    cols = ["id1", "id2", "kind", "wall", "cx", "cy", "nx", "ny", "angle_deg", "overlap",
            "fn", "ft", "theta_r", "mr", "kr"]
    if not angle_column:
        cols.remove("angle_deg")
    contacts[cols].to_csv(path / "contacts.csv", index=False)

    mass = 2650.0 * np.pi * r ** 2
    pd.DataFrame({"id": ids, "x": xy[:, 0], "y": xy[:, 1], "radius": r, "mass": mass,
                  "angle": rng.uniform(0, 2 * np.pi, n), "vx": rng.normal(0, 1e-6, n),
                  "vy": rng.normal(0, 1e-6, n), "omega": rng.normal(0, 1e-4, n)}
                 ).to_csv(path / "particles.csv", index=False)

    sv = sigma_v if top_force else 0.0
    sigma_h = K * sigma_v
    weight = 9.81 * mass.sum()
    x0, x1 = xy[:, 0].min() - radius, xy[:, 0].max() + radius
    y0 = xy[:, 1].min() - radius
    pd.DataFrame({"name": ["bottom", "left", "right", "top"],
                  "position": [y0, x0, x1, y0 + height],
                  "fx": [0.0, -sigma_h * height, sigma_h * height, 0.0],
                  "fy": [-(sv * width + weight), 0.0, 0.0, sv * width]}
                 ).to_csv(path / "walls.csv", index=False)

    phases = ["placement"] * 5 + ["deposition"] * 20 + ["compression"] * 20 + ["relaxation"] * 15
    t = np.linspace(0.0, 1.0, len(phases))
    ramp = 1 - np.exp(-6 * t)
    comp = np.clip((t - 25 / 60) / (20 / 60), 0, 1)
    pd.DataFrame({"step": np.arange(len(t)) * 1000, "time": t, "phase": phases,
                  "volume_fraction": nu * (0.6 + 0.4 * ramp),
                  "coordination_number": 4.0 * ramp,
                  "sigma_v": sv * comp, "sigma_h": sigma_h * comp * bool(top_force),
                  "kinetic_energy": 1e-3 * np.exp(-8 * t),
                  "unbalanced_force": 0.5 * np.exp(-8 * t),
                  "top_y": y0 + height * (1.3 - 0.3 * comp)}
                 ).to_csv(path / "history.csv", index=False)

    summary = {"b": b, "mu": mu, "n": n, "seed": seed, "n_particles": n,
               "width": width, "height": height, "volume_fraction": nu,
               "coordination_number": float("nan"), "sigma_v": sv,
               "sigma_h": sigma_h if top_force else 0.0,
               "K": K if top_force else None, "converged": True,
               "generator": "tests/synthetic.py", **({"engine": engine} if engine else {})}
    with open(path / "summary.json", "w") as fh:
        json.dump({k: (None if isinstance(v, float) and math.isnan(v) else v)
                   for k, v in summary.items()}, fh, indent=2)

    if deposited:
        write_run(path / "deposited", b=b, mu=mu, seed=seed, nx=nx, ny=ny,
                  radius=radius, nu=nu - 0.01, A=0.0, K=K, keep=min(1.0, keep + 0.05),
                  sigma_v=sigma_v, top_force=False)
    return {"nu": nu, "A": A, "K": K if top_force else math.nan, "sigma_v": sv,
            "sigma_h": sigma_h, "width": width, "height": height, "n_particles": n}


def write_sweep(root, bs=(0.0, 0.05, 0.15), mus=(0.08, 0.36, 0.70),
                seeds=(0,), extra_seeds=(), **kw) -> dict:
    """Write runs root/mu<mu>/b<b>/seed<seed>; ``extra_seeds`` maps to more
    seeds for the listed (mu, b) pairs, e.g. {(0.36, 0.05): (1,)}."""
    root = Path(root)
    out = {}
    extra = dict(extra_seeds)
    for mu in mus:
        for b in bs:
            for seed in tuple(seeds) + tuple(extra.get((mu, b), ())):
                rel = f"mu{mu:g}/b{b:g}/seed{seed}"
                out[rel] = write_run(root / rel, b=b, mu=mu, seed=seed, **kw)
    return out
