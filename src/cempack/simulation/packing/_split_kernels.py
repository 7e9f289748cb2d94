"""Compiled kernel of one subdomain of a split placement (numba; the driver is
:mod:`cempack.simulation.packing.split`, the specification docs/placement.md, "Split over
Dask workers").

A subdomain task holds its own spheres and the ghosts (spheres of the neighbouring subdomains
within reach) in local coordinates, all in a :class:`~._locality.LinkedGrid`, and places new
spheres one by one, largest first, each at uniform candidates of its own window (the part
of the subdomain where its centre may go), redrawing any that overlaps (centre distance
< r_i + r_j, :func:`~._locality.overlaps`). The literal loop is ``tests.naive.naive_window``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._locality import insert, overlaps
from ._primitives import rand01, randint


@nb.njit(error_model="numpy", cache=True)
def register(pos, rad, m, grid):
    """Put the first ``m`` spheres (already placed: own and ghosts) in the grid."""
    for j in range(m):
        insert(j, pos, rad, grid)


@nb.njit(error_model="numpy", cache=True)
def place_in_window(pos, rad, first, lo, hi, h, grid, L, state, max_attempts):
    """Place spheres ``first ..`` (radii sorted largest first) in their windows.

    Sphere ``i`` draws its centre uniformly from row ``q = i - first`` of ``lo`` and ``hi``:
    per axis the interval ``[lo, hi)`` for continuous positions (``h = 0``), or the lattice
    points ``k * h`` with ``lo <= k <= hi`` (integers stored as floats). A candidate that
    overlaps a sphere in the grid is redrawn; after ``max_attempts`` the sphere is left out
    (its position NaN) and the next one is placed. Returns (spheres placed, candidates drawn).
    """
    n = rad.size
    placed = 0
    drawn = 0
    for i in range(first, n):
        q = i - first
        r = rad[i]
        found = False
        if h > 0.0:
            m0 = int(hi[q, 0] - lo[q, 0]) + 1
            m1 = int(hi[q, 1] - lo[q, 1]) + 1
            m2 = int(hi[q, 2] - lo[q, 2]) + 1
            empty = m0 <= 0 or m1 <= 0 or m2 <= 0
        else:
            empty = hi[q, 0] <= lo[q, 0] or hi[q, 1] <= lo[q, 1] or hi[q, 2] <= lo[q, 2]
        x = y = z = np.nan
        if not empty:
            for _ in range(max_attempts):
                drawn += 1
                if h > 0.0:
                    x = (lo[q, 0] + randint(state, m0)) * h
                    y = (lo[q, 1] + randint(state, m1)) * h
                    z = (lo[q, 2] + randint(state, m2)) * h
                else:
                    x = lo[q, 0] + rand01(state) * (hi[q, 0] - lo[q, 0])
                    y = lo[q, 1] + rand01(state) * (hi[q, 1] - lo[q, 1])
                    z = lo[q, 2] + rand01(state) * (hi[q, 2] - lo[q, 2])
                if not overlaps(x, y, z, r, pos, rad, grid, L, False):
                    found = True
                    break
        if found:
            pos[i, 0] = x
            pos[i, 1] = y
            pos[i, 2] = z
            insert(i, pos, rad, grid)
            placed += 1
        else:
            pos[i, 0] = pos[i, 1] = pos[i, 2] = np.nan
    return placed, drawn
