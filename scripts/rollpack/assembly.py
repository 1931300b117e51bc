"""The study's assembly: its size, its box, and the mean disk of its size distribution (SI units)."""
from __future__ import annotations

import math

#: study size: 19,186 disks in a 200 mm x 160 mm box
STUDY_N = 19186
STUDY_WIDTH = 0.200
STUDY_HEIGHT = 0.160


def box_size(n: int) -> tuple[float, float]:
    """Box width and height [m] for n disks: the study's 200 x 160 mm scaled by
    sqrt(n/19186), so the initial filling is the same at every size."""
    s = math.sqrt(n / STUDY_N)
    return STUDY_WIDTH * s, STUDY_HEIGHT * s


def mean_disk_area(d_min: float, d_max: float) -> float:
    """Mean area [m**2] of a disk whose diameter is uniform in [d_min, d_max]:
    pi/4 * E[D**2] = pi*(d_min**2 + d_min*d_max + d_max**2)/12."""
    return math.pi * (d_min ** 2 + d_min * d_max + d_max ** 2) / 12
