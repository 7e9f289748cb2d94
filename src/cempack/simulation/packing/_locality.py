"""The neighbour grid of every packing kernel (numba), in the manner of freud's ``locality``:
one size-banded cell grid in two layouts and one walk over the cells near a point.

* **Size bands.** Band ``b`` holds radii in ``(R_b/2, R_b]`` with ``R_b = r_max / 2**b`` in
  cells at least ``2 R_b`` wide. A sphere of radius ``r <= R_b`` meets sphere ``j`` of band
  ``b`` only if their centres are closer than ``r + R_b``, so per band a query visits at most
  3 cells per axis: the cost per query is O(number of bands) = O(log(d_max/d_min)), not
  O((d_max/d_min)^3) as with one grid sized by the largest sphere (docs/placement.md,
  "Neighbour search"). The cells of all bands share one global numbering: cell
  ``(ix, iy, iz)`` of band ``b`` is ``band_off[b] + (iz * n_b + iy) * n_b + ix``.
* **Two layouts of the same grid.** :class:`LinkedGrid` (head/next linked lists) takes
  spheres in and out one at a time, as placement and relaxation need. :class:`CellGrid` (the
  spheres of a cell contiguous, as in compressed sparse rows) is built once, by
  :func:`cell_sort` from positions or by :func:`sorted_cells` from a :class:`LinkedGrid`;
  reading neighbours from it touches memory in order, where the linked lists jump about.
* **One walk.** :func:`visit_window` visits the cells of one band within a reach of a point,
  with wrap-around in a periodic box, and hands each cell to a visitor; every search here
  (:func:`clearance`, :func:`gather`, the free-region block test, the Verlet-list scans) is a
  visitor of a few lines, so the walk itself is written once.

The k-nearest-neighbour statistics (:mod:`cempack.simulation.spacing._knn_kernels`) walk a
grid of their own: they need cubes of cells in growing shells until the k-th neighbour is
certain, not a window of fixed reach.
"""

from __future__ import annotations

from collections import namedtuple

import numba as nb
import numpy as np

from ._primitives import prefetch

#: The size bands' grid as linked lists: band radii ``band_R``, cell sizes ``band_cs``, cells
#: per axis ``band_n``, offsets of each band's cells ``band_off``, spheres per band
#: ``band_count``, first sphere of each cell ``head`` and next sphere ``nxt`` (-1 ends a list)
#: (built empty by :func:`cempack.simulation.packing.core.linked_grid`).
LinkedGrid = namedtuple(
    "LinkedGrid", ["band_R", "band_cs", "band_n", "band_off", "band_count", "head", "nxt"]
)

#: The same bands with the spheres sorted by (band, cell): the spheres of global cell c are
#: ``members[start[c]:start[c + 1]]`` (:func:`cell_sort`, :func:`sorted_cells`).
CellGrid = namedtuple("CellGrid", ["band_R", "band_cs", "band_n", "band_off", "start", "members"])


@nb.njit(error_model="numpy", cache=True, inline="always")
def delta(a, b, L, periodic):
    """a - b, as the minimum image in a periodic box of edge L."""
    d = a - b
    if periodic:
        d -= L * np.floor(d / L + 0.5)
    return d


@nb.njit(error_model="numpy", cache=True)
def cell_range(x, reach, cs, n, periodic):
    """Cells (lo, hi, wrap) of a grid of n cells of size cs within ``reach`` of x."""
    lo = int(np.floor((x - reach) / cs))
    hi = int(np.floor((x + reach) / cs))
    if periodic:
        if hi - lo + 1 >= n:
            return 0, n - 1, False
        return lo, hi, True
    if lo < 0:
        lo = 0
    if hi > n - 1:
        hi = n - 1
    return lo, hi, False


@nb.njit(error_model="numpy", cache=True, inline="always")
def band_of(r, band_R):
    """Band b with R_b / 2 < r <= R_b (the last band takes anything smaller)."""
    b = 0
    while b < band_R.size - 1 and r <= 0.5 * band_R[b]:
        b += 1
    return b


@nb.njit(error_model="numpy", cache=True, inline="always")
def cell_of(x, y, z, b, band_cs, band_n, band_off):
    """Global cell of the point (x, y, z) in band b (points on or beyond the box's faces go
    to the cells at the faces)."""
    cs = band_cs[b]
    n = band_n[b]
    ix = min(max(int(x / cs), 0), n - 1)
    iy = min(max(int(y / cs), 0), n - 1)
    iz = min(max(int(z / cs), 0), n - 1)
    return band_off[b] + (iz * n + iy) * n + ix


