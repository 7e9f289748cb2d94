"""Numba primitives shared by every packing kernel: random numbers, minimum-image
differences, size bands and the grid of placed spheres.

Kernel state travels in named bundles, so that a kernel call names a handful of things:

* :class:`LinkedGrid` - the placed spheres sorted into size bands, each band a uniform grid of
  cells with head/next linked lists (built by :func:`cempack.simulation.packing.core.linked_grid`).
  Band ``b`` holds radii in ``(R_b/2, R_b]`` with ``R_b = r_max / 2**b`` in cells at least
  ``2 R_b`` wide. A candidate of radius ``r <= R_b`` meets sphere ``j`` of band ``b`` only if
  their centres are closer than ``r + R_b``, so per band it visits at most 3 cells per axis:
  the cost per candidate is O(number of bands) = O(log(d_max/d_min)), not
  O((d_max/d_min)^3) as with one grid sized by the largest sphere
  (docs/placement.md, "Neighbour search").
* :class:`Voxels` - the exclusion bounds of the paper's placement
  (:mod:`cempack.simulation.packing._rsa_kernels`).

Random numbers: splitmix64, either on an explicit state (:func:`rand01`) or counter-based
(:func:`counter_u01`), so that a seed fixes every candidate stream.
"""

from __future__ import annotations

from collections import namedtuple

import numba as nb
import numpy as np

#: The placed spheres' size-band grids: band radii ``band_R``, cell sizes ``band_cs``, cells
#: per axis ``band_n``, offsets of each band's cells ``band_off``, spheres per band
#: ``band_count``, first sphere of each cell ``head`` and next sphere ``nxt`` (-1 ends a list).
LinkedGrid = namedtuple(
    "LinkedGrid", ["band_R", "band_cs", "band_n", "band_off", "band_count", "head", "nxt"]
)

#: Exclusion voxels: bound ``t`` per voxel (a sphere of radius r > t[v] centred anywhere in
#: voxel v overlaps a placed sphere), voxels per axis ``nv`` (0: none), voxel size ``vs``,
#: extent of the candidate set inside a voxel ``ext`` (``vs``, or ``vs - h`` on a lattice h)
#: and the largest radius ``r_cap`` the bounds are kept exact for (a larger sphere is still
#: rejected where ``t[v] < r``, but some voxels it cannot use keep a larger bound; default
#: inf), and the number of ``tasks`` the updates are shared among (the placement's threads;
#: default 1; any number gives the same bounds).
Voxels = namedtuple("Voxels", ["t", "nv", "vs", "ext", "r_cap", "tasks"], defaults=(np.inf, 1))


