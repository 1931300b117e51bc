"""Exported files of a run (the contract that post-processing reads).

Every file is written by the one atomic writer (rollpack.io): a temporary name in
the same folder, renamed into place, so a reader never sees a truncated CSV or
JSON; JSON has one rule (NaN written as null). SI units throughout.
"""
from __future__ import annotations

import os

import numpy as np
import pandas as pd

from .faults import maybe_die
from .io import atomic_write, json_text

PARTICLE_COLUMNS = ["id", "x", "y", "radius", "mass", "angle", "vx", "vy", "omega"]
CONTACT_COLUMNS = ["id1", "id2", "kind", "wall", "cx", "cy", "nx", "ny", "angle_deg", "overlap",
                   "fn", "ft", "theta_r", "mr", "kr"]
WALL_COLUMNS = ["name", "position", "fx", "fy"]
HISTORY_COLUMNS = ["step", "time", "phase", "volume_fraction", "coordination_number", "sigma_v", "sigma_h",
                   "kinetic_energy", "unbalanced_force", "top_y"]


def history_columns(history: list[dict]) -> list[str]:
    """HISTORY_COLUMNS, then every other key a scenario's samples carry, sorted by name (a resumed
    run's samples come back from JSON with their keys sorted: the file must not depend on it): a
    measure is never dropped (a sample without it leaves its cell empty)."""
    return HISTORY_COLUMNS + sorted({k for m in history for k in m if k not in HISTORY_COLUMNS})


def atomic_write_bytes(path: str, data: bytes | str, fault_point: str | None = None) -> None:
    """rollpack.io.atomic_write with the run's fault injection: with ROLLPACK_KILL_AT set to
    `fault_point` (default: the file's name) the run dies once the temporary file is complete
    and before it is renamed into place (rollpack.faults)."""
    point = fault_point or os.path.basename(path)
    atomic_write(path, data, before_rename=lambda: maybe_die(point))


def atomic_write_text(path: str, text: str, fault_point: str | None = None) -> None:
    atomic_write_bytes(path, text, fault_point)


def write_json(path: str, data: dict, fault_point: str | None = None) -> None:
    """rollpack.io's JSON (strict, sorted keys, NaN and inf written as null), with the fault point."""
    atomic_write_bytes(path, json_text(data), fault_point)


def write_csv(path: str, frame: pd.DataFrame) -> None:
    atomic_write_text(path, frame.to_csv(index=False, float_format="%.17g"))


def contacts_frame(contacts: list[dict]) -> pd.DataFrame:
    """Contacts carrying force (fn > 0), with the normal's direction in [0, 180) deg."""
    df = pd.DataFrame(contacts, columns=[c for c in CONTACT_COLUMNS if c != "angle_deg"])
    df = df[df["fn"] > 0].copy()
    df["angle_deg"] = np.mod(np.degrees(np.arctan2(df["ny"], df["nx"])), 180.0)
    return df[CONTACT_COLUMNS].reset_index(drop=True)


def write_state(folder: str, particles: dict, contacts: list[dict], wall_forces: dict, wall_positions: dict,
                history: list[dict] | None = None, summary: dict | None = None, vtk: bool = False) -> None:
    """Write particles.csv, contacts.csv, walls.csv (and history.csv, summary.json when given,
    and with `vtk` particles.vtk, contacts.vtk and walls.vtk) into `folder`; summary.json goes
    last, so its presence means the rest is complete."""
    os.makedirs(folder, exist_ok=True)
    write_csv(os.path.join(folder, "particles.csv"), pd.DataFrame(particles, columns=PARTICLE_COLUMNS))
    write_csv(os.path.join(folder, "contacts.csv"), contacts_frame(contacts))
    walls = pd.DataFrame([(n, wall_positions[n], *wall_forces[n]) for n in wall_forces], columns=WALL_COLUMNS)
    write_csv(os.path.join(folder, "walls.csv"), walls)
    if history is not None:
        write_csv(os.path.join(folder, "history.csv"), pd.DataFrame(history, columns=history_columns(history)))
    if vtk:
        write_vtk(os.path.join(folder, "particles.vtk"), particles)
        write_contacts_vtk(os.path.join(folder, "contacts.vtk"), particles, contacts)
        write_walls_vtk(os.path.join(folder, "walls.vtk"), particles, wall_forces, wall_positions)
    if summary is not None:
        write_json(os.path.join(folder, "summary.json"), summary)


def write_vtk(path: str, p: dict) -> None:
    """Legacy-VTK point cloud that ParaView opens: one vertex per disk with its
    radius, velocity and angular velocity (draw with a Glyph filter scaled by radius)."""
    n = len(p["id"])
    lines = ["# vtk DataFile Version 3.0", "rollpack disks", "ASCII", "DATASET POLYDATA", f"POINTS {n} double"]
    lines += [f"{x:.17g} {y:.17g} 0" for x, y in zip(p["x"], p["y"])]
    lines += [f"VERTICES {n} {2 * n}"] + [f"1 {k}" for k in range(n)]
    lines += [f"POINT_DATA {n}", "SCALARS radius double 1", "LOOKUP_TABLE default"]
    lines += [f"{r:.17g}" for r in p["radius"]]
    lines += ["SCALARS id int 1", "LOOKUP_TABLE default"] + [str(int(i)) for i in p["id"]]
    lines += ["VECTORS velocity double"] + [f"{vx:.17g} {vy:.17g} 0" for vx, vy in zip(p["vx"], p["vy"])]
    lines += ["SCALARS omega double 1", "LOOKUP_TABLE default"] + [f"{w:.17g}" for w in p["omega"]]
    atomic_write_text(path, "\n".join(lines) + "\n")


