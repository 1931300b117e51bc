"""The study's assembly: its size, its box, and the mean disk of its size distribution (SI units).

The diameters are drawn from one of SIZE_DISTRIBUTIONS: ``uniform`` in [d_min, d_max] (the
study's), or ``bidisperse``, d_min and d_max only, a number fraction small_fraction of them d_min
(the 2-D standard against crystallisation, and the one a code with per-type coefficients can give
every pair its exact coefficients in).
"""
from __future__ import annotations

import math

#: study size: 19,186 disks in a 200 mm x 160 mm box
STUDY_N = 19186
STUDY_WIDTH = 0.200
STUDY_HEIGHT = 0.160
#: the study's diameters [m], whose uniform mean disk sets the study box's filling
STUDY_D_MIN, STUDY_D_MAX = 0.474e-3, 1.423e-3
#: the size distributions a run may draw its diameters from (parameter size_distribution)
SIZE_DISTRIBUTIONS = ("uniform", "bidisperse")


def box_size(n: int) -> tuple[float, float]:
    """Box width and height [m] for n disks: the study's 200 x 160 mm scaled by
    sqrt(n/19186), so the initial filling is the same at every size."""
    s = math.sqrt(n / STUDY_N)
    return STUDY_WIDTH * s, STUDY_HEIGHT * s


def box_of(p: dict) -> tuple[float, float]:
    """The placement box [m] of the run's n disks: box_size(n) for uniform diameters (the study's
    box, whatever d_min and d_max); a bidisperse mixture gets the box that holds it at the study's
    filling (both sides scaled by the square root of its mean disk area over the study's)."""
    width, height = box_size(p["n"])
    if small_fraction_of(p) is None:
        return width, height
    s = math.sqrt(disk_area_of(p) / mean_disk_area(STUDY_D_MIN, STUDY_D_MAX))
    return width * s, height * s


def mean_disk_area(d_min: float, d_max: float, small_fraction: float | None = None) -> float:
    """Mean area [m**2] of a disk: pi/4 * E[D**2]. Diameters uniform in [d_min, d_max] (small_fraction
    None): pi*(d_min**2 + d_min*d_max + d_max**2)/12; bidisperse, a number fraction small_fraction of
    diameter d_min and the rest d_max: pi/4*(f*d_min**2 + (1 - f)*d_max**2)."""
    if small_fraction is None:
        return math.pi * (d_min ** 2 + d_min * d_max + d_max ** 2) / 12
    return 0.25 * math.pi * (small_fraction * d_min ** 2 + (1 - small_fraction) * d_max ** 2)


def mean_diameter(d_min: float, d_max: float, small_fraction: float | None = None) -> float:
    """Mean diameter [m]: (d_min + d_max)/2 when uniform, f*d_min + (1 - f)*d_max when bidisperse."""
    if small_fraction is None:
        return 0.5 * (d_min + d_max)
    return small_fraction * d_min + (1 - small_fraction) * d_max


def small_fraction_of(p: dict) -> float | None:
    """The run's number fraction of small disks when its diameters are bidisperse, else None."""
    return p["small_fraction"] if p.get("size_distribution", "uniform") == "bidisperse" else None


def disk_area_of(p: dict) -> float:
    """Mean disk area [m**2] of the run's size distribution (mean_disk_area)."""
    return mean_disk_area(p["d_min"], p["d_max"], small_fraction_of(p))


def diameter_of(p: dict) -> float:
    """Mean diameter [m] of the run's size distribution (mean_diameter)."""
    return mean_diameter(p["d_min"], p["d_max"], small_fraction_of(p))
