"""Compiled kernel of the hard-sphere Monte Carlo relaxation (numba).

No materials, no files: spheres, a box and the size-band grid of the spheres
(:class:`cempack.simulation.packing._locality.LinkedGrid`), from which a sphere is taken out
while its move is tested and put back where it ends up. The specification is in
:mod:`cempack.simulation.packing.relax` and docs/dense.md ("Relaxation").
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._locality import insert, overlaps, take_out
from ._primitives import rand01, randint


@nb.njit(cache=True)
def mc_moves(pos, rad, grid, step, L, periodic, n_trials, state, counts):
    """``n_trials`` single-sphere hard-sphere moves (N of them make a sweep).

    Each trial draws a sphere i uniformly and a displacement uniform in the cube of half-edge
    ``step[i]``; the move is kept if the sphere stays inside (walls: centre at least r_i from
    each face) and overlaps no other sphere (d >= r_i + r_j, exact, through the band grid with
    i taken out). Symmetric proposals and the hard-core acceptance rule satisfy detailed
    balance for the uniform (hard-sphere equilibrium) distribution at fixed density.
    ``counts = [trials, accepted]`` accumulate.
    """
    n = rad.size
    for _ in range(n_trials):
        i = randint(state, n)
        r = rad[i]
        s = step[i]
        x = pos[i, 0] + (2.0 * rand01(state) - 1.0) * s
        y = pos[i, 1] + (2.0 * rand01(state) - 1.0) * s
        z = pos[i, 2] + (2.0 * rand01(state) - 1.0) * s
        counts[0] += 1
        if periodic:
            x -= L * np.floor(x / L)
            y -= L * np.floor(y / L)
            z -= L * np.floor(z / L)
            if x >= L:
                x = 0.0
            if y >= L:
                y = 0.0
            if z >= L:
                z = 0.0
        elif x < r or y < r or z < r or x > L - r or y > L - r or z > L - r:
            continue
        take_out(i, pos, rad, grid)
        if not overlaps(x, y, z, r, pos, rad, grid, L, periodic):
            pos[i, 0], pos[i, 1], pos[i, 2] = x, y, z
            counts[1] += 1
        insert(i, pos, rad, grid)
