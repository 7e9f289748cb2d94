"""numba kernels of the k-NN spacing statistics in a box with walls (docs/spacing.md).

A cell list instead of a k-d tree, and the statistics taken in the same pass, so that the
N x k distance matrix is never stored:

* the points are sorted by cell (cells of about one point each);
* for each point, the cube of cells of half-width ``h`` around its cell is searched for the
  points within its guaranteed radius ``g`` (the distance from the point to the nearest face
  of the cube that is not a wall of the grid), visiting in each row only the cells that
  reach within ``g``; every point that close is in the cube, so if there are at least ``k``
  of them their ``k`` nearest are exact (quickselect; their order is not needed); otherwise
  ``h`` grows by one and the point is done again;
* a point first searches only within ``rho``, :data:`RHO_MARGIN` times the k-th distance of
  the point before it in cell order (a neighbour, so nearly the same), where that is inside
  ``g``: every point within ``rho`` is in the cube too, so at least ``k`` of them again give
  the exact answer, and fewer send the point to the whole cube. In a packing the PC centres
  crowd between the coarse grains, so the k-th distance is often well below what the mean
  density (and so the cell size) suggests, and ``g`` holds two or three times ``k`` points;
* the scan and the selection count and partition without a branch per point (a mispredicted
  branch per candidate cost more than the arithmetic);
* the mean, variance and largest of the k distances (centre to centre, or surface gaps of the
  same k), the guard-zone test and the pooled histograms are taken from the selection.

Their slow twin is ``tests.naive.naive_knn_stats``.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

__all__ = ["build_cells", "knn_stats"]


def build_cells(x, lo, c, nc):
    """Cell of each point (``nc`` cells of edge ``c`` per axis from ``lo``), the order that
    sorts the points by cell, and the start of each cell's run in that order (numpy: no
    kernel to compile)."""
    ijk = np.clip(((np.asarray(x) - lo) / c).astype(np.int64), 0, nc - 1)
    cell = (ijk[:, 0] * nc + ijk[:, 1]) * nc + ijk[:, 2]
    order = np.argsort(cell, kind="stable")
    start = np.zeros(nc**3 + 1, dtype=np.int64)
    np.cumsum(np.bincount(cell, minlength=nc**3), out=start[1:])
    return order, start


@njit(cache=True)
def _select(buf, ib, m, k):
    """Quickselect: the ``k`` smallest of ``buf[:m]`` into ``buf[:k]`` (``ib`` alongside).

    Lomuto partitions around the median of three, each element swapped whatever its side
    and the boundary moved by the comparison's result: no branch to mispredict per element
    (the partitions of 100-NN selections are near random, and a mispredicted branch per
    element cost more than the comparisons themselves)."""
    lo, hi = 0, m - 1
    while lo < hi:
        mid = (lo + hi) >> 1
        a, b, c = buf[lo], buf[mid], buf[hi]
        p = hi
        if (a <= b) == (b <= c):
            p = mid
        elif (b <= a) == (a <= c):
            p = lo
        buf[p], buf[hi] = buf[hi], buf[p]
        ib[p], ib[hi] = ib[hi], ib[p]
        piv = buf[hi]
        s = lo
        for i in range(lo, hi):
            v = buf[i]
            w = ib[i]
            buf[i] = buf[s]
            ib[i] = ib[s]
            buf[s] = v
            ib[s] = w
            s += v < piv
        buf[s], buf[hi] = buf[hi], buf[s]
        ib[s], ib[hi] = ib[hi], ib[s]
        if s == k - 1:
            return
        if s < k - 1:
            lo = s + 1
        else:
            hi = s - 1


@njit(cache=True)
def _bin(v, edges, nbins, lo, norm):
    """numpy.histogram's bin of ``v`` for uniform ``edges`` (the last edge included)."""
    i = int((v - lo) * norm)
    if i >= nbins:
        i = nbins - 1
    if i < 0:
        i = 0
    if v < edges[i]:
        i -= 1
    elif v >= edges[i + 1] and i + 1 != nbins:
        i += 1
    return i


#: The points of :func:`knn_stats`, sorted by cell (:func:`build_cells`): ``xs`` (N, 3),
#: their radii ``rs`` (used for surface gaps), the start of each cell's run ``start``
#: (nc**3 + 1), the cells' origin ``lo`` and edge ``c``, and ``nc`` cells per axis.
KnnCells = namedtuple("KnnCells", ["xs", "rs", "start", "lo", "c", "nc"])
#: What :func:`knn_stats` measures: ``k`` neighbours, the first cube's half-width ``h0``
#: (cells), ``surface`` gaps d - r_i - r_j of the k nearest by centre instead of centre
#: distances, the box edge ``L`` of the guard zone (walls at 0 and L), ``guard`` (a point is
#: kept when its k-th centre distance is at most its distance to the nearest wall) and the
#: uniform histogram ``edges``.
KnnQuery = namedtuple("KnnQuery", ["k", "h0", "surface", "L", "guard", "edges"])
#: The outputs of :func:`knn_stats`: per point ``mean`` and ``var`` of its k values, ``kth``
#: (its k-th value by centre), ``keep`` (kept by the guard zone), and the histograms of all
#: values ``hist`` and of the kept points ``hist_g``.
KnnOut = namedtuple("KnnOut", ["mean", "var", "kth", "keep", "hist", "hist_g"])


#: The first radius searched for a point: this times the k-th distance of the point before
#: it in cell order (its neighbour); wider if fewer than k points lie within.
RHO_MARGIN = 1.1


