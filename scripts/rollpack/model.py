"""The contact model and the dynamics: plain records that every engine takes.

The law (SI units throughout):

* disks of radius r [m] held in the x-y plane, mass m = rho_A*pi*r**2 [kg]
  (rho_A the areal density, 2400 kg/m**2) and moment of inertia I = m*r**2/2
  [kg*m**2] (a 2-D disk, not a sphere's 2/5*m*r**2);
* particle-particle contacts: linear springs kn = 4.0e7 N/m, ks = 1.0e7 N/m
  whatever the radii, Coulomb friction mu, and an elastic rolling moment
  M_r = -kr*theta_r with kr = kn*(b*d_min)**2 [N*m/rad], d_min = 2*min(r1, r2),
  theta_r the relative rotation theta1 - theta2 since the contact formed; the
  moment is -kr*theta_r on body 1 and +kr*theta_r on body 2, with no threshold;
* particle-wall contacts: the same kn and ks, no friction, no rolling moment.

The model is built from orthogonal sub-models (normal, tangential, rolling), each
knowing its coefficients and its elastic energy. ``ContactModel.record()`` is the
law's name and coefficients as stored in every checkpoint; an engine refuses to
load a checkpoint whose record differs from the run's.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

KN = 4.0e7  #: normal spring stiffness [N/m]
KS = 1.0e7  #: tangential spring stiffness [N/m]
AREAL_DENSITY = 2400.0  #: areal density of the disks [kg/m**2]

#: name of the law in checkpoints (bumped if its definition ever changes)
LAW_NAME = "rollpack-linear-coulomb-elastic-rolling/1"


def rolling_stiffness(kn: float, b: float, r1: float, r2: float) -> float:
    """Rolling stiffness kr = kn*(b*d_min)**2 [N*m/rad] of a contact between
    disks of radii r1, r2 [m]; kn in N/m, b the dimensionless contact-diameter
    ratio (a = b*d_min), d_min = 2*min(r1, r2)."""
    if b < 0 or b > 1:
        raise ValueError(f"rolling friction coefficient b must lie in [0, 1], got {b}")
    a = b * 2.0 * min(r1, r2)
    return kn * a * a


def disk_mass(r: float, areal_density: float = AREAL_DENSITY) -> float:
    """Mass [kg] of a disk of radius r [m]: areal_density*pi*r**2."""
    return areal_density * math.pi * r * r


def disk_inertia(r: float, areal_density: float = AREAL_DENSITY) -> float:
    """Moment of inertia [kg*m**2] of a disk about its axis: m*r**2/2."""
    return 0.5 * disk_mass(r, areal_density) * r * r


@dataclass(frozen=True)
class LinearNormal:
    """Linear normal spring, the same for every pair: f_n = kn*overlap."""
    kn: float = KN

    def energy(self, overlap: float) -> float:
        return 0.5 * self.kn * overlap * overlap


@dataclass(frozen=True)
class CoulombTangential:
    """Linear tangential spring ks, capped by Coulomb friction |f_t| <= mu*f_n."""
    ks: float = KS
    mu: float = 0.36

    def energy(self, ft: float) -> float:
        return 0.5 * ft * ft / self.ks


@dataclass(frozen=True)
class ElasticRolling:
    """Parameter-free elastic rolling resistance: kr = kn*(b*d_min)**2, no threshold."""
    b: float = 0.0

    def stiffness(self, kn: float, r1: float, r2: float) -> float:
        return rolling_stiffness(kn, self.b, r1, r2)

    def energy(self, kr: float, theta_r: float) -> float:
        return 0.5 * kr * theta_r * theta_r


@dataclass(frozen=True)
class ContactModel:
    """The contact model as normal, tangential and rolling sub-models, plus the
    wall rule (same springs, frictionless, no moment)."""
    normal: LinearNormal = field(default_factory=LinearNormal)
    tangential: CoulombTangential = field(default_factory=CoulombTangential)
    rolling: ElasticRolling = field(default_factory=ElasticRolling)
    areal_density: float = AREAL_DENSITY

    @classmethod
    def study(cls, b: float = 0.0, mu: float = 0.36, kn: float = KN, ks: float = KS,
              areal_density: float = AREAL_DENSITY) -> "ContactModel":
        for name, value in (("b", b), ("mu", mu), ("kn", kn), ("ks", ks), ("areal_density", areal_density)):
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if b < 0 or b > 1:
            raise ValueError(f"b must lie in [0, 1], got {b}")
        if mu < 0:
            raise ValueError(f"mu must be >= 0, got {mu}")
        if kn <= 0 or ks <= 0 or areal_density <= 0:
            raise ValueError("kn, ks and areal_density must be > 0")
        return cls(LinearNormal(kn), CoulombTangential(ks, mu), ElasticRolling(b), areal_density)

    def kr(self, r1: float, r2: float) -> float:
        return self.rolling.stiffness(self.normal.kn, r1, r2)

    def elastic_energy(self, overlap: float, ft: float, kr: float, theta_r: float) -> float:
        """Elastic energy [J] stored in one particle contact."""
        return self.normal.energy(overlap) + self.tangential.energy(ft) + self.rolling.energy(kr, theta_r)

    def record(self) -> dict:
        """Name and coefficients of the law, as checkpoints store them."""
        return dict(law=LAW_NAME, kn=self.normal.kn, ks=self.tangential.ks, mu=self.tangential.mu,
                    b=self.rolling.b, areal_density=self.areal_density)




@dataclass(frozen=True)
class Dynamics:
    """How bodies move: time step dt [s], gravity [m/s**2] along -y, Cundall's local
    damping coefficient (dimensionless) and whether it acts on gravity too
    (damp_gravity=False is the study's rule: damping spares gravity)."""
    dt: float = 5e-7
    gravity: float = 9.81
    damping: float = 0.2
    damp_gravity: bool = False

    def record(self) -> dict:
        return asdict(self)


class CheckpointMismatch(ValueError):
    """A checkpoint was written for another law, dynamics or engine."""


def check_record(kind: str, saved: dict, wanted: dict, path: str) -> None:
    """Refuse a checkpoint whose `kind` record (law, dynamics) differs from the run's."""
    diff = sorted(k for k in set(saved) | set(wanted) if saved.get(k) != wanted.get(k))
    if diff:
        detail = ", ".join(f"{k}: saved {saved.get(k)!r}, run {wanted.get(k)!r}" for k in diff)
        raise CheckpointMismatch(f"checkpoint {path} holds another {kind} ({detail})")
