"""Random sequential addition of disks in a box, without overlap.

Disks are drawn with diameters uniform in [d_min, d_max] (or two diameters, bidisperse) and placed one by one,
largest first, at uniformly random positions inside the box; a position that
overlaps a disk already placed is redrawn. Largest first because at the study's
46 % filling, random order leaves the last large disks no hole to go in (tried:
19,186 disks in drawn order jam at disk 18,373); the positions stay uniformly random. A cell grid (cells of one largest diameter) keeps
each test to the 3 x 3 neighbouring cells, so 19,186 disks take seconds.
"""
from __future__ import annotations

import numpy as np

from .faults import maybe_die


class PlacementError(RuntimeError):
    """The box cannot take the requested disks."""


def place_disks(n: int, width: float, height: float, d_min: float, d_max: float, seed: int,
                max_attempts: int = 20000, small_fraction: float | None = None):
    """Return x, y, r arrays [m] of n non-overlapping disks inside [0, width] x [0, height]: diameters
    uniform in [d_min, d_max], or (small_fraction given) bidisperse, round(small_fraction*n) of
    diameter d_min and the others d_max.

    Raises PlacementError naming the disk that found no room after max_attempts tries."""
    rng = np.random.default_rng(seed)
    if small_fraction is None:
        radii = np.sort(0.5 * rng.uniform(d_min, d_max, size=n))[::-1].copy()
    else:  # an exact count, so every seed has the same mixture; the seed places them
        small = int(round(small_fraction * n))
        radii = np.concatenate([np.full(n - small, 0.5 * d_max), np.full(small, 0.5 * d_min)])
    cell = d_max
    nx, ny = max(1, int(width // cell)), max(1, int(height // cell))
    cw, ch = width / nx, height / ny
    grid: list[list[int]] = [[] for _ in range(nx * ny)]
    xs, ys = np.empty(n), np.empty(n)
    x_l, y_l = xs.tolist(), ys.tolist()  # plain floats make the inner test cheap
    for k in range(n):
        if k == n // 2:
            maybe_die("placement")
        r = float(radii[k])
        if 2 * r > min(width, height):
            raise PlacementError(f"disk {k} (diameter {2 * r:.4g} m) is larger than the box")
        for attempt in range(max_attempts):
            # candidates drawn in blocks: one RNG call per block, not per try
            if attempt % 64 == 0:
                cand = rng.uniform((r, r), (width - r, height - r), size=(64, 2)).tolist()
            x, y = cand[attempt % 64]
            i, j = min(int(x / cw), nx - 1), min(int(y / ch), ny - 1)
            ok = True
            for jj in range(max(j - 1, 0), min(j + 2, ny)):
                row = jj * nx
                for ii in range(max(i - 1, 0), min(i + 2, nx)):
                    for q in grid[row + ii]:
                        dx, dy = x - x_l[q], y - y_l[q]
                        s = r + float(radii[q])
                        if dx * dx + dy * dy < s * s:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                x_l[k], y_l[k] = x, y
                grid[j * nx + i].append(k)
                break
        else:
            raise PlacementError(f"the box {width:.4g} x {height:.4g} m cannot take {n} disks: disk {k} found "
                                 f"no room after {max_attempts} tries; use a smaller n or d_max")
    return np.asarray(x_l), np.asarray(y_l), radii


def number_by_column(x, y, r, column_width: float):
    """The same disks renumbered column by column (columns of `column_width` [m] from x = 0,
    bottom to top within each): neighbours in space get nearby numbers, and stay near while the
    disks fall, so an engine finds a disk's neighbours near it in memory (1.46x the native
    engine's throughput on the settled 19,186-disk packing). Placement itself draws largest
    first; the numbering is only a labelling and changes no disk."""
    order = np.lexsort((y, np.floor(np.asarray(x) / column_width).astype(np.int64)))
    return x[order], y[order], r[order]
