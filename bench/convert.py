#!/usr/bin/python3
"""One packing, every engine: a run's exported state written as each engine's own input.

    /usr/bin/python3 bench/convert.py native RUN_FOLDER OUT.native.npz [neighbour_skin]
    /usr/bin/python3 bench/convert.py yade   RUN_FOLDER OUT_PREFIX [verlet_dist [exact,stock,none]]
                                               (writes OUT_PREFIX-<mode>.yade.gz)
    /usr/bin/python3 bench/convert.py collapse N FOLDER SIMULATED_SECONDS
                                               (a native run from placement into the collapse, exported)
    /usr/bin/python3 bench/convert.py tile     RUN_FOLDER N OUT.native.npz
                                               (the run's final native checkpoint tiled until it
                                                holds >= N disks, contact histories and all)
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

import json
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


def tile_layout(n: int, n_min: int, width: float, height: float) -> tuple:
    """(columns, rows) of copies of an n-disk box width x height holding at least n_min disks:
    a full rectangle as near a square as the copy count allows (every slot filled: a packing
    pressed to the study's stress springs apart into an empty one)."""
    wanted = -(-n_min // n)
    cols = max(1, min(wanted, round(math.sqrt(wanted * height / width))))
    return cols, -(-wanted // cols)


def final_checkpoint(folder: str) -> str:
    """A finished native run's last checkpoint (its final state, contact histories included)."""
    import glob
    found = sorted(glob.glob(os.path.join(folder, "checkpoint", "scene-*.native.npz")))
    if not found:
        raise ValueError(f"{folder} has no native checkpoint to tile")
    return found[-1]


#: what a mirror image does to each array of a checkpoint: a reflection across a vertical line
#: flips the x components, one across a horizontal line the y components, and either one the
#: sense of every rotation (angles, angular velocities, torques, rolling references, moments)
_X_PARTS = {"bodies": ("vx", "fx"), "contacts": ("nx", "nox", "normal_force_x", "shear_force_x", "fx")}
_Y_PARTS = {"bodies": ("vy", "fy"), "contacts": ("ny", "noy", "normal_force_y", "shear_force_y", "fy")}
_ROTATIONS = {"bodies": ("qz", "theta", "omega", "torque"),
              "contacts": ("theta_r", "moment", "t1", "t2", "q10z", "q20z")}


def _tile_source(path_in: str, meta: dict, st: dict) -> tuple:
    """(disks, wall ids by name, wall positions by name) of a checkpoint to tile."""
    n = len(st["bodies"]["x"])
    ids = {name: int(v) for name, v in meta["walls"].items()}
    pos = {name: float(st["walls"]["position"][wid - n]) for name, wid in ids.items()}
    if not {"bottom", "left", "right", "top"} <= set(pos):
        raise ValueError(f"{path_in}: tiling needs the four walls, found {sorted(pos)}")
    return n, ids, pos


def tiled_count(path_in: str, n_min: int) -> int:
    """The disks tile_checkpoint(path_in, n_min, ...) would write, without writing them: whole
    copies only, so sizes asked below the next copy's worth all give the same packing."""
    from rollpack.engines.native import read_checkpoint
    meta, st = read_checkpoint(path_in)
    n, _, pos = _tile_source(path_in, meta, st)
    cols, rows = tile_layout(n, n_min, pos["right"] - pos["left"], pos["top"] - pos["bottom"])
    return cols * rows * n


def tile_checkpoint(path_in: str, n_min: int, path_out: str) -> int:
    """A native checkpoint of copies of a settled one, for throughput against N (section 7).

    Copies lie side by side and stacked (tile_layout), each the mirror image of its neighbours
    across the seam between them (a copy's disks then meet, at the seam, the images of the
    very disks that pressed on the wall there: the seam carries the wall's load, and nothing
    springs apart). Every contact of every copy is kept with its history (shear spring,
    rolling reference, stiffnesses), mirrored with it, so each copy stays as settled as the
    original. Contacts with walls now inside the packing are dropped; the pairs across the
    seams form in the first step. Ids run copy by copy. The top wall's servo is dropped (the
    wall held still, as in section 1); gravity does not mirror, but a disk's weight is some
    10^-4 of its contact forces at the study's stress. Returns the disk count."""
    from rollpack.engines.native import read_checkpoint
    meta, st = read_checkpoint(path_in)
    b, w, c = st["bodies"], st["walls"], st["contacts"]
    n, ids, pos = _tile_source(path_in, meta, st)
    x0, y0 = pos["left"], pos["bottom"]
    width, height = pos["right"] - x0, pos["top"] - y0
    cols, rows = tile_layout(n, n_min, width, height)
    copies = cols * rows
    N = copies * n
    name_of = {wid: name for name, wid in ids.items()}
    mirror_name = {"left": "right", "right": "left", "bottom": "top", "top": "bottom"}

    def place(part: str, arrays: dict, row: int, col: int) -> dict:
        """The arrays of one copy: shifted to its slot, mirrored when its column (row) is odd."""
        fx, fy = col % 2 == 1, row % 2 == 1
        out = {}
        for k, v in arrays.items():
            v = np.array(v, copy=True)
            if k in ("x", "cx"):
                v = x0 + (col + 1) * width - (v - x0) if fx else v + col * width
            elif k in ("y", "cy"):
                v = y0 + (row + 1) * height - (v - y0) if fy else v + row * height
            if (fx and k in _X_PARTS.get(part, ())) or (fy and k in _Y_PARTS.get(part, ())):
                v = -v
            if (fx != fy) and k in _ROTATIONS.get(part, ()):
                v = -v
            out[k] = v
        return out

    bodies = [place("bodies", b, *divmod(q, cols)) for q in range(copies)]
    arrays = {f"bodies/{k}": np.concatenate([p[k] for p in bodies]) for k in b}
    walls = {k: np.array(v, copy=True) for k, v in w.items()}
    for name, wid in ids.items():
        k = wid - n
        walls["position"][k] = (x0 + cols * width if name == "right" else
                                y0 + rows * height if name == "top" else pos[name])
        for f in ("vx", "vy", "fx", "fy", "torque"):
            walls[f][k] = 0.0
    arrays.update({f"walls/{k}": v for k, v in walls.items()})
    j = np.asarray(c["j"])
    wall_name = np.array([name_of.get(int(x), "") for x in j])
    parts = {k: [] for k in c}
    for q in range(copies):
        row, col = divmod(q, cols)
        # where each of the copy's own walls now is: its mirror's side in a mirrored copy
        side = {nm: (mirror_name[nm] if (nm in ("left", "right") and col % 2) or
                     (nm in ("bottom", "top") and row % 2) else nm) for nm in ids}
        outer = {"left": col == 0, "right": col == cols - 1, "bottom": row == 0, "top": row == rows - 1}
        keep = np.array([nm == "" or outer[side[nm]] for nm in wall_name])
        off = q * n
        sub = place("contacts", {k: np.asarray(v)[keep] for k, v in c.items()}, row, col)
        new_wall = {ids[nm]: ids[side[nm]] - n + N for nm in ids}
        for k, v in sub.items():
            if k in ("i", "id1", "id2", "j"):
                # disks shift by the copy's offset; a wall becomes the outer wall on its side
                v = np.array([new_wall[int(x)] if x >= n else int(x) + off for x in v], dtype=v.dtype)
            parts[k].append(v)
    arrays.update({f"contacts/{k}": np.concatenate(v) for k, v in parts.items()})
    meta = dict(meta, walls={name: wid - n + N for name, wid in ids.items()},
                scalars=dict(meta["scalars"], servos=[]))
    tmp = path_out + ".tmp.npz"
    np.savez(tmp, meta=np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8), **arrays)
    os.replace(tmp, path_out)
    return N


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
        tile_checkpoint(final_checkpoint(folder), int(out), argv[3])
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
