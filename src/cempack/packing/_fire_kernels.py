"""Compiled kernels of the dense packing: soft-sphere energy minimisation by FIRE (numba).

Energy of a configuration with (inflated) radii r:

.. math::

    E = \\sum_{i<j} \\tfrac12 k_{ij} h_{ij}^2 + \\sum_i \\tfrac12 r_i^2 \\sum_{walls} h_{i,w}^2,
    \\qquad h_{ij} = \\max(0, r_i + r_j - d_{ij}),\\quad k_{ij} = \\min(r_i, r_j)^2,

with per-sphere masses :math:`m_i = r_i^2`. With these choices a sphere's stiffness per mass,
:math:`\\sum_j k_{ij} / m_i`, is of order 10 whatever its size (a coarse grain touches many
fine ones, each with a small stiffness), so one time step suits size ratios of 100.

Neighbours come from a Verlet list (pairs closer than r_i + r_j + skin) built on the
size-banded cell grids of the placement: each sphere searches only the bands of its own size
and coarser (27 cells per band), so a coarse grain never scans fine cells. The list is stored
both ways (CSR), so forces are gathered per sphere in a fixed order: the result does not
depend on the number of threads.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._kernels import _cell_range, _delta, band_of


@nb.njit(cache=True)
def cell_sort(pos, rad, band_R, band_cs, band_n, band_off, n_cells):
    """Order of the spheres by (size band, cell of the band's grid): a counting sort.

    Returns ``perm`` (sphere at sorted index k is ``perm[k]``), ``start`` (``n_cells + 1``
    entries; after reordering, the spheres of global cell c are ``start[c]:start[c + 1]``)
    and the band of each sphere in sorted order.
    Sorting keeps neighbours close in memory, which is most of the speed of the search.
    """
    n = rad.size
    key = np.empty(n, dtype=np.int64)
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(n):
        b = band_of(rad[i], band_R)
        cs = band_cs[b]
        m = band_n[b]
        ix = min(max(int(pos[i, 0] / cs), 0), m - 1)
        iy = min(max(int(pos[i, 1] / cs), 0), m - 1)
        iz = min(max(int(pos[i, 2] / cs), 0), m - 1)
        key[i] = band_off[b] + (iz * m + iy) * m + ix
        start[key[i] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    perm = np.empty(n, dtype=np.int64)
    bnd = np.empty(n, dtype=np.int64)
    for i in range(n):  # start[c] runs up to the start of cell c + 1 ...
        k = start[key[i]]
        perm[k] = i
        bnd[k] = band_of(rad[i], band_R)
        start[key[i]] += 1
    for c in range(n_cells, 0, -1):  # ... so shift it back by one cell
        start[c] = start[c - 1]
    start[0] = 0
    return perm, start, bnd


@nb.njit(cache=True)
def _scan(i, pos, rad, bnd, band_R, band_cs, band_n, band_off, start, L, periodic, skin, out, at):
    """Pairs (i, j), j in i's band or a coarser one (j > i within the band), closer than
    r_i + r_j + skin. Writes j into ``out[at:]`` when ``out`` is long enough; returns the
    count. Spheres must be in :func:`cell_sort` order."""
    c = 0
    ri = rad[i]
    bi = bnd[i]
    for b in range(bi + 1):
        reach = ri + band_R[b] + skin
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
                row = off + (iz * nn + iy) * nn
                for cx in range(x0, x1 + 1):
                    ix = cx % nn if wx else cx
                    for j in range(start[row + ix], start[row + ix + 1]):
                        if bnd[j] < bi or j > i:
                            dx = _delta(pos[i, 0], pos[j, 0], L, periodic)
                            dy = _delta(pos[i, 1], pos[j, 1], L, periodic)
                            dz = _delta(pos[i, 2], pos[j, 2], L, periodic)
                            lim = ri + rad[j] + skin
                            if dx * dx + dy * dy + dz * dz < lim * lim:
                                if at + c < out.size:
                                    out[at + c] = j
                                c += 1
    return c


@nb.njit(cache=True, parallel=True)
def verlet_pairs(pos, rad, bnd, band_R, band_cs, band_n, band_off, start, L, periodic, skin):
    """Verlet list in CSR form, both directions: neighbours of i are nbr[off[i]:off[i+1]]."""
    n = rad.size
    cnt = np.zeros(n, dtype=np.int64)
    empty = np.empty(0, dtype=np.int32)
    for i in nb.prange(n):
        cnt[i] = _scan(
            i, pos, rad, bnd, band_R, band_cs, band_n, band_off, start, L, periodic, skin, empty, 0
        )
    half_off = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        half_off[i + 1] = half_off[i] + cnt[i]
    half = np.empty(half_off[n], dtype=np.int32)
    for i in nb.prange(n):
        _scan(
            i,
            pos,
            rad,
            bnd,
            band_R,
            band_cs,
            band_n,
            band_off,
            start,
            L,
            periodic,
            skin,
            half,
            half_off[i],
        )
    # both directions: counting sort of the half list (sequential, deterministic order)
    deg = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        deg[i + 1] += half_off[i + 1] - half_off[i]
        for q in range(half_off[i], half_off[i + 1]):
            deg[half[q] + 1] += 1
    for i in range(n):
        deg[i + 1] += deg[i]
    fill = deg[:-1].copy()
    nbr = np.empty(deg[n], dtype=np.int32)
    for i in range(n):
        for q in range(half_off[i], half_off[i + 1]):
            j = half[q]
            nbr[fill[i]] = j
            fill[i] += 1
            nbr[fill[j]] = i
            fill[j] += 1
    return deg, nbr


@nb.njit(cache=True, parallel=True)
def forces(pos, rad, off, nbr, L, periodic, F, rel, smin):
    """Contact and wall forces; per sphere the largest relative overlap ``rel[i]`` (h / (r_i
    + r_j) for pairs, h / r_i for walls) and the smallest ``d / (r_i + r_j)`` (``x / r_i`` at
    walls) over its overlapping neighbours, ``smin[i]`` (infinite without overlaps)."""
    n = rad.size
    for i in nb.prange(n):
        ri = rad[i]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        worst = 0.0
        lo = np.inf
        for q in range(off[i], off[i + 1]):
            j = nbr[q]
            dx = _delta(pos[i, 0], pos[j, 0], L, periodic)
            dy = _delta(pos[i, 1], pos[j, 1], L, periodic)
            dz = _delta(pos[i, 2], pos[j, 2], L, periodic)
            s = ri + rad[j]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 < s * s:
                d = np.sqrt(d2)
                h = s - d
                if h / s > worst:
                    worst = h / s
                if d / s < lo:
                    lo = d / s
                k = min(ri, rad[j]) ** 2
                if d < 1e-12 * s:  # coincident centres: opposite fixed directions
                    sign = 1.0 if i < j else -1.0
                    fx += sign * k * h * 0.6
                    fy += sign * k * h * 0.48
                    fz += sign * k * h * 0.64
                else:
                    f = k * h / d
                    fx += f * dx
                    fy += f * dy
                    fz += f * dz
        if not periodic:
            kw = ri * ri
            for c in range(3):
                x = pos[i, c]
                h = 0.0
                if x < ri:
                    h = ri - x
                    if c == 0:
                        fx += kw * h
                    elif c == 1:
                        fy += kw * h
                    else:
                        fz += kw * h
                    if x / ri < lo:
                        lo = x / ri
                elif x > L - ri:
                    h = x - (L - ri)
                    if c == 0:
                        fx -= kw * h
                    elif c == 1:
                        fy -= kw * h
                    else:
                        fz -= kw * h
                    if (L - x) / ri < lo:
                        lo = (L - x) / ri
                if h / ri > worst:
                    worst = h / ri
        F[i, 0] = fx
        F[i, 1] = fy
        F[i, 2] = fz
        rel[i] = worst
        smin[i] = lo


@nb.njit(cache=True)
def power(F, v, mass):
    """FIRE's power P = F.v and the norms |v| and |a| (a = F / m).

    Sequential on purpose: a fixed summation order keeps the trajectory, and so the packing,
    the same for any number of threads."""
    p = 0.0
    vv = 0.0
    aa = 0.0
    for i in range(v.shape[0]):
        m = mass[i]
        for c in range(3):
            p += F[i, c] * v[i, c]
            vv += v[i, c] * v[i, c]
            a = F[i, c] / m
            aa += a * a
    return p, np.sqrt(vv), np.sqrt(aa)


@nb.njit(cache=True, parallel=True)
def md_step(pos, v, F, mass, dt, alpha, vnorm, anorm, ref, L, periodic, disp):
    """Semi-implicit Euler step with FIRE's velocity mixing; ``disp[i]`` receives the squared
    displacement since the Verlet list was built (positions ``ref``)."""
    mix = alpha * vnorm / anorm if anorm > 0 else 0.0
    for i in nb.prange(v.shape[0]):
        m = mass[i]
        d2 = 0.0
        for c in range(3):
            a = F[i, c] / m
            vc = v[i, c] + dt * a
            vc = (1.0 - alpha) * vc + mix * a
            v[i, c] = vc
            x = pos[i, c] + dt * vc
            if periodic:
                x -= L * np.floor(x / L)
                if x >= L:
                    x = 0.0
            pos[i, c] = x
            dd = _delta(x, ref[i, c], L, periodic)
            d2 += dd * dd
        disp[i] = d2
