"""The free surface of a heap of disks: the highest disk top in each column.

Numpy only, and no other rollpack module: the simulation (a tilted box's end condition) and
post-processing (the angle of repose, the rest angle after an avalanche) both measure a surface
this way, and post-processing takes this module alone, never the simulation's scenarios.
"""
from __future__ import annotations

import numpy as np


def highest_in_columns(x, top, bin_width: float, x0: float) -> tuple[np.ndarray, np.ndarray]:
    """The columns [x0 + k*bin_width, x0 + (k+1)*bin_width) [m] holding a disk centre x [m], and in
    each the disk with the highest top [m]: (k of each such column, ascending; the index into x of
    its highest disk, the first of equal tops). Columns are whole widths from x0, so two calls with
    the same x0 and width cut the same columns whatever the disks."""
    x, top = np.asarray(x, dtype=float), np.asarray(top, dtype=float)
    if len(x) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    col = np.floor((x - x0) / bin_width).astype(np.int64)
    order = np.lexsort((-top, col))  # by column, highest top first (stable: the first of equal tops)
    first = order[np.r_[True, col[order][1:] != col[order][:-1]]]
    return col[first], first
