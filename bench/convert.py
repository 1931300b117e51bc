#!/usr/bin/python3
"""One packing, every engine: a run's exported state written as each engine's own input.

    /usr/bin/python3 bench/convert.py native RUN_FOLDER OUT.native.npz [neighbour_skin]
    /usr/bin/python3 bench/convert.py yade   RUN_FOLDER OUT_PREFIX [verlet_dist [exact,stock,none]]
                                               (writes OUT_PREFIX-<mode>.yade.gz)
    /usr/bin/python3 bench/convert.py collapse N FOLDER SIMULATED_SECONDS
                                               (a native run from placement into the collapse, exported)
    /usr/bin/python3 bench/convert.py tile     RUN_FOLDER N OUT.native.npz
                                               (the run's packing tiled until it holds >= N disks)
    (LAMMPS: write_lammps(), pure Python, called by bench.py)

The source is what a run exports (particles.csv: x, y, radius, angle, vx, vy, omega of every
disk; walls.csv: the walls' positions), so any engine's run can feed any engine, whatever the
version of the engine that made it. What is carried over is the bodies only: positions, radii,
orientations and velocities, and the walls where they stand (the top wall held still, no
servo). Contacts are not carried over: they re-form in the first step from the overlaps, with
the tangential springs and the rolling rotations starting from zero. That is enough for a
throughput benchmark (the same bodies, the same contact count within a step), not for
resuming a run.

The benchmark's law and dynamics are the fixtures' own: b = 0.05, mu = 0.36 (the study's
springs and density), dt = 5e-7 s, gravity 9.81 m/s**2, local damping 0.2.
"""
from __future__ import annotations

import math
import os
import sys

import numpy as np

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)

B, MU, SEED = 0.05, 0.36, 1
DT, GRAVITY, DAMPING = 5e-7, 9.81, 0.2
WALL_ORDER = ("bottom", "left", "right", "top")
#: YADE's rolling modes: the study's law, YADE's stock (alphaKr-based) kr, no moments
YADE_MODES = ("exact", "stock", "none")


def model():
    from rollpack.model import ContactModel
    return ContactModel.study(b=B, mu=MU)


def dynamics():
    from rollpack.model import Dynamics
    return Dynamics(dt=DT, gravity=GRAVITY, damping=DAMPING)


def read_state(folder: str) -> dict:
    """The bodies and walls of an exported state (a run folder or its deposited/)."""
    import pandas as pd
    p = pd.read_csv(os.path.join(folder, "particles.csv"))
    w = pd.read_csv(os.path.join(folder, "walls.csv"))
    state = {k: p[k].to_numpy(float) for k in ("x", "y", "radius", "angle", "vx", "vy", "omega")}
    state["walls"] = {str(n): float(pos) for n, pos in zip(w["name"], w["position"])}
    missing = [n for n in ("bottom", "left", "right") if n not in state["walls"]]
    if missing:
        raise ValueError(f"{folder}/walls.csv has no {', '.join(missing)} wall")
    return state


def build(name: str, state: dict, **options):
    """An engine of `name` holding the state's bodies and walls, through the engine seam."""
    from rollpack import engines
    eng = engines.create(name, model(), dynamics(), **options)
    eng.add_disks(state["x"], state["y"], state["radius"])
    for w in WALL_ORDER:
        if w in state["walls"]:
            eng.add_wall(w, state["walls"][w])
    eng.start()
    for i in range(len(state["x"])):
        eng.set_disk(i, angle=float(state["angle"][i]), vx=float(state["vx"][i]), vy=float(state["vy"][i]),
                     omega=float(state["omega"][i]))
    return eng