@nb.njit(error_model="numpy", cache=True, inline="always")
def _next_u64(state):
    state[0] += np.uint64(0x9E3779B97F4A7C15)
    z = state[0]
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@nb.njit(error_model="numpy", cache=True, inline="always")
def rand01(state):
    """Uniform double in [0, 1) from the splitmix64 state."""
    return float(_next_u64(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@nb.njit(error_model="numpy", cache=True, inline="always")
def randint(state, n):
    """Uniform integer in [0, n)."""
    k = int(rand01(state) * n)
    return k if k < n else n - 1


@nb.njit(error_model="numpy", cache=True, inline="always")
def counter_u01(key, t):
    """Counter-based uniform in [0, 1): the t-th output of splitmix64 keyed by ``key``.

    Candidate n uses outputs 3n, 3n + 1, 3n + 2, so any candidate can be drawn without the
    ones before it: the stream is the same whatever the number of threads.
    """
    z = key + np.uint64(t + 1) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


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
def _cell_of(j, pos, rad, grid):
    """Size band of sphere j and its cell in the :class:`LinkedGrid`."""
    b = band_of(rad[j], grid.band_R)
    cs = grid.band_cs[b]
    n = grid.band_n[b]
    ix = min(max(int(pos[j, 0] / cs), 0), n - 1)
    iy = min(max(int(pos[j, 1] / cs), 0), n - 1)
    iz = min(max(int(pos[j, 2] / cs), 0), n - 1)
    return b, grid.band_off[b] + (iz * n + iy) * n + ix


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


@nb.njit(error_model="numpy", cache=True)
def clearance(x, y, z, r_reach, r_floor, pos, rad, grid, L, periodic):
    """min_j (|x - x_j| - r_j) over placed spheres that could block a radius <= r_reach.

    A sphere of radius r fits at x iff the clearance is >= r. The search stops with -inf as
    soon as a sphere overlaps a sphere of radius ``r_floor`` there (then nothing the candidate
    may serve fits; for ``r_floor = r_reach = r`` this is the exact overlap test
    distance < r + r_j). Returns +inf when no sphere is within reach. Bands are searched
    finest first: candidates that fail mostly fail on a near neighbour of their own size.
    """
    band_R, head, nxt = grid.band_R, grid.head, grid.nxt
    best = np.inf
    for bb in range(band_R.size):
        b = band_R.size - 1 - bb
        if grid.band_count[b] == 0:
            continue
        reach = r_reach + band_R[b]
        cs = grid.band_cs[b]
        n = grid.band_n[b]
        off = grid.band_off[b]
        x0, x1, wx = cell_range(x, reach, cs, n, periodic)
        y0, y1, wy = cell_range(y, reach, cs, n, periodic)
        z0, z1, wz = cell_range(z, reach, cs, n, periodic)
        for cz in range(z0, z1 + 1):
            iz = cz % n if wz else cz
            for cy in range(y0, y1 + 1):
                iy = cy % n if wy else cy
                for cx in range(x0, x1 + 1):
                    ix = cx % n if wx else cx
                    j = head[off + (iz * n + iy) * n + ix]
                    while j >= 0:
                        dx = delta(x, pos[j, 0], L, periodic)
                        dy = delta(y, pos[j, 1], L, periodic)
                        dz = delta(z, pos[j, 2], L, periodic)
                        d2 = dx * dx + dy * dy + dz * dz
                        s = r_floor + rad[j]
                        if d2 < s * s:
                            return -np.inf  # overlaps even the smallest radius it may serve
                        s = r_reach + rad[j]
                        if d2 < s * s:
                            c = np.sqrt(d2) - rad[j]
                            if c < best:
                                best = c
                        j = nxt[j]
    return best


@nb.njit(error_model="numpy", cache=True)
def overlaps(x, y, z, r, pos, rad, grid, L, periodic):
    """True if a sphere (x, y, z, r) overlaps a placed one: distance < r + r_j."""
    return clearance(x, y, z, r, r, pos, rad, grid, L, periodic) < r


@nb.njit(error_model="numpy", cache=True)
def gather(cx, cy, cz, reach0, buf, pos, grid, L, periodic):
    """Indices of placed spheres j with |c - x_j| <= reach0 + R_b on every axis, into ``buf``.

    Returns (buffer, count); the buffer grows when full.
    """
    head, nxt = grid.head, grid.nxt
    cnt = 0
    for b in range(grid.band_R.size):
        if grid.band_count[b] == 0:
            continue
        reach = reach0 + grid.band_R[b]
        cs = grid.band_cs[b]
        n = grid.band_n[b]
        off = grid.band_off[b]
        x0, x1, wx = cell_range(cx, reach, cs, n, periodic)
        y0, y1, wy = cell_range(cy, reach, cs, n, periodic)
        z0, z1, wz = cell_range(cz, reach, cs, n, periodic)
        for kz in range(z0, z1 + 1):
            iz = kz % n if wz else kz
            for ky in range(y0, y1 + 1):
                iy = ky % n if wy else ky
                for kx in range(x0, x1 + 1):
                    ix = kx % n if wx else kx
                    j = head[off + (iz * n + iy) * n + ix]
                    while j >= 0:
                        if cnt == buf.size:
                            nb_ = np.empty(2 * buf.size, dtype=buf.dtype)
                            nb_[: buf.size] = buf
                            buf = nb_
                        buf[cnt] = j
                        cnt += 1
                        j = nxt[j]
    return buf, cnt


@nb.njit(error_model="numpy", cache=True)
def sorted_cells(grid, pos, rad):
    """The placed spheres of the :class:`LinkedGrid` copied in cell order: (start, xyzr).

    The spheres of global cell c (``band_off[b]`` + cell in band b) are rows
    ``start[c]:start[c + 1]`` of ``xyzr`` (x, y, z, r). Reading neighbours from this copy
    touches memory in order, where the linked lists jump about (a search that visits
    millions of cells runs several times faster).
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
    xyzr = np.empty((start[nc], 4))
    for c in range(nc):
        j = grid.head[c]
        k = start[c]
        while j >= 0:
            xyzr[k, 0], xyzr[k, 1], xyzr[k, 2], xyzr[k, 3] = pos[j, 0], pos[j, 1], pos[j, 2], rad[j]
            k += 1
            j = grid.nxt[j]
    return start, xyzr
