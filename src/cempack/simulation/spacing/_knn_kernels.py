"""numba kernels of the k-NN spacing statistics in a box with walls (docs/spacing.md).

A cell list instead of a k-d tree, and the statistics taken in the same pass, so that the
N x k distance matrix is never stored:

* the points are sorted by cell (cells of about one point each), so that the points of a
  few consecutive cells of one row of cells are consecutive too: a *block*
  (:data:`BLOCK_CELLS` cells);
* for each block, the points within ``rho_b`` of its bounding box are gathered once into a
  contiguous buffer, visiting in each row of cells only the cells that reach within
  ``rho_b``; ``rho_b`` is :data:`RHO_MARGIN` times the largest k-th distance of the block
  before. Every point within ``rho_b`` of a point of the block is in the buffer;
* each point of the block scans the buffer for the points within ``lim``:
  :data:`RHO_MARGIN` times the k-th distance of the point before it (a neighbour, so
  nearly the same), or ``rho_b`` where that is smaller. At least ``k`` of them give the
  exact answer, their ``k`` nearest (quickselect, first partitioned at the point before's
  k-th distance; their order is not needed). Fewer: the scan again within ``rho_b``, and
  where that still holds fewer than ``k``, the point's own cube of cells of half-width
  ``h`` (from ``h0``), searched within its guaranteed radius ``g`` (the distance from the
  point to the nearest face of the cube that is not a wall of the grid) and grown by one
  cell until it holds ``k``;
* the scans and the selection count and partition without a branch per point (a
  mispredicted branch per candidate cost more than the arithmetic);
* the mean, variance and largest of the k distances (centre to centre, or surface gaps of the
  same k), the guard-zone test and the pooled histograms are taken from the selection.

Which radius a point is searched in changes only the time, never the answer. Their slow
twin is ``tests.naive.naive_knn_stats``.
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


@njit(nogil=True, cache=True, inline="always")
def _cell(v, lo, c, nc):
    """The cell index of coordinate ``v`` along one axis, clipped to the grid (as
    :func:`build_cells`)."""
    return min(max(int((v - lo) / c), 0), nc - 1)


@njit(nogil=True, cache=True)
def _partition(buf, ib, lo, hi, piv):
    """Lomuto partition of ``buf[lo:hi]`` (``ib`` alongside): the values below ``piv`` first;
    returns where the others start. Each element is swapped whatever its side and the
    boundary moved by the comparison's result: no branch to mispredict per element (the
    partitions of 100-NN selections are near random, and a mispredicted branch per element
    cost more than the comparisons themselves)."""
    s = lo
    for i in range(lo, hi):
        v = buf[i]
        w = ib[i]
        buf[i] = buf[s]
        ib[i] = ib[s]
        buf[s] = v
        ib[s] = w
        s += v < piv
    return s


@njit(nogil=True, cache=True)
def _select_range(buf, ib, lo, hi, kk):
    """Quickselect: ``buf[lo:hi + 1]`` partitioned so that ``buf[kk]`` is the value of that
    rank, the smaller before it (``ib`` alongside).

    Lomuto partitions (:func:`_partition`) around the median of three."""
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
        s = _partition(buf, ib, lo, hi, buf[hi])
        buf[s], buf[hi] = buf[hi], buf[s]
        ib[s], ib[hi] = ib[hi], ib[s]
        if s == kk:
            return
        if s < kk:
            lo = s + 1
        else:
            hi = s - 1


@njit(nogil=True, cache=True)
def _select(buf, ib, m, k):
    """The ``k`` smallest of ``buf[:m]`` into ``buf[:k]`` (``ib`` alongside)."""
    _select_range(buf, ib, 0, m - 1, k - 1)


@njit(nogil=True, cache=True)
def _select_near(buf, ib, m, k, piv):
    """The ``k`` smallest of ``buf[:m]`` into ``buf[:k]``, first partitioned at the value
    ``piv`` (a guess of the k-th value: the point before's): then only the side that holds
    rank ``k`` is selected further, a few values where the guess is close. Any ``piv`` gives
    the same set of values."""
    s = _partition(buf, ib, 0, m, piv)
    if s > k:
        _select_range(buf, ib, 0, s - 1, k - 1)
    elif s < k:
        _select_range(buf, ib, s, m - 1, k - 1)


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
#: it in cell order (its neighbour); and the radius gathered for a block: this times the
#: largest k-th distance of the block before.
RHO_MARGIN = 1.1
#: Consecutive cells of one row whose points make a block (one gather for all of them).
BLOCK_CELLS = 4


@njit(nogil=True, cache=True)
def _cube_knn(xs, start, q, k, grid, h, buf, ib):
    """The ``k`` nearest of point ``q`` into ``buf[:k]`` (squared centre distances, indices
    in ``ib``) by the cube of cells of half-width ``h`` around its cell, grown by one cell
    until at least ``k`` points lie within its guaranteed radius (or the cube is the whole
    grid). Returns the count found and the buffers (grown if a cube held more)."""
    lo, c, nc = grid
    px, py, pz = xs[q, 0], xs[q, 1], xs[q, 2]
    ca, cb, cc = _cell(px, lo, c, nc), _cell(py, lo, c, nc), _cell(pz, lo, c, nc)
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
        clip = g < 1e300  # not the whole grid at any distance
        g2 = g * g  # inf for the whole grid: every point counts
        m = 0
        for a in range(a0, a1 + 1):
            ex = max(lo + a * c - px, px - (lo + (a + 1) * c), 0.0)
            for b in range(b0, b1 + 1):
                ey = max(lo + b * c - py, py - (lo + (b + 1) * c), 0.0)
                z0, z1 = c0, c1
                if clip:  # only the cells of the row within g of the point
                    e2 = ex * ex + ey * ey
                    if e2 > g2:
                        continue
                    w = np.sqrt(g2 - e2)
                    z0 = max(c0, int((pz - w - lo) / c))
                    z1 = min(c1, int((pz + w - lo) / c))
                base = (a * nc + b) * nc
                s0 = start[base + z0]
                s1 = start[base + z1 + 1]
                if m + (s1 - s0) + 1 > buf.size:  # one slot beyond: written, not counted
                    nb = np.empty(2 * (m + s1 - s0 + 1))
                    ni = np.empty(nb.size, np.int64)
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
                    buf[m] = d2
                    ib[m] = j
                    m += (d2 <= g2) & (j != q)
        if m >= k:  # every point within g is in buf: its k nearest are the answer
            _select(buf, ib, m, k)
            return m, buf, ib
        if whole:
            return m, buf, ib
        h += 1


@njit(nogil=True, cache=True)
def _gather(xs, start, grid, box, rho, gp, gi):
    """Every point within ``rho`` of the axis-aligned ``box`` (x0, x1, y0, y1, z0, z1) into
    ``gp`` (3, M) and ``gi`` (M): the rows of cells within ``rho`` of the box, each from the
    first to the last of its cells that reach within ``rho`` (a superset of the points
    within ``rho`` of any point in the box). Returns M and the buffers (grown if needed)."""
    lo, c, nc = grid
    x0, x1, y0, y1, z0, z1 = box
    r2 = rho * rho
    a0 = max(int((x0 - rho - lo) / c), 0)
    a1 = min(int((x1 + rho - lo) / c), nc - 1)
    b0 = max(int((y0 - rho - lo) / c), 0)
    b1 = min(int((y1 + rho - lo) / c), nc - 1)
    m = 0
    for a in range(a0, a1 + 1):
        ex = max(lo + a * c - x1, x0 - (lo + (a + 1) * c), 0.0)
        for b in range(b0, b1 + 1):
            ey = max(lo + b * c - y1, y0 - (lo + (b + 1) * c), 0.0)
            e2 = ex * ex + ey * ey
            if e2 > r2:
                continue
            w = np.sqrt(r2 - e2)
            base = (a * nc + b) * nc
            s0 = start[base + max(int((z0 - w - lo) / c), 0)]
            s1 = start[base + min(int((z1 + w - lo) / c), nc - 1) + 1]
            if m + (s1 - s0) > gi.size:
                cap = 2 * (m + s1 - s0)
                np_, ni = np.empty((3, cap)), np.empty(cap, np.int64)
                for t in range(m):
                    np_[0, t], np_[1, t], np_[2, t] = gp[0, t], gp[1, t], gp[2, t]
                    ni[t] = gi[t]
                gp, gi = np_, ni
            for j in range(s0, s1):
                gp[0, m], gp[1, m], gp[2, m] = xs[j, 0], xs[j, 1], xs[j, 2]
                gi[m] = j
                m += 1
    return m, gp, gi


@njit(nogil=True, cache=True)
def _scan(gp, gi, m_g, xs, p, lim, buf, ib):
    """The squared distances from point ``p`` to the ``m_g`` gathered points, those within
    ``lim`` (but ``p`` itself) first in ``buf`` (``ib`` alongside); returns their count.
    ``buf`` holds ``m_g + 1``: every value is written, and counted without a branch."""
    px, py, pz = xs[p, 0], xs[p, 1], xs[p, 2]
    l2 = lim * lim
    m = 0
    for j in range(m_g):
        dx = gp[0, j] - px
        dy = gp[1, j] - py
        dz = gp[2, j] - pz
        d2 = dx * dx + dy * dy + dz * dz
        buf[m] = d2
        ib[m] = gi[j]
        m += (d2 <= l2) & (gi[j] != p)
    return m


@njit(nogil=True, cache=True, inline="always")
def _sum(v, k):
    """The sum of ``v[:k]`` in four running sums (a fixed order: the same bits every run,
    and no chain of k dependent additions)."""
    a0 = a1 = a2 = a3 = 0.0
    t = 0
    while t + 4 <= k:
        a0 += v[t]
        a1 += v[t + 1]
        a2 += v[t + 2]
        a3 += v[t + 3]
        t += 4
    while t < k:
        a0 += v[t]
        t += 1
    return (a0 + a1) + (a2 + a3)


@njit(nogil=True, cache=True, inline="always")
def _sum_sq(v, k, mu):
    """The sum of ``(v[t] - mu)**2`` over ``v[:k]``, as :func:`_sum`."""
    a0 = a1 = a2 = a3 = 0.0
    t = 0
    while t + 4 <= k:
        d0, d1, d2, d3 = v[t] - mu, v[t + 1] - mu, v[t + 2] - mu, v[t + 3] - mu
        a0 += d0 * d0
        a1 += d1 * d1
        a2 += d2 * d2
        a3 += d3 * d3
        t += 4
    while t < k:
        d0 = v[t] - mu
        a0 += d0 * d0
        t += 1
    return (a0 + a1) + (a2 + a3)


@njit(nogil=True, cache=True)
def _record(p, buf, ib, cells, query, out, val, norm):
    """Write the statistics of point ``p`` from its ``k`` nearest in ``buf[:k]`` (squared
    centre distances, indices in ``ib``; ``norm``: bins per unit of the uniform histogram
    edges); returns its k-th centre distance."""
    xs, rs, _, _, _, _ = cells
    k, _, surface, L, guard, edges = query
    mean, var, kth, keep, hist, hist_g = out
    nbins = edges.size - 1
    e0 = edges[0]
    dk2 = -1.0
    tk = 0
    for t in range(k):  # the k-th nearest by centre (the first of equals)
        b = buf[t]
        tk = t if b > dk2 else tk
        dk2 = max(dk2, b)
    # loops without branches, so that the compiler can take several values at a time
    for t in range(k):
        val[t] = np.sqrt(buf[t])
    if surface:
        rp = rs[p]
        for t in range(k):
            val[t] = val[t] - rp - rs[ib[t]]
    mu = _sum(val, k) / k
    s2 = _sum_sq(val, k, mu)
    mean[p] = mu
    var[p] = s2 / k
    kth[p] = val[tk]
    dk = np.sqrt(dk2)
    kept = False
    if guard:
        px, py, pz = xs[p, 0], xs[p, 1], xs[p, 2]
        kept = min(px, py, pz, L - px, L - py, L - pz) >= dk
        keep[p] = kept
    for t in range(k):
        if val[t] < e0 or val[t] > edges[nbins]:  # as numpy.histogram: left out
            continue
        i = _bin(val[t], edges, nbins, e0, norm)
        hist[i] += 1
        if kept:
            hist_g[i] += 1
    return dk


@njit(nogil=True, cache=True)
def _block(xs, start, grid, q, q1):
    """The end of the block that starts at point ``q`` (the points of the next
    :data:`BLOCK_CELLS` cells of its row, within ``q1``) and the block's bounding box."""
    lo, c, nc = grid
    ca, cb = _cell(xs[q, 0], lo, c, nc), _cell(xs[q, 1], lo, c, nc)
    cc = _cell(xs[q, 2], lo, c, nc)
    qe = min(q1, start[(ca * nc + cb) * nc + min(cc + BLOCK_CELLS, nc)])
    x0 = x1 = xs[q, 0]
    y0 = y1 = xs[q, 1]
    z0 = z1 = xs[q, 2]
    for p in range(q + 1, qe):
        x0, x1 = min(x0, xs[p, 0]), max(x1, xs[p, 0])
        y0, y1 = min(y0, xs[p, 1]), max(y1, xs[p, 1])
        z0, z1 = min(z0, xs[p, 2]), max(z1, xs[p, 2])
    return qe, (x0, x1, y0, y1, z0, z1)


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
    xs, _, start, lo, c, nc = cells
    grid = (lo, c, nc)
    k, h0, _, _, _, edges = query
    span = edges[-1] - edges[0]
    norm = (edges.size - 1) / span if span > 0.0 else 0.0
    buf = np.empty(4096)
    ib = np.empty(4096, np.int64)
    gp = np.empty((3, 4096))
    gi = np.empty(4096, np.int64)
    val = np.empty(k)
    rho_b = h0 * c  # the first block: the first cube's half-width
    prev = 0.0  # the k-th distance of the point before (0: none, or not exact)
    q = q0
    while q < q1:
        qe, box = _block(xs, start, grid, q, q1)
        m_g, gp, gi = _gather(xs, start, grid, box, rho_b, gp, gi)
        if buf.size < m_g + 1:
            buf = np.empty(2 * (m_g + 1))
            ib = np.empty(buf.size, np.int64)
        widest = 0.0
        for p in range(q, qe):
            lim = RHO_MARGIN * prev
            if lim <= 0.0 or lim > rho_b:
                lim = rho_b
            m = _scan(gp, gi, m_g, xs, p, lim, buf, ib)
            if m < k and lim < rho_b:
                m = _scan(gp, gi, m_g, xs, p, rho_b, buf, ib)
            if m >= k:  # every point within lim is in buf: its k nearest are the answer
                if prev > 0.0:
                    _select_near(buf, ib, m, k, prev * prev)
                else:
                    _select(buf, ib, m, k)
            else:
                m, buf, ib = _cube_knn(xs, start, p, k, grid, h0, buf, ib)
            dk = _record(p, buf, ib, cells, query, out, val, norm)
            prev = dk if m >= k else 0.0
            widest = max(widest, dk)
        if widest > 0.0:
            rho_b = RHO_MARGIN * widest
        q = qe