def tile(state: dict, n_min: int) -> dict:
    """A large packing made of copies of a settled one, for throughput against N: copies side by
    side (each shifted by the box width) in rows stacked by the box height, as square an
    arrangement as the copy count allows, until the packing holds at least n_min disks. Each
    copy was pressed against its own walls, so copies touch at the seams without overlapping;
    the inner walls are dropped and the outer ones kept. Ids run copy by copy, row by row, as
    the protocol's placement numbers them (neighbours have nearby ids)."""
    walls = state["walls"]
    n = len(state["x"])
    if "top" not in walls:
        raise ValueError("tiling needs a state with a top wall (the box height)")
    width, height = walls["right"] - walls["left"], walls["top"] - walls["bottom"]
    copies = -(-n_min // n)
    # rows x columns near a square box: columns*width ~ rows*height
    cols = max(1, min(copies, round(math.sqrt(copies * height / width))))
    rows = -(-copies // cols)
    out = {k: [] for k in ("x", "y", "radius", "angle", "vx", "vy", "omega")}
    for k in range(copies):
        row, col = divmod(k, cols)
        for key in out:
            v = state[key]
            if key == "x":
                v = v + col * width
            elif key == "y":
                v = v + row * height
            out[key].append(v)
    tiled = {key: np.concatenate(v) for key, v in out.items()}
    used_cols = min(cols, copies)
    tiled["walls"] = {"bottom": walls["bottom"], "left": walls["left"],
                      "right": walls["left"] + used_cols * width, "top": walls["bottom"] + rows * height}
    return tiled


def build_native(state: dict, **options):
    """The native engine holding the state, as build("native", ...) makes it, but with the
    disks' orientations and velocities written in one set_state instead of disk by disk (the
    adapter's set_disk copies every body each call: hours at a million disks)."""
    from rollpack import engines
    eng = engines.create("native", model(), dynamics(), **options)
    eng.add_disks(state["x"], state["y"], state["radius"])
    for w in WALL_ORDER:
        if w in state["walls"]:
            eng.add_wall(w, state["walls"][w])
    eng.start()
    st = eng._e.get_state()
    b = st["bodies"]
    a = np.asarray(state["angle"], float)
    b["qw"], b["qz"] = np.cos(0.5 * a), np.sin(0.5 * a)
    b["theta"] = 2.0 * np.arctan2(b["qz"], b["qw"])
    for k, src in (("vx", "vx"), ("vy", "vy"), ("omega", "omega")):
        b[k] = np.asarray(state[src], float)
    eng._e.set_state(st)
    return eng


def to_native(folder: str, path: str, neighbour_skin: float = -0.5) -> None:
    build("native", read_state(folder), neighbour_skin=neighbour_skin).save(path)


def yade_paths(prefix: str) -> dict:
    return {m: f"{prefix}-{m}.yade.gz" for m in YADE_MODES}


def to_yade(folder: str, prefix: str, verlet_dist: float = -0.5, modes=YADE_MODES) -> None:
    """One YADE scene per rolling mode (the mode lives in the materials and the engine list)."""
    state = read_state(folder)
    for m in modes:
        build("yade", state, verlet_dist=verlet_dist, rolling_mode=m).save(yade_paths(prefix)[m])


# ------------------------------------------------------------------ LAMMPS

def lammps_rolling_stiffness(kn: float = 4.0e7, b: float = B) -> float:
    """k_roll [N/m] of LAMMPS' `rolling sds` giving rollpack's kr = kn*(b*d_min)**2 for two equal
    disks: sds turns the rolling displacement xi = R_eff*theta into a force k_roll*xi acting at
    arm R_eff, so kr = k_roll*R_eff**2 with R_eff = r/2 and d_min = 2r: k_roll = 16*b**2*kn
    (for unequal disks LAMMPS' kr follows R_eff, rollpack's d_min: the nearest law it has)."""
    return 16.0 * b * b * kn


def lammps_damping(kn: float, r: np.ndarray, areal_density: float, ratio: float) -> float:
    """eta_n0 [1/s] of LAMMPS' `damping mass_velocity` (F = -eta_n0*m_eff*v_n) giving a contact
    between two disks of the mean radius the damping ratio `ratio`: 2*ratio*sqrt(kn/m_eff)."""
    m_eff = 0.5 * areal_density * math.pi * float(np.mean(r)) ** 2
    return 2.0 * ratio * math.sqrt(kn / m_eff)


def write_lammps(state: dict, data_path: str, input_path: str, kn: float = 4.0e7, ks: float = 1.0e7,
                 mu: float = MU, b: float = B, areal_density: float = 2400.0, dt: float = DT,
                 gravity: float = GRAVITY, skin_fraction: float = 0.5, damping_ratio: float = DAMPING) -> None:
    """A LAMMPS data file of the state and the input that steps it (serial, `lmp -in`).

    The law: pair_style granular with hooke normal (kn), linear_history tangential (ks, Coulomb
    mu), rolling sds (k_roll from lammps_rolling_stiffness, no rolling damping, a Coulomb cap of
    1e3 so that it never slides: rollpack's moment has no threshold); walls by fix wall/gran with
    the same normal spring and no friction; 2-D: dimension 2, atom_style sphere, masses set as
    discs (density/disc: rho_A*pi*r**2), fix nve/sphere disc (I = m*r**2/2), fix enforce2d.
    LAMMPS has no local (Cundall) damping; in its place the contacts are damped (damping
    mass_velocity at `damping_ratio` of critical for the mean disk, tangential the same: x_gamma_t
    = 1), without which the packing, its springs re-formed at zero, rattles apart and loses most
    of its contacts within a few thousand steps. Variables: warmup, steps."""
    x, y, r = state["x"], state["y"], state["radius"]
    n = len(x)
    walls = state["walls"]
    top = walls.get("top", float(np.max(y + r)) + 2 * float(np.max(r)))
    pad = 2 * float(np.max(r))
    zh = 2 * float(np.max(r))
    lines = [f"LAMMPS data file: rollpack packing of {n} disks (bench/convert.py)", "",
             f"{n} atoms", "1 atom types", "",
             f"{walls['left'] - pad!r} {walls['right'] + pad!r} xlo xhi",
             f"{walls['bottom'] - pad!r} {top + pad!r} ylo yhi",
             f"{-zh!r} {zh!r} zlo zhi", "", "Atoms # sphere", ""]
    lines += [f"{i + 1} 1 {2 * r[i]!r} {areal_density!r} {x[i]!r} {y[i]!r} 0.0" for i in range(n)]
    lines += ["", "Velocities", ""]
    lines += [f"{i + 1} {state['vx'][i]!r} {state['vy'][i]!r} 0.0 0.0 0.0 {state['omega'][i]!r}"
              for i in range(n)]
    with open(data_path, "w") as f:
        f.write("\n".join(lines) + "\n")
    skin = skin_fraction * float(np.min(r))
    kroll = lammps_rolling_stiffness(kn, b)
    eta = lammps_damping(kn, r, areal_density, damping_ratio)
    wall_law = f"granular hooke {kn!r} {eta!r} damping mass_velocity tangential linear_nohistory 0.0 0.0"
    script = f"""# rollpack's packing in LAMMPS (bench/convert.py): the nearest law pair_style granular has
units si
dimension 2
boundary f f p
atom_style sphere
comm_modify vel yes
read_data {os.path.basename(data_path)}
set group all density/disc {areal_density!r}
pair_style granular
pair_coeff * * hooke {kn!r} {eta!r} tangential linear_history {ks!r} 1.0 {mu!r} damping mass_velocity &
           rolling sds {kroll!r} 0.0 1000.0
neighbor {skin!r} bin
neigh_modify delay 0 every 1 check yes
fix grav all gravity {gravity!r} vector 0 -1 0
fix integ all nve/sphere disc
fix wx all wall/gran {wall_law} xplane {walls['left']!r} {walls['right']!r}
fix wy all wall/gran {wall_law} yplane {walls['bottom']!r} {top!r}
fix e2d all enforce2d
compute cpa all contact/atom
compute nc all reduce sum c_cpa
thermo_style custom step atoms c_nc
thermo_modify norm no
timestep {dt!r}
run ${{warmup}}
thermo ${{steps}}
run ${{steps}}
"""
    with open(input_path, "w") as f:
        f.write(script)


def collapse_state(n: int, folder: str, simulated: float) -> None:
    """Disks landing and piling up: the protocol's placement of n disks (seed 1) run for
    `simulated` seconds of deposition on the native engine, exported like a run's state."""
    import pandas as pd
    from rollpack import engines
    from rollpack.export import write_csv
    from rollpack.params import DEFAULTS, box_size
    from rollpack.placement import place_disks
    w, h = box_size(n)
    x, y, r = place_disks(n, w, h, DEFAULTS["d_min"], DEFAULTS["d_max"], SEED)
    eng = engines.create("native", model(), dynamics())
    eng.add_disks(x, y, r)
    for name, pos in (("bottom", 0.0), ("left", 0.0), ("right", w)):
        eng.add_wall(name, pos)
    eng.start()
    eng.run(int(round(simulated / DT)))
    s = eng.snapshot(contacts=False)
    os.makedirs(folder, exist_ok=True)
    write_csv(os.path.join(folder, "particles.csv"),
              pd.DataFrame({k: s.bodies[k] for k in ("id", "x", "y", "radius", "mass", "angle", "vx", "vy", "omega")}))
    write_csv(os.path.join(folder, "walls.csv"),
              pd.DataFrame([(k, v, 0.0, 0.0) for k, v in s.wall_positions().items()],
                           columns=["name", "position", "fx", "fy"]))


def main(argv) -> int:
    if len(argv) < 3 or argv[0] not in ("native", "yade", "collapse", "tile"):
        print(__doc__, file=sys.stderr)
        return 2
    kind, folder, out = argv[0], argv[1], argv[2]
    if kind == "collapse":
        collapse_state(int(folder), out, float(argv[3]))
    elif kind == "tile":
        build_native(tile(read_state(folder), int(out))).save(argv[3])
    elif kind == "native":
        to_native(folder, out, *[float(a) for a in argv[3:4]])
    else:
        modes = argv[4].split(",") if len(argv) > 4 else YADE_MODES
        to_yade(folder, out, *[float(a) for a in argv[3:4]], modes=modes)
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    sys.stdout.flush()
    os._exit(code)  # YADE's atexit handlers can hang after a run
