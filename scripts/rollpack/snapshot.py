"""What an engine hands back, and the measures computed from it once for every engine.

A :class:`Snapshot` is the state after the last step: the disks (with the net
contact force and torque of that step), the walls (position, velocity and the force
the disks exert on them) and, when asked for, every real contact. The protocol
computes volume fraction, coordination number, energies and stresses from
snapshots only (the stresses in rollpack.measures, beside the box's extent they
divide by), so both engines are measured by the same code. SI units.

Blocked disks (engine.set_blocked: a rough base, a parked reservoir) are part of the
boundary, not of the packing: volume fraction, coordination number, kinetic energy and
unbalanced force are measures of the free disks only (see each function).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: columns of Snapshot.bodies (arrays, one entry per disk, in id order); ``blocked`` (bool)
#: is True for a disk that never moves (every degree of freedom blocked, at rest)
BODY_COLUMNS = ("id", "x", "y", "radius", "mass", "inertia", "angle", "vx", "vy", "omega", "fx", "fy", "torque",
                "blocked")
#: columns of Snapshot.contacts (arrays, one entry per real contact)
CONTACT_COLUMNS = ("id1", "id2", "kind", "wall", "cx", "cy", "nx", "ny", "overlap", "fn", "ft", "theta_r", "mr", "kr")


@dataclass
class Snapshot:
    iter: int
    time: float  #: simulated time [s]
    bodies: dict  #: BODY_COLUMNS -> arrays [m, kg, kg*m**2, rad, m/s, rad/s, N, N*m, bool]
    #: name -> dict(position [m], velocity [m/s] along the wall's axis (+x or +y),
    #: fx [N], fy [N]: the force the disks exert on the wall)
    walls: dict
    contacts: dict | None = None  #: CONTACT_COLUMNS -> arrays (None when not asked for)
    #: gravity [m/s**2] along -y in the last step (engine.set_gravity may change it); None: unknown
    gravity: float | None = None
    #: gravity [m/s**2] along +x in the last step (nonzero only in a tilted box)
    gravity_x: float = 0.0

    @property
    def n_disks(self) -> int:
        return len(self.bodies["id"])

    def wall_forces(self) -> dict:
        return {k: (w["fx"], w["fy"]) for k, w in self.walls.items()}

    def wall_positions(self) -> dict:
        return {k: w["position"] for k, w in self.walls.items()}

    def free(self) -> np.ndarray | None:
        """Boolean mask of the disks that are not blocked, or None when none is blocked (so
        measures of runs without blocked disks stay the very same arithmetic)."""
        blocked = np.asarray(self.bodies.get("blocked", np.zeros(0, dtype=bool)), dtype=bool)
        return ~blocked if blocked.any() else None


def angle_from_quaternion(qw, qz) -> np.ndarray:
    """Orientation about z [rad] in [-pi, pi] of unit quaternions (qw, 0, 0, qz)."""
    return np.array([math.remainder(2.0 * math.atan2(z, w), 2 * math.pi) for w, z in zip(qw, qz)], dtype=float)


def contact_columns(id1, id2, is_wall, wall_names: dict, cx, cy, nx, ny, overlap, normal_force, shear_force,
                    theta_r, moment, kr) -> dict:
    """The export's contact columns from an engine's own contact state: normal_force and
    shear_force are (x, y) force vectors on body 2, moment the rolling moment on body 2
    (body 1 gets -moment). fn = force on body 2 along n, ft along t = (-ny, nx), mr the
    moment on body 1. One formula for every engine."""
    id1, id2 = np.asarray(id1, dtype=np.int64), np.asarray(id2, dtype=np.int64)
    is_wall = np.asarray(is_wall, dtype=bool)
    nx, ny = np.asarray(nx, float), np.asarray(ny, float)
    nfx, nfy = (np.asarray(a, float) for a in normal_force)
    sfx, sfy = (np.asarray(a, float) for a in shear_force)
    zero = np.zeros(len(id1))
    return dict(id1=id1, id2=id2, kind=np.where(is_wall, "wall", "particle"),
                wall=np.array([wall_names.get(int(a), wall_names.get(int(b), "")) if w else ""
                               for a, b, w in zip(id1, id2, is_wall)], dtype=object),
                cx=np.asarray(cx, float), cy=np.asarray(cy, float), nx=nx, ny=ny,
                overlap=np.asarray(overlap, float),
                fn=nfx * nx + nfy * ny, ft=-sfx * ny + sfy * nx,
                theta_r=np.where(is_wall, zero, np.asarray(theta_r, float)),
                mr=np.where(is_wall, zero, -np.asarray(moment, float)),
                kr=np.where(is_wall, zero, np.asarray(kr, float)))


# ------------------------------------------------------------------ measures


def n_particle_contacts(s: Snapshot) -> int:
    """Real particle-particle contacts (touching, force >= 0), blocked disks' included."""
    return int(np.count_nonzero(s.contacts["kind"] == "particle"))


