"""Compiled kernels of the dense packing: soft-sphere energy minimisation by FIRE (numba).

Energy of a configuration with (inflated) radii r:

.. math::

    E = \\sum_{i<j} \\tfrac12 k_{ij} h_{ij}^2,
    \\qquad h_{ij} = \\max(0, r_i + r_j - d_{ij}),\\quad k_{ij} = \\min(r_i, r_j)^2,

with per-sphere masses :math:`m_i = r_i^2`. With these choices a sphere's stiffness per mass,
:math:`\\sum_j k_{ij} / m_i`, is of order 10 whatever its size (a coarse grain touches many
fine ones, each with a small stiffness), so one time step suits size ratios of 100. Walls
are hard constraints (a centre stays at least r_i from each face).

Neighbours come from a Verlet list (pairs closer than r_i + r_j + skin) built on size-banded
cell grids (radii within a factor 2 per band): the pairs of two bands are searched from the
side that costs less (:func:`cempack.packing.dense._scan_plan`), and those within a band from
each sphere to the later ones. The list is stored both ways (CSR), so forces are gathered
per sphere in a fixed order: the result does not depend on the number of threads.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._kernels import _cell_range, _delta, band_of, clearance, insert, rand01


@nb.njit(cache=True)
def insert_best_of(pos, rad, placed, rest, n_cand, state, L, periodic, grid):
    """Start positions for the spheres random placement left out (``auto``).

    Spheres ``rest`` (largest first) each go to the best of ``n_cand`` uniform candidates:
    the one with the largest clearance min_j(d_j - r_j) from the spheres already there
    (``placed``, then the earlier ones of ``rest``). They still overlap; the minimisation
    removes that, and starting from shallow overlaps it needs fewer steps than from
    uniformly random centres.
    """
    band_R, band_cs, band_n, band_off, head = grid
    band_count = np.zeros(band_R.size, dtype=np.int64)
    nxt = np.full(rad.size, -1, dtype=np.int32)
    for j in placed:
        insert(j, pos, rad, band_R, band_cs, band_n, band_off, band_count, head, nxt)
    for i in rest:
        r = rad[i]
        lo = 0.0 if periodic else r
        span = L if periodic else L - 2 * r
        best, bx, by, bz = -np.inf, lo, lo, lo
        for k in range(n_cand):
            x = lo + rand01(state) * span
            y = lo + rand01(state) * span
            z = lo + rand01(state) * span
            c = clearance(
                x,
                y,
                z,
                r,
                0.0,
                pos,
                rad,
                band_R,
                band_cs,
                band_n,
                band_off,
                band_count,
                head,
                nxt,
                L,
                periodic,
            )
            if k == 0 or c > best:
                best, bx, by, bz = c, x, y, z
            if c >= r:  # fits: no overlap at all
                break
        pos[i, 0] = bx
        pos[i, 1] = by
        pos[i, 2] = bz
        insert(i, pos, rad, band_R, band_cs, band_n, band_off, band_count, head, nxt)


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
def _scan(
    i,
    pos,
    rad,
    bnd,
    band_R,
    band_cs,
    band_n,
    band_off,
    scans,
    start,
    L,
    periodic,
    skin,
    out,
    at,
    end,
):
    """Pairs (i, j) closer than r_i + r_j + skin, j in a band that i's band scans
    (``scans[b_i, b]``; within its own band, j > i). Writes the j into ``out[at:end]`` as
    far as they fit; returns their number. Spheres must be in :func:`cell_sort` order."""
    c = 0
    ri = rad[i]
    bi = bnd[i]
    for b in range(band_R.size):
        if not scans[bi, b]:
            continue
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
                        if j > i or bnd[j] != bi:
                            dx = _delta(pos[i, 0], pos[j, 0], L, periodic)
                            dy = _delta(pos[i, 1], pos[j, 1], L, periodic)
                            dz = _delta(pos[i, 2], pos[j, 2], L, periodic)
                            lim = ri + rad[j] + skin
                            if dx * dx + dy * dy + dz * dz < lim * lim:
                                if at + c < end:
                                    out[at + c] = j
                                c += 1
    return c


@nb.njit(cache=True, parallel=True)
def verlet_pairs(
    pos, rad, bnd, band_R, band_cs, band_n, band_off, scans, start, L, periodic, skin, guess, chunks
):
    """Verlet list in CSR form, both directions: neighbours of i are nbr[off[i]:off[i+1]].

    ``scans[a, b]``: spheres of band a search band b for partners; for a != b exactly one of
    ``scans[a, b]`` and ``scans[b, a]`` must be set, and every ``scans[a, a]`` (each pair is
    found once, from the side that is cheaper to search from: :func:`scan_plan`).

    ``guess[i]``: expected number of half-list partners of i (e.g. from the previous list);
    one search fills slots of that size plus a margin, and only the spheres that overflow
    them are searched again. ``chunks``: parallel chunks of the transposition (any number
    gives the same list). Returns (off, nbr, half-list counts).
    """
    n = rad.size
    cap = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        cap[i + 1] = cap[i] + guess[i] + guess[i] // 4 + 4
    buf = np.empty(cap[n], dtype=np.int32)
    cnt = np.zeros(n, dtype=np.int64)
    for i in nb.prange(n):
        cnt[i] = _scan(
            i,
            pos,
            rad,
            bnd,
            band_R,
            band_cs,
            band_n,
            band_off,
            scans,
            start,
            L,
            periodic,
            skin,
            buf,
            cap[i],
            cap[i + 1],
        )
    src = cap[:-1].copy()
    n_over = 0
    for i in range(n):
        if cnt[i] > cap[i + 1] - cap[i]:
            n_over += 1
    if n_over:
        over = np.empty(n_over, dtype=np.int64)
        extra = np.zeros(n_over + 1, dtype=np.int64)
        k = 0
        for i in range(n):
            if cnt[i] > cap[i + 1] - cap[i]:
                over[k] = i
                extra[k + 1] = extra[k] + cnt[i]
                k += 1
        buf2 = np.empty(extra[n_over], dtype=np.int32)
        for k in nb.prange(n_over):
            i = over[k]
            _scan(
                i,
                pos,
                rad,
                bnd,
                band_R,
                band_cs,
                band_n,
                band_off,
                scans,
                start,
                L,
                periodic,
                skin,
                buf2,
                extra[k],
                extra[k + 1],
            )
        grown = np.empty(buf.size + buf2.size, dtype=np.int32)
        grown[: buf.size] = buf
        grown[buf.size :] = buf2
        buf = grown
        for k in range(n_over):
            src[over[k]] = cap[n] + extra[k]
    deg, nbr = _both_ways(buf, src, cnt, chunks)
    return deg, nbr, cnt


@nb.njit(cache=True, parallel=True)
def _both_ways(buf, src, cnt, n_chunks):
    """CSR of the full list from the half list (sphere i: ``buf[src[i]:src[i] + cnt[i]]``).

    Row i holds its own half-list partners, then the spheres whose half lists hold i, in
    increasing order: a fixed layout, whatever the number of chunks (contiguous ranges of
    i, processed in parallel, each writing its own slots of every row).
    """
    n = cnt.size
    bounds = np.linspace(0, n, n_chunks + 1).astype(np.int64)
    hist = np.zeros((n_chunks, n), dtype=np.int64)
    for t in nb.prange(n_chunks):
        for i in range(bounds[t], bounds[t + 1]):
            for q in range(src[i], src[i] + cnt[i]):
                hist[t, buf[q]] += 1
    deg = np.zeros(n + 1, dtype=np.int64)
    for j in range(n):
        d = cnt[j]
        for t in range(n_chunks):
            d += hist[t, j]
        deg[j + 1] = deg[j] + d
    for j in nb.prange(n):  # hist becomes each chunk's first slot in row j
        at = deg[j] + cnt[j]
        for t in range(n_chunks):
            h = hist[t, j]
            hist[t, j] = at
            at += h
    nbr = np.empty(deg[n], dtype=np.int32)
    for t in nb.prange(n_chunks):
        for i in range(bounds[t], bounds[t + 1]):
            at = deg[i]
            for q in range(src[i], src[i] + cnt[i]):
                j = buf[q]
                nbr[at] = j
                at += 1
                nbr[hist[t, j]] = i
                hist[t, j] += 1
    return deg, nbr


@nb.njit(cache=True, parallel=True)
def forces(pos, rad, off, nbr, L, periodic, F, rel, smin):
    """Contact forces; per sphere the largest relative overlap ``rel[i]`` (h / (r_i + r_j))
    and the smallest ``d / (r_i + r_j)`` over its overlapping neighbours, ``smin[i]``
    (infinite without overlaps). Walls are hard (:func:`md_step`), so they add nothing."""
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
def md_step(pos, v, F, mass, rad, dt, alpha, vnorm, anorm, ref, L, periodic, disp):
    """Semi-implicit Euler step with FIRE's velocity mixing; ``disp[i]`` receives the squared
    displacement since the Verlet list was built (positions ``ref``). Periodic: centres
    wrap. Walls: hard, a centre is put back at r_i from a face it crossed and its velocity
    towards the face is removed."""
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
            elif x < rad[i]:
                x = rad[i]
                if vc < 0.0:
                    v[i, c] = 0.0
            elif x > L - rad[i]:
                x = L - rad[i]
                if vc > 0.0:
                    v[i, c] = 0.0
            pos[i, c] = x
            dd = _delta(x, ref[i, c], L, periodic)
            d2 += dd * dd
        disp[i] = d2
