"""Compiled kernel of the dense packing: Gauss-Seidel overlap removal (numba).

One sweep visits every sphere i and, for every sphere j overlapping it (h = r_i + r_j - d > 0),
moves i away from j along the line of centres by ``h * r_j^3 / (r_i^3 + r_j^3)``, its share
of the overlap (the larger sphere moves less). Moves are applied at once (Gauss-Seidel), walls
project the centre back inside, periodic boxes wrap it. The neighbour grid is the size-banded
one of the placement, rebuilt at the start of each sweep.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._kernels import _cell_range, _delta, insert


@nb.njit(cache=True)
def rebuild(pos, rad, band_R, band_cs, band_n, band_off, band_count, head, nxt, L, periodic):
    """Register every sphere in the band grids (positions wrapped/clamped into the box)."""
    head[:] = -1
    band_count[:] = 0
    for i in range(rad.size):
        insert(i, pos, rad, band_R, band_cs, band_n, band_off, band_count, head, nxt)


@nb.njit(cache=True)
def relax_sweep(
    pos, rad, band_R, band_cs, band_n, band_off, band_count, head, nxt, L, periodic, state_dir
):
    """One Gauss-Seidel sweep; returns the largest relative overlap h / (r_i + r_j) seen."""
    worst = 0.0
    n = rad.size
    for i in range(n):
        ri = rad[i]
        for b in range(band_R.size):
            if band_count[b] == 0:
                continue
            reach = ri + band_R[b]
            cs = band_cs[b]
            nn = band_n[b]
            off = band_off[b]
            x0, x1, wx = _cell_range(pos[i, 0], reach, cs, nn, periodic)
            y0, y1, wy = _cell_range(pos[i, 1], reach, cs, nn, periodic)
            z0, z1, wz = _cell_range(pos[i, 2], reach, cs, nn, periodic)
            for cz in range(z0, z1 + 1):
                iz = cz % nn if wz else cz
                for cy in range(y0, y1 + 1):
                    iy = cy % nn if wy else cy
                    for cx in range(x0, x1 + 1):
                        ix = cx % nn if wx else cx
                        j = head[off + (iz * nn + iy) * nn + ix]
                        while j >= 0:
                            if j != i:
                                dx = _delta(pos[i, 0], pos[j, 0], L, periodic)
                                dy = _delta(pos[i, 1], pos[j, 1], L, periodic)
                                dz = _delta(pos[i, 2], pos[j, 2], L, periodic)
                                s = ri + rad[j]
                                d2 = dx * dx + dy * dy + dz * dz
                                if d2 < s * s:
                                    d = np.sqrt(d2)
                                    h = s - d
                                    rel = h / s
                                    if rel > worst:
                                        worst = rel
                                    if d < 1e-12 * s:  # coincident centres: a fixed direction
                                        dx, dy, dz, d = (
                                            state_dir[0],
                                            state_dir[1],
                                            state_dir[2],
                                            1.0,
                                        )
                                    ri3 = ri * ri * ri
                                    rj3 = rad[j] * rad[j] * rad[j]
                                    f = h * rj3 / (ri3 + rj3) / d
                                    pos[i, 0] += f * dx
                                    pos[i, 1] += f * dy
                                    pos[i, 2] += f * dz
                            j = nxt[j]
        for c in range(3):
            if periodic:
                pos[i, c] -= L * np.floor(pos[i, c] / L)
                if pos[i, c] >= L:
                    pos[i, c] = 0.0
            else:
                if pos[i, c] < ri:
                    pos[i, c] = ri
                elif pos[i, c] > L - ri:
                    pos[i, c] = L - ri
    return worst
