"""Pure measures of a 2-D packing (no I/O, no plotting).

Units are SI: lengths in m, forces in N (per unit depth conceptually), 2-D
stresses in N/m, angles in degrees unless a name says otherwise.

Choices made here (they define the numbers in ``analysis.json``):

* **Contacts used.**  Force statistics, the fabric and the coordination
  number use *particle-particle* contacts that carry force, ``fn > 0``.
  Wall contacts only enter through the wall forces (K).
* **Coordination number Z = 2M/N without rattlers.**  A rattler is a
  particle with fewer than 2 force-carrying particle contacts.  Removing one
  can leave a neighbour with fewer than 2, so the removal is repeated until
  no particle with degree < 2 remains (the load-bearing backbone).  M and N
  are then the contacts and particles of the backbone.  Wall contacts do not
  count towards the degree: a particle held only by a wall and one
  neighbour is counted as a rattler.  ``coordination_number_all`` =
  2 M_all / N_all over every particle and every force-carrying particle
  contact; ``rattler_fraction`` = N_rattlers / N_all.  An empty backbone
  gives Z = NaN.
* **Fabric.**  ``R_ij = <n_i n_j>`` over contact normals; with eigenvalues
  l1 >= l2, ``a_c = 2 (l1 - l2) / (l1 + l2)`` so that the angular density
  of normals is ``(1/pi) (1 + a_c cos 2(theta - theta_c))``; ``theta_c`` is
  the major eigen-direction in [0, 180) deg.
* **Force anisotropy A.**  Mean fn per 3-deg bin over [0, 180) divided by
  the global mean <fn>, fitted by least squares to ``1 - A cos 2 theta``
  (theta at bin centres, empty bins skipped).  A > 0 means larger forces
  along the vertical (theta = 90 deg), as under vertical compression.
* **K = sigma_h / sigma_v** from the wall forces: sigma_h = mean |fx| of
  the left and right walls / height, sigma_v = |fy| of the top wall /
  width (N/m).  sigma_v = 0 (e.g. no top wall) gives K = NaN.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

#: Angle bins for the normal-force angular distribution: 60 bins of 3 deg.
FN_ANGULAR_BINS = 60
#: Angle bins for the fabric histogram (polar diagram): 36 bins of 5 deg.
FABRIC_BINS = 36
#: Width of the P(fn/<fn>) bins; bins start at 0 so that runs share a grid.
PFN_BIN_WIDTH = 0.1
#: Contacts with fn < WEAK_THRESHOLD * <fn> are "weak".
WEAK_THRESHOLD = 0.2


# --------------------------------------------------------------------------
# packing
# --------------------------------------------------------------------------

def volume_fraction(radius, width: float, height: float) -> float:
    """Area fraction nu = sum(pi r^2) / (width * height); r, width, height in m."""
    radius = np.asarray(radius, dtype=float)
    return float(np.pi * np.sum(radius ** 2) / (width * height))


def force_carrying_particle_contacts(contacts: pd.DataFrame) -> pd.DataFrame:
    """Rows of ``contacts`` with kind == 'particle' and fn > 0 N."""
    return contacts[(contacts["kind"] == "particle") & (contacts["fn"] > 0)]


def remove_rattlers(particle_ids, id1, id2, min_contacts: int = 2, anchors=()):
    """Iteratively strip particles with fewer than ``min_contacts`` contacts.

    Parameters
    ----------
    particle_ids : (N,) ids of all particles
    id1, id2 : (M,) contact end points (ids present in ``particle_ids``)
    anchors : ids among ``particle_ids`` that are never stripped (walls, when
        wall contacts count towards a particle's degree)

    Returns
    -------
    backbone : (N,) bool, True for particles that are not rattlers
    kept : (M,) bool, True for contacts between two backbone particles
    """
    particle_ids = np.asarray(particle_ids)
    n = len(particle_ids)
    index = pd.Index(particle_ids)
    i = index.get_indexer(np.asarray(id1))
    j = index.get_indexer(np.asarray(id2))
    if (i < 0).any() or (j < 0).any():
        raise ValueError("contact end point not in particle_ids")
    kept = np.ones(len(i), dtype=bool)
    anchor = np.isin(particle_ids, np.asarray(anchors))
    while True:
        degree = (np.bincount(i[kept], minlength=n)
                  + np.bincount(j[kept], minlength=n))
        backbone = (degree >= min_contacts) | anchor
        still = kept & backbone[i] & backbone[j]
        if still.sum() == kept.sum():
            return backbone, kept
        kept = still


def coordination(particle_ids, id1, id2) -> dict:
    """Coordination numbers of a contact network (see module docstring).

    Returns a dict with ``coordination_number`` (backbone, NaN if empty),
    ``coordination_number_all``, ``rattler_fraction``, ``n_rattlers``,
    ``n_backbone_particles``, ``n_backbone_contacts`` and ``backbone``
    (bool mask over ``particle_ids``, True for non-rattlers).
    """
    backbone, kept = remove_rattlers(particle_ids, id1, id2)
    n_all = len(backbone)
    n_bb = int(backbone.sum())
    m_bb = int(kept.sum())
    return {
        "coordination_number": 2.0 * m_bb / n_bb if n_bb else math.nan,
        "coordination_number_all": 2.0 * len(kept) / n_all if n_all else math.nan,
        "rattler_fraction": (n_all - n_bb) / n_all if n_all else math.nan,
        "n_rattlers": n_all - n_bb,
        "n_backbone_particles": n_bb,
        "n_backbone_contacts": m_bb,
        "backbone": backbone,
    }


def coordination_with_walls(particle_ids, id1, id2, wall_particle_ids) -> float:
    """Constraints per particle, 2(M_pp + M_w)/N, over the backbone in which each
    force-carrying wall contact (one end point in ``wall_particle_ids``, one entry per
    wall contact) counts towards its particle's degree like a contact with a fixed
    neighbour. Maxwell's count for frictionless disks: each contact is one constraint
    and each disk has two degrees of freedom, so a rigid packing has 2(M_pp + M_w)/N >= 4,
    = 4 when isostatic. Unlike ``coordination`` (particle contacts only, whose Z falls
    below 4 in a small box because the walls hold part of the packing) it is 4 at any
    box size. NaN for an empty backbone."""
    walls = -1 - np.arange(len(wall_particle_ids))  # one fixed node per wall contact
    ids = np.concatenate([np.asarray(particle_ids), walls])
    a = np.concatenate([np.asarray(id1), np.asarray(wall_particle_ids)])
    b = np.concatenate([np.asarray(id2), walls])
    backbone, kept = remove_rattlers(ids, a, b, anchors=walls)
    n = int(backbone[:len(particle_ids)].sum())
    return 2.0 * int(kept.sum()) / n if n else math.nan


# --------------------------------------------------------------------------
# fabric
# --------------------------------------------------------------------------

def fabric_tensor(angle_deg) -> np.ndarray:
    """Fabric tensor R_ij = <n_i n_j> (2x2) of normals at ``angle_deg``."""
    t = np.radians(np.asarray(angle_deg, dtype=float))
    n = np.stack([np.cos(t), np.sin(t)], axis=1)
    if len(n) == 0:
        return np.full((2, 2), np.nan)
    return n.T @ n / len(n)


def fabric_anisotropy(angle_deg) -> tuple[float, float]:
    """(a_c, theta_c in deg in [0, 180)) from the fabric tensor; NaN if empty."""
    r = fabric_tensor(angle_deg)
    if not np.isfinite(r).all():
        return math.nan, math.nan
    lam, vec = np.linalg.eigh(r)  # ascending eigenvalues
    a_c = 2.0 * (lam[1] - lam[0]) / (lam[1] + lam[0])
    theta_c = math.degrees(math.atan2(vec[1, 1], vec[0, 1])) % 180.0
    return float(a_c), float(theta_c % 180.0)


def angular_histogram(angle_deg, nbins: int = FABRIC_BINS) -> dict:
    """Histogram of angles over [0, 180) deg.

    ``relative_density`` is the probability density divided by its
    isotropic value 1/180 deg^-1, i.e. 1 everywhere for an isotropic fabric.
    """
    edges = np.linspace(0.0, 180.0, nbins + 1)
    count, _ = np.histogram(np.asarray(angle_deg, dtype=float), bins=edges)
    total = count.sum()
    rel = count * nbins / total if total else np.full(nbins, np.nan)
    return {"theta_deg": 0.5 * (edges[:-1] + edges[1:]), "count": count,
            "relative_density": rel}


# --------------------------------------------------------------------------
# wall stresses
# --------------------------------------------------------------------------

def wall_stresses(walls: pd.DataFrame, width: float, height: float) -> dict:
    """sigma_v, sigma_h (N/m) and K from wall forces (N), width/height in m.

    A missing left or right wall uses the other one; both missing gives
    sigma_h = NaN.  A missing top wall gives sigma_v = 0 and K = NaN.
    """
    def force(name, comp):
        rows = walls.loc[walls["name"] == name, comp]
        return float(np.abs(rows).sum()) if len(rows) else math.nan

    lateral = np.array([force("left", "fx"), force("right", "fx")])
    sigma_h = (float(np.nanmean(lateral)) / height
               if np.isfinite(lateral).any() else math.nan)
    top = force("top", "fy")
    sigma_v = top / width if math.isfinite(top) else 0.0
    return {"sigma_v": sigma_v, "sigma_h": sigma_h,
            "K": stress_ratio(sigma_h, sigma_v)}


def stress_ratio(sigma_h: float, sigma_v: float) -> float:
    """K = sigma_h / sigma_v, NaN when sigma_v is not > 0."""
    if not (math.isfinite(sigma_v) and sigma_v > 0):
        return math.nan
    return sigma_h / sigma_v


def k_isotropic_theory(A):
    """K predicted from the force anisotropy: K = (1 - A/2) / (1 + A/2)."""
    A = np.asarray(A, dtype=float)
    return (1.0 - A / 2.0) / (1.0 + A / 2.0)


# --------------------------------------------------------------------------
# normal forces
# --------------------------------------------------------------------------

def fn_angular(angle_deg, fn, nbins: int = FN_ANGULAR_BINS) -> dict:
    """Mean normal force per angle bin over [0, 180), divided by <fn>.

    Returns ``theta_deg`` (bin centres), ``fn_ratio`` (NaN for empty bins),
    ``count`` and ``mean_fn`` (N).
    """
    angle = np.asarray(angle_deg, dtype=float)
    fn = np.asarray(fn, dtype=float)
    edges = np.linspace(0.0, 180.0, nbins + 1)
    count, _ = np.histogram(angle, bins=edges)
    total, _ = np.histogram(angle, bins=edges, weights=fn)
    mean_fn = float(fn.mean()) if len(fn) else math.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(count > 0, total / np.maximum(count, 1) / mean_fn, np.nan)
    return {"theta_deg": 0.5 * (edges[:-1] + edges[1:]), "fn_ratio": ratio,
            "count": count, "mean_fn": mean_fn}


def fit_cos2(theta_deg, y) -> dict:
    """Least-squares fit of y = 1 - A cos(2 theta); returns A, A_stderr, A_r2.

    Non-finite y are skipped.  The standard error comes from the residual
    variance (n - 1 degrees of freedom); R^2 = 1 - SS_res / SS_tot with
    SS_tot about the mean of y.  Fewer than 2 usable points give NaN.
    """
    theta = np.radians(np.asarray(theta_deg, dtype=float))
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y) & np.isfinite(theta)
    theta, y = theta[ok], y[ok]
    nan = {"A": math.nan, "A_stderr": math.nan, "A_r2": math.nan}
    if len(y) < 2:
        return nan
    design = -np.cos(2.0 * theta)[:, None]
    if not np.any(design):
        return nan
    coef, *_ = np.linalg.lstsq(design, y - 1.0, rcond=None)
    A = float(coef[0])
    resid = y - (1.0 - A * np.cos(2.0 * theta))
    ss_res = float(resid @ resid)
    stderr = math.sqrt(ss_res / (len(y) - 1) / float(design[:, 0] @ design[:, 0]))
    ss_tot = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else (1.0 if ss_res == 0 else math.nan)
    return {"A": A, "A_stderr": stderr, "A_r2": r2}


def pfn(fn, bin_width: float = PFN_BIN_WIDTH) -> dict:
    """Probability density of f = fn/<fn> (np.histogram, density=True).

    Bins of ``bin_width`` start at f = 0 and cover the largest f, so that
    histograms of different runs share bin centres and can be averaged.
    """
    fn = np.asarray(fn, dtype=float)
    if len(fn) == 0 or not fn.mean() > 0:
        return {"bin_centres": np.array([]), "density": np.array([]),
                "bin_width": bin_width}
    f = fn / fn.mean()
    nbins = max(1, int(math.floor(f.max() / bin_width)) + 1)
    edges = np.arange(nbins + 1) * bin_width
    density, _ = np.histogram(f, bins=edges, density=True)
    return {"bin_centres": 0.5 * (edges[:-1] + edges[1:]), "density": density,
            "bin_width": bin_width}


def weak_contact_fraction(fn, threshold: float = WEAK_THRESHOLD) -> float:
    """Fraction of contacts with fn < threshold * <fn>; NaN if no contact."""
    fn = np.asarray(fn, dtype=float)
    if len(fn) == 0:
        return math.nan
    return float(np.mean(fn < threshold * fn.mean()))


# --------------------------------------------------------------------------
# fits used by the sweep aggregate
# --------------------------------------------------------------------------

def polyfit_r2(x, y, degree: int = 1) -> dict:
    """Least-squares polynomial fit with R^2; NaN when under-determined.

    Returns ``coef`` (highest power first, as np.polyfit), ``r2`` and ``n``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(np.unique(x)) < degree + 1:
        return {"coef": [math.nan] * (degree + 1), "r2": math.nan, "n": len(x)}
    coef = np.polyfit(x, y, degree)
    resid = y - np.polyval(coef, x)
    ss_tot = float(((y - y.mean()) ** 2).sum())
    ss_res = float(resid @ resid)
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan
    return {"coef": [float(c) for c in coef], "r2": r2, "n": len(x)}


def pfn_relative_std(pfn: dict) -> float:
    """Standard deviation of f_n/<f_n>, from the run's P(f_n) histogram (bins of 0.1: the
    binning adds about 0.1**2/12 to the variance, negligible beside a width of order 0.6)."""
    x = np.asarray(pfn.get("bin_centres", []), float)
    p = np.asarray(pfn.get("density", []), float)
    if not len(x) or not np.isfinite(p).all():
        return math.nan
    w = pfn.get("bin_width") or (x[1] - x[0] if len(x) > 1 else math.nan)
    m1, m2 = float(np.sum(p * x * w)), float(np.sum(p * x * x * w))
    return math.sqrt(max(m2 - m1 * m1, 0.0)) if math.isfinite(m1) else math.nan