@nb.njit(error_model="numpy", cache=True, inline="always")
def window(grid, b, x, y, z, reach, periodic):
    """The cells of band ``b`` within ``reach`` of (x, y, z): cells per axis, the band's
    offset in the global numbering, and (lo, hi, wrap) per axis (:func:`cell_range`)."""
    cs = grid.band_cs[b]
    n = grid.band_n[b]
    return (
        n,
        grid.band_off[b],
        cell_range(x, reach, cs, n, periodic),
        cell_range(y, reach, cs, n, periodic),
        cell_range(z, reach, cs, n, periodic),
    )


@nb.njit(error_model="numpy", cache=True, inline="always")
def visit_window(grid, b, x, y, z, reach, periodic, visitor, ctx, st):
    """Hand every cell of band ``b`` within ``reach`` of (x, y, z) to ``visitor``.

    The cells are visited z-, then y-, then x-major (wrapped in a periodic box), each as
    ``st, stop = visitor(cell, ctx, st)`` with its global cell number; ``ctx`` is what the
    visitor reads, ``st`` what it carries from cell to cell. The walk ends early when the
    visitor returns ``stop``. Returns ``(st, stopped)``.
    """
    return walk_window(window(grid, b, x, y, z, reach, periodic), visitor, ctx, st)


@nb.njit(error_model="numpy", cache=True, inline="always")
def walk_window(win, visitor, ctx, st):
    """:func:`visit_window` over a :func:`window` found already (a caller that also reads
    the window for something else finds it once)."""
    n, off, (x0, x1, wx), (y0, y1, wy), (z0, z1, wz) = win
    for kz in range(z0, z1 + 1):
        iz = kz % n if wz else kz
        for ky in range(y0, y1 + 1):
            iy = ky % n if wy else ky
            row = off + (iz * n + iy) * n
            for kx in range(x0, x1 + 1):
                st, stop = visitor(row + (kx % n if wx else kx), ctx, st)
                if stop:
                    return st, True
    return st, False


# ------------------------------------------------------------------ the linked layout
@nb.njit(error_model="numpy", cache=True, inline="always")
def _cell_of(j, pos, rad, grid):
    """Size band of sphere j and its cell in the :class:`LinkedGrid`."""
    b = band_of(rad[j], grid.band_R)
    return b, cell_of(pos[j, 0], pos[j, 1], pos[j, 2], b, grid.band_cs, grid.band_n, grid.band_off)


@nb.njit(error_model="numpy", cache=True)
def insert(j, pos, rad, grid):
    """Register placed sphere j in the :class:`LinkedGrid` of its size band."""
    b, cell = _cell_of(j, pos, rad, grid)
    grid.nxt[j] = grid.head[cell]
    grid.head[cell] = j
    grid.band_count[b] += 1


@nb.njit(error_model="numpy", cache=True)
def take_out(j, pos, rad, grid):
    """Unlink sphere j from the :class:`LinkedGrid` (the inverse of :func:`insert`; its
    position must be the one it was inserted at)."""
    b, cell = _cell_of(j, pos, rad, grid)
    k = grid.head[cell]
    if k == j:
        grid.head[cell] = grid.nxt[j]
    else:
        while grid.nxt[k] != j:
            k = grid.nxt[k]
        grid.nxt[k] = grid.nxt[j]
    grid.nxt[j] = -1
    grid.band_count[b] -= 1


@nb.njit(error_model="numpy", cache=True, inline="always")
def _clear_cell(cell, ctx, best):
    """Visitor of :func:`clearance`: the spheres of one cell of the linked grid."""
    x, y, z, r_reach, r_floor, pos, rad, nxt, L, periodic, head = ctx
    j = head[cell]
    while j >= 0:
        dx = delta(x, pos[j, 0], L, periodic)
        dy = delta(y, pos[j, 1], L, periodic)
        dz = delta(z, pos[j, 2], L, periodic)
        d2 = dx * dx + dy * dy + dz * dz
        s = r_floor + rad[j]
        if d2 < s * s:
            return -np.inf, True  # overlaps even the smallest radius it may serve
        s = r_reach + rad[j]
        if d2 < s * s:
            c = np.sqrt(d2) - rad[j]
            if c < best:
                best = c
        j = nxt[j]
    return best, False


@nb.njit(error_model="numpy", cache=True, inline="always")
def _prefetch_heads(head, win):
    """Ask the caches for the first cell of every row of cells of the :func:`window`
    ``win``, before :func:`walk_window` visits them, so that the rows' first reads wait on
    memory together, not one after another."""
    n, off, (x0, _, wx), (y0, y1, wy), (z0, z1, wz) = win
    ix = x0 % n if wx else x0
    for kz in range(z0, z1 + 1):
        iz = kz % n if wz else kz
        for ky in range(y0, y1 + 1):
            iy = ky % n if wy else ky
            prefetch(head, off + (iz * n + iy) * n + ix)