#: Each wall's axis (0: x, 1: y) and the sign of its outward normal along it, as in
#: rollpack.scenarios.phases.OUTWARD (not imported: this module stays free of the engines).
_WALL_OUTWARD = {"bottom": (1, -1), "left": (0, -1), "right": (0, 1), "top": (1, 1)}
#: Codes of the contacts.vtk `kind` cell scalar (legacy VTK has no text scalars).
VTK_CONTACT_KINDS = {"particle": 0, "wall": 1}


def _vtk_scalars(name: str, kind: str, values) -> list[str]:
    fmt = (lambda v: str(int(v))) if kind == "int" else (lambda v: f"{v:.17g}")
    return [f"SCALARS {name} {kind} 1", "LOOKUP_TABLE default"] + [fmt(v) for v in values]


def write_contacts_vtk(path: str, p: dict, contacts) -> None:
    """Legacy-VTK force network that ParaView draws over particles.vtk: the disk centres as
    points (particles.vtk's order, with their id), one line per force-carrying (fn > 0)
    particle-particle contact from disk id1 to disk id2, with cell scalars fn [N], ft [N],
    mr [N*m] (the rolling moment) and kind (VTK_CONTACT_KINDS), the values of contacts.csv
    (colour or a Tube filter scaled by fn shows the force chains). Wall contacts are not lines:
    a wall is not a point; walls.vtk carries the walls' forces."""
    n = len(p["id"])
    index = {int(i): k for k, i in enumerate(p["id"])}
    c = contacts_frame(contacts)
    c = c[c["kind"] == "particle"]
    m = len(c)
    lines = ["# vtk DataFile Version 3.0", "rollpack contacts", "ASCII", "DATASET POLYDATA", f"POINTS {n} double"]
    lines += [f"{x:.17g} {y:.17g} 0" for x, y in zip(p["x"], p["y"])]
    if m:  # VTK's reader wants no empty LINES or CELL_DATA section
        lines += [f"LINES {m} {3 * m}"]
        lines += [f"2 {index[int(a)]} {index[int(b)]}" for a, b in zip(c["id1"], c["id2"])]
        lines += [f"CELL_DATA {m}"]
        for col in ("fn", "ft", "mr"):
            lines += _vtk_scalars(col, "double", c[col])
        lines += _vtk_scalars("kind", "int", c["kind"].map(VTK_CONTACT_KINDS))
    lines += [f"POINT_DATA {n}"] + _vtk_scalars("id", "int", p["id"])
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_walls_vtk(path: str, p: dict, wall_forces: dict, wall_positions: dict) -> None:
    """Legacy-VTK walls: one line per wall across the box (bottom and top from the left wall
    to the right one, left and right from the floor to the top wall, or to the highest disk's
    top without one), with cell data fn [N] (the force the disks push the wall with along its
    outward normal, walls.csv's fx or fy) and force [N] (fx, fy), and the walls' names as field
    data (name)."""
    # a box without one of its walls (a heap: no floor, no gate) spans the disks there
    x, y, r = (np.asarray(p[k], dtype=float) for k in ("x", "y", "radius"))
    x0 = wall_positions.get("left", float(np.min(x - r)) if len(r) else 0.0)
    x1 = wall_positions.get("right", float(np.max(x + r)) if len(r) else 0.0)
    y0 = wall_positions.get("bottom", float(np.min(y - r)) if len(r) else 0.0)
    y1 = wall_positions.get("top", float(np.max(y + r)) if len(r) else y0)
    names = [k for k in wall_forces if k in _WALL_OUTWARD]
    ends = {"bottom": ((x0, y0), (x1, y0)), "top": ((x0, y1), (x1, y1)),
            "left": ((x0, y0), (x0, y1)), "right": ((x1, y0), (x1, y1))}
    m = len(names)
    lines = ["# vtk DataFile Version 3.0", "rollpack walls", "ASCII", "DATASET POLYDATA", f"POINTS {2 * m} double"]
    lines += [f"{x:.17g} {y:.17g} 0" for k in names for x, y in ends[k]]
    lines += [f"LINES {m} {3 * m}"] + [f"2 {2 * k} {2 * k + 1}" for k in range(m)]
    lines += [f"CELL_DATA {m}"]
    fn = [_WALL_OUTWARD[k][1] * wall_forces[k][_WALL_OUTWARD[k][0]] for k in names]
    lines += _vtk_scalars("fn", "double", fn)
    lines += ["VECTORS force double"] + [f"{wall_forces[k][0]:.17g} {wall_forces[k][1]:.17g} 0" for k in names]
    lines += ["FIELD FieldData 1", f"name 1 {m} string"] + names
    atomic_write_text(path, "\n".join(lines) + "\n")