def _blocked_ids(s: Snapshot, free: np.ndarray) -> np.ndarray:
    return np.asarray(s.bodies["id"])[~free]


def volume_fraction(s: Snapshot, area: float) -> float:
    """Area of the free disks over `area` [m**2] (blocked disks are boundary, not packing)."""
    free = s.free()
    r = s.bodies["radius"] if free is None else s.bodies["radius"][free]
    return float(np.sum(np.pi * r * r)) / area


def coordination_number(s: Snapshot) -> float:
    """Z = 2M/N over all disks, M the particle-particle contacts (rattlers included).
    With blocked disks, Z is the mean number of particle contacts of a free disk: N the
    free disks, a contact between two free disks counts for both, one between a free and
    a blocked disk for the free one only (as a wall contact would, had it been counted),
    one between two blocked disks not at all."""
    free = s.free()
    if free is None:
        return 2.0 * n_particle_contacts(s) / max(s.n_disks, 1)
    part = s.contacts["kind"] == "particle"
    blocked = _blocked_ids(s, free)
    ends = sum((~np.isin(s.contacts[k][part], blocked)).astype(int) for k in ("id1", "id2"))
    return float(np.sum(ends)) / max(int(np.count_nonzero(free)), 1)


def kinetic_energy(s: Snapshot) -> float:
    """Translational plus rotational kinetic energy of the free disks [J]."""
    b, free = s.bodies, s.free()
    if free is not None:
        b = {k: np.asarray(b[k])[free] for k in ("mass", "vx", "vy", "inertia", "omega")}
    return float(np.sum(0.5 * b["mass"] * (b["vx"] ** 2 + b["vy"] ** 2) + 0.5 * b["inertia"] * b["omega"] ** 2))


def motion_energy(s: Snapshot) -> float:
    """Kinetic energy [J] that says whether the packing still moves: translation of every
    free disk plus rotation of the free disks that touch another disk. A disk with no
    particle contact spins freely (no torque, so local damping never stops it); its spin
    says nothing about the packing and is left out. (Blocked disks are at rest.)"""
    b, c = s.bodies, s.contacts
    part = c["kind"] == "particle"
    touching = np.zeros(s.n_disks, dtype=bool)
    index = {int(i): k for k, i in enumerate(b["id"])}
    for ids in (c["id1"][part], c["id2"][part]):
        touching[[index[int(i)] for i in ids]] = True
    trans = 0.5 * b["mass"] * (b["vx"] ** 2 + b["vy"] ** 2)
    rot = np.where(touching, 0.5 * b["inertia"] * b["omega"] ** 2, 0.0)
    free = s.free()
    if free is not None:
        trans, rot = trans[free], rot[free]
    return float(np.sum(trans) + np.sum(rot))


def unbalanced_force(s: Snapshot, gravity: float, gravity_x: float = 0.0) -> float:
    """Mean |net force| on a free disk (contacts plus gravity [m/s**2], `gravity` along -y and
    `gravity_x` along +x) over the mean
    |contact force| of the contacts a free disk takes part in: 0 at static equilibrium,
    about 1 or more in free motion; NaN (undefined, written as an empty CSV field) while
    no such contact carries force. A blocked disk's net force is whatever holds it and
    says nothing of equilibrium."""
    b, c = s.bodies, s.contacts
    net = np.hypot(b["fx"] + b["mass"] * gravity_x if gravity_x else b["fx"], b["fy"] - b["mass"] * gravity)
    f = np.hypot(c["fn"], c["ft"])
    free = s.free()
    if free is not None:
        net = net[free]
        blocked = _blocked_ids(s, free)
        b1, b2 = np.isin(c["id1"], blocked), np.isin(c["id2"], blocked)
        f = f[~np.where(c["kind"] == "wall", b1 | b2, b1 & b2)]
    mean_f = float(np.mean(f)) if len(f) else 0.0
    return float(np.mean(net)) / mean_f if mean_f > 0 else float("nan")