@nb.njit(error_model="numpy", cache=True)
def clearance(x, y, z, r_reach, r_floor, pos, rad, grid, L, periodic):
    """min_j (|x - x_j| - r_j) over placed spheres that could block a radius <= r_reach.

    A sphere of radius r fits at x iff the clearance is >= r. The search stops with -inf as
    soon as a sphere overlaps a sphere of radius ``r_floor`` there (then nothing the candidate
    may serve fits; for ``r_floor = r_reach = r`` this is the exact overlap test
    distance < r + r_j). Returns +inf when no sphere is within reach. Bands are searched
    finest first: candidates that fail mostly fail on a near neighbour of their own size.
    """
    ctx = (x, y, z, r_reach, r_floor, pos, rad, grid.nxt, L, periodic, grid.head)
    best = np.inf
    for bb in range(grid.band_R.size):
        b = grid.band_R.size - 1 - bb
        if grid.band_count[b] == 0:
            continue
        win = window(grid, b, x, y, z, r_reach + grid.band_R[b], periodic)
        _prefetch_heads(grid.head, win)
        best, stop = walk_window(win, _clear_cell, ctx, best)
        if stop:
            return best
    return best


@nb.njit(error_model="numpy", cache=True)
def overlaps(x, y, z, r, pos, rad, grid, L, periodic):
    """True if a sphere (x, y, z, r) overlaps a placed one: distance < r + r_j."""
    return clearance(x, y, z, r, r, pos, rad, grid, L, periodic) < r


@nb.njit(error_model="numpy", cache=True, inline="always")
def _gather_cell(cell, grid, st):
    """Visitor of :func:`gather`: append the spheres of one cell, growing the buffer."""
    buf, cnt = st
    j = grid.head[cell]
    while j >= 0:
        if cnt == buf.size:
            nb_ = np.empty(2 * buf.size, dtype=buf.dtype)
            nb_[: buf.size] = buf
            buf = nb_
        buf[cnt] = j
        cnt += 1
        j = grid.nxt[j]
    return (buf, cnt), False


@nb.njit(error_model="numpy", cache=True)
def gather(cx, cy, cz, reach0, buf, pos, grid, L, periodic):
    """Indices of placed spheres j with |c - x_j| <= reach0 + R_b on every axis, into ``buf``.

    Returns (buffer, count); the buffer grows when full.
    """
    st = (buf, 0)
    for b in range(grid.band_R.size):
        if grid.band_count[b] == 0:
            continue
        reach = reach0 + grid.band_R[b]
        st, _ = visit_window(grid, b, cx, cy, cz, reach, periodic, _gather_cell, grid, st)
    return st


# ------------------------------------------------------------------ the sorted layout
@nb.njit(cache=True)
def cell_sort(pos, rad, band_R, band_cs, band_n, band_off, n_cells):
    """The spheres by (size band, cell of the band's grid): a counting sort.

    Returns ``members`` (the spheres of global cell c are ``members[start[c]:start[c + 1]]``,
    in increasing order), ``start`` (``n_cells + 1`` entries) and the band of each sphere.
    """
    n = rad.size
    key = np.empty(n, dtype=np.int64)
    bnd = np.empty(n, dtype=np.int64)
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(n):
        b = band_of(rad[i], band_R)
        key[i] = cell_of(pos[i, 0], pos[i, 1], pos[i, 2], b, band_cs, band_n, band_off)
        bnd[i] = b
        start[key[i] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    members = np.empty(n, dtype=np.int64)
    for i in range(n):  # start[c] runs up to the start of cell c + 1 ...
        k = start[key[i]]
        members[k] = i
        start[key[i]] += 1
    for c in range(n_cells, 0, -1):  # ... so shift it back by one cell
        start[c] = start[c - 1]
    start[0] = 0
    return members, start, bnd


@nb.njit(error_model="numpy", cache=True)
def sorted_cells(grid, pos, rad):
    """The placed spheres of a :class:`LinkedGrid` in the sorted layout: (CellGrid, xyzr).

    Row p of ``xyzr`` holds (x, y, z, r) of sphere ``members[p]``, so a search reads the
    spheres of a cell as one contiguous block (a search that visits millions of cells runs
    several times faster than on the linked lists). Within a cell the spheres keep the order
    of the linked list.
    """
    nc = grid.head.size
    start = np.zeros(nc + 1, dtype=np.int64)
    for c in range(nc):
        j = grid.head[c]
        k = 0
        while j >= 0:
            k += 1
            j = grid.nxt[j]
        start[c + 1] = start[c] + k
    members = np.empty(start[nc], dtype=np.int64)
    xyzr = np.empty((start[nc], 4))
    for c in range(nc):
        j = grid.head[c]
        k = start[c]
        while j >= 0:
            members[k] = j
            xyzr[k, 0], xyzr[k, 1], xyzr[k, 2], xyzr[k, 3] = pos[j, 0], pos[j, 1], pos[j, 2], rad[j]
            k += 1
            j = grid.nxt[j]
    cells = CellGrid(grid.band_R, grid.band_cs, grid.band_n, grid.band_off, start, members)
    return cells, xyzr