@njit(nogil=True, cache=True, error_model="python")
def knn_stats(cells, query, q0, q1, out):
    """The k-NN statistics of the points ``q0 .. q1 - 1`` of ``xs`` (sorted by cell) among
    all the others, written into the outputs (the GIL released: threads run ranges side by
    side, each with its own histograms).

    Parameters
    ----------
    cells : KnnCells
        The points sorted by cell (:func:`build_cells`) with their radii and the grid.
    query : KnnQuery
        Neighbours, first cube, surface gaps or centre distances, the guard zone and the
        histogram edges.
    q0, q1 : int
        The range of points done by this call.
    out : KnnOut
        Written for the range (``mean``, ``var``, ``kth``, ``keep``) and incremented
        (``hist``, ``hist_g``).
    """
    xs, rs, start, lo, c, nc = cells
    k, h0, surface, L, guard, edges = query
    mean, var, kth, keep, hist, hist_g = out
    nbins = edges.size - 1
    e0 = edges[0]
    span = edges[-1] - edges[0]
    norm = nbins / span if span > 0.0 else 0.0
    cap = 4096
    buf = np.empty(cap)
    ib = np.empty(cap, np.int64)
    val = np.empty(k)
    rho = 0.0
    for q in range(q0, q1):
        px, py, pz = xs[q, 0], xs[q, 1], xs[q, 2]
        ca = min(max(int((px - lo) / c), 0), nc - 1)
        cb = min(max(int((py - lo) / c), 0), nc - 1)
        cc = min(max(int((pz - lo) / c), 0), nc - 1)
        # the radius searched first: a little beyond the last point's k-th distance (its
        # neighbour in cell order), when that is inside the cube's guaranteed radius
        h = h0 if rho <= 0.0 else max(1, int(np.ceil(rho / c)))
        m = 0
        use_rho = rho > 0.0
        while True:
            a0, a1 = max(ca - h, 0), min(ca + h, nc - 1)
            b0, b1 = max(cb - h, 0), min(cb + h, nc - 1)
            c0, c1 = max(cc - h, 0), min(cc + h, nc - 1)
            whole = a0 == 0 and a1 == nc - 1 and b0 == 0 and b1 == nc - 1
            whole = whole and c0 == 0 and c1 == nc - 1
            g = 1e300  # guaranteed radius: nearest face of the cube inside the grid
            if a0 > 0:
                g = min(g, px - (lo + a0 * c))
            if a1 < nc - 1:
                g = min(g, lo + (a1 + 1) * c - px)
            if b0 > 0:
                g = min(g, py - (lo + b0 * c))
            if b1 < nc - 1:
                g = min(g, lo + (b1 + 1) * c - py)
            if c0 > 0:
                g = min(g, pz - (lo + c0 * c))
            if c1 < nc - 1:
                g = min(g, lo + (c1 + 1) * c - pz)
            lim = rho if use_rho and rho < g else g
            clip = lim < 1e300  # not the whole grid at any distance
            g2 = lim * lim  # inf for the whole grid: every point counts
            m = 0
            for a in range(a0, a1 + 1):
                ex = max(lo + a * c - px, px - (lo + (a + 1) * c), 0.0)
                for b in range(b0, b1 + 1):
                    ey = max(lo + b * c - py, py - (lo + (b + 1) * c), 0.0)
                    z0, z1 = c0, c1
                    if clip:  # only the cells of the row within lim of the point
                        e2 = ex * ex + ey * ey
                        if e2 > g2:
                            continue
                        w = np.sqrt(g2 - e2)
                        z0 = max(c0, int((pz - w - lo) / c))
                        z1 = min(c1, int((pz + w - lo) / c))
                    base = (a * nc + b) * nc
                    s0 = start[base + z0]
                    s1 = start[base + z1 + 1]
                    if m + (s1 - s0) + 1 > cap:  # one slot beyond: written, not counted
                        cap = 2 * (m + s1 - s0 + 1)
                        nb = np.empty(cap)
                        ni = np.empty(cap, np.int64)
                        for t in range(m):  # loops: slice copies cost seconds to compile
                            nb[t] = buf[t]
                            ni[t] = ib[t]
                        buf = nb
                        ib = ni
                    for j in range(s0, s1):
                        dx = xs[j, 0] - px
                        dy = xs[j, 1] - py
                        dz = xs[j, 2] - pz
                        d2 = dx * dx + dy * dy + dz * dz
                        # kept if within lim and not the point itself (beyond: not needed,
                        # or the search widens); written either way, counted without a branch
                        buf[m] = d2
                        ib[m] = j
                        m += (d2 <= g2) & (j != q)
            if m >= k:  # every point within lim is in buf: its k nearest are the answer
                _select(buf, ib, m, k)
                break
            if lim < g:  # fewer than k within rho: the whole cube next
                use_rho = False
                continue
            if whole:
                break
            h += 1
        dk2 = -1.0
        tk = 0
        for t in range(k):
            if buf[t] > dk2:  # the k-th nearest by centre
                dk2 = buf[t]
                tk = t
            d = np.sqrt(buf[t])
            if surface:
                d = d - rs[q] - rs[ib[t]]
            val[t] = d
        s = 0.0
        for t in range(k):
            s += val[t]
        mu = s / k
        s2 = 0.0
        for t in range(k):
            s2 += (val[t] - mu) * (val[t] - mu)
        mean[q] = mu
        var[q] = s2 / k
        rho = RHO_MARGIN * np.sqrt(dk2) if m >= k else 0.0
        kth[q] = val[tk]
        kept = False
        if guard:
            wall = min(px, py, pz, L - px, L - py, L - pz)
            kept = wall >= np.sqrt(dk2)
            keep[q] = kept
        for t in range(k):
            if val[t] < e0 or val[t] > edges[nbins]:  # as numpy.histogram: left out
                continue
            i = _bin(val[t], edges, nbins, e0, norm)
            hist[i] += 1
            if kept:
                hist_g[i] += 1
