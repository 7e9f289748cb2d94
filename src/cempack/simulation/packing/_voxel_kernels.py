"""Compiled kernels of the exclusion voxels of the paper's placement (numba): the bounds
``t[v] = min_j (farthest_corner(v, j) - r_j)`` kept up to date as spheres land, and the
listings of the voxels not excluded (docs/placement.md; the bounds are described in
:mod:`cempack.simulation.packing._rsa_kernels`).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._locality import delta
from ._primitives import prefetch

#: Relative margin added to an exclusion bound before it is stored as float32 (2**-22: two
#: float32 ulps), so that rounding never makes it smaller than the true bound.
T_MARGIN = 2.0**-22


#: Voxel slabs from which :func:`update_voxels` spreads over threads (a coarse sphere covers
#: millions of fine voxels; a fine one a few dozen, not worth a parallel launch).
PARALLEL_SLABS = 16


@nb.njit(error_model="numpy", cache=True, inline="always")
def _pack(ix, iy, iz):
    return ix | (iy << 21) | (iz << 42)


@nb.njit(error_model="numpy", cache=True, inline="always")
def _unpack(code):
    m = (1 << 21) - 1
    return code & m, (code >> 21) & m, (code >> 42) & m


@nb.njit(error_model="numpy", cache=True)
def _inside_allowed(o, ext, r_lo, L, periodic):
    """Does the candidate box [o, o + ext] meet the allowed centre region [r_lo, L - r_lo]?"""
    if periodic:
        return o < L
    return o + ext >= r_lo and o <= L - r_lo


@nb.njit(error_model="numpy", cache=True)
def update_voxels(x, y, z, rj, r_now, vox, L, periodic):
    """Lower t[v] = min(t[v], farthest_corner(v) - r_j) where the voxel is excluded for r_now.

    ``vox.ext`` is the extent of the candidate set inside a voxel (``vs`` for continuous
    positions, ``vs - h`` for a lattice of spacing h). A sphere of radius r placed anywhere
    in voxel v overlaps j if r > t[v], whatever r; voxels farther than
    r_j + min(r_now, vox.r_cap) are left alone (no sphere to come is larger than r_now, and
    the bounds need only be exact up to r_cap: a coarse sphere's shell of thickness r_now
    holds millions of voxels that only the few spheres larger than r_cap could use).
    """
    R, span, lo_z, hi_z = _voxel_span(x, y, z, rj, r_now, vox, periodic)
    if hi_z - lo_z + 1 >= PARALLEL_SLABS:
        one = np.empty((1, 4))
        one[0, 0], one[0, 1], one[0, 2], one[0, 3] = x, y, z, rj
        _voxel_updates(one, one.shape[0], r_now, vox, L, periodic)
    else:
        for kz in range(lo_z, hi_z + 1):
            _voxel_slab(x, y, z, rj, R, span, kz, vox, L, periodic)


@nb.njit(error_model="numpy", cache=True)
def _voxel_span(x, y, z, rj, r_now, vox, periodic):
    """The reach R of :func:`update_voxels` and the voxels it spans: (R, (lo_x, hi_x, lo_y,
    hi_y), lo_z, hi_z), clipped to the box with walls, the whole axis where a periodic
    span would wrap onto itself."""
    nv, vs = vox.nv, vox.vs
    R = rj + min(r_now, vox.r_cap)
    lo_x = int(np.floor((x - R) / vs))
    hi_x = int(np.floor((x + R) / vs))
    lo_y = int(np.floor((y - R) / vs))
    hi_y = int(np.floor((y + R) / vs))
    lo_z = int(np.floor((z - R) / vs))
    hi_z = int(np.floor((z + R) / vs))
    if not periodic:
        lo_x, lo_y, lo_z = max(lo_x, 0), max(lo_y, 0), max(lo_z, 0)
        hi_x, hi_y, hi_z = min(hi_x, nv - 1), min(hi_y, nv - 1), min(hi_z, nv - 1)
    elif hi_x - lo_x + 1 > nv:
        lo_x, hi_x, lo_y, hi_y, lo_z, hi_z = 0, nv - 1, 0, nv - 1, 0, nv - 1
    return R, (lo_x, hi_x, lo_y, hi_y), lo_z, hi_z


@nb.njit(error_model="numpy", cache=True, parallel=True)
def _voxel_updates(xyzr, n, r_now, vox, L, periodic):
    """:func:`update_voxels` for the spheres ``xyzr[:n]`` (x, y, z, r), in parallel: task q
    of the ``vox.tasks`` writes only the voxel slabs ``iz`` with ``iz % tasks == q``, so no two
    tasks write one voxel, and each bound is a minimum, the same in any order. The result
    does not depend on the number of threads."""
    tasks = max(1, vox.tasks)
    for q in nb.prange(tasks):
        _voxel_task(xyzr, n, r_now, vox, L, periodic, np.int64(q), np.int64(tasks))


@nb.njit(error_model="numpy", cache=True)
def _voxel_task(xyzr, n, r_now, vox, L, periodic, q, tasks):
    """Task q of :func:`_voxel_updates` (a plain function: the parallel loop that calls it
    stays small, and numba compiles a parallel loop's body at length)."""
    nv = vox.nv
    for a in range(n):
        x, y, z, rj = xyzr[a, 0], xyzr[a, 1], xyzr[a, 2], xyzr[a, 3]
        R, span, lo_z, hi_z = _voxel_span(x, y, z, rj, r_now, vox, periodic)
        for kz in range(lo_z, hi_z + 1):
            if (kz % nv) % tasks == q:
                _voxel_slab(x, y, z, rj, R, span, kz, vox, L, periodic)


@nb.njit(error_model="numpy", cache=True)
def _voxel_slab(x, y, z, rj, R, span, kz, vox, L, periodic):
    lo_x, hi_x, lo_y, hi_y = span
    vox_t, nv, vs, ext = vox.t, vox.nv, vox.vs, vox.ext
    half = 0.5 * ext
    R2 = R * R
    iz = kz % nv
    dz = abs(delta(iz * vs + half, z, L, periodic)) + half
    if dz > R:
        return
    for ky in range(lo_y, hi_y + 1):
        iy = ky % nv
        if ky < hi_y:  # the next row's ends, so that its first reads do not wait on memory
            nxt = (iz * nv + (ky + 1) % nv) * nv
            prefetch(vox_t, nxt + lo_x % nv)
            prefetch(vox_t, nxt + hi_x % nv)
        dy = abs(delta(iy * vs + half, y, L, periodic)) + half
        dyz = dy * dy + dz * dz
        if dyz > R2:
            continue
        for kx in range(lo_x, hi_x + 1):
            ix = kx % nv
            dx = abs(delta(ix * vs + half, x, L, periodic)) + half
            d2 = dx * dx + dyz
            if d2 <= R2:
                t = np.sqrt(d2) - rj
                # kept as float32 rounded up (two float32 ulps of margin), so that the bound
                # is never below the true one: r > t[v] must prove the overlap
                t32 = np.float32(t + (abs(t) + R) * T_MARGIN)
                v = (iz * nv + iy) * nv + ix
                if t32 < vox_t[v]:
                    vox_t[v] = t32


@nb.njit(error_model="numpy", cache=True)
def _batch_voxels(xyzr, n, r_now, vox, L, periodic):
    """The voxel updates (:func:`update_voxels`) of the ``n`` spheres a batch placed, shared
    among ``vox.tasks`` by slabs (:func:`_voxel_updates`); the bounds are those of one-by-one
    updates."""
    if vox.nv > 0 and n > 0:
        _voxel_updates(xyzr, n, r_now, vox, L, periodic)


@nb.njit(error_model="numpy", cache=True)
def count_open(vox_t, nv, ext0, r_lo, L, periodic, vs, stride):
    """About how many voxels :func:`list_blocks` would list for ``r_lo``: those not excluded
    among every ``stride``-th voxel (a fixed pattern), times ``stride``."""
    n = 0
    for v in range(0, nv * nv * nv, stride):
        if vox_t[v] >= r_lo:
            ix = v % nv
            iy = (v // nv) % nv
            iz = v // (nv * nv)
            if (
                _inside_allowed(ix * vs, ext0, r_lo, L, periodic)
                and _inside_allowed(iy * vs, ext0, r_lo, L, periodic)
                and _inside_allowed(iz * vs, ext0, r_lo, L, periodic)
            ):
                n += 1
    return n * stride


@nb.njit(error_model="numpy", cache=True)
def list_blocks(vox_t, nv, vs, ext0, r_lo, L, periodic, nsub):
    """The entries free-region sampling starts from: the voxels (of size ``vs``) not excluded
    for ``r_lo`` (``t[v] >= r_lo``) and meeting the allowed centres, each cut into
    ``nsub**3`` blocks, as codes of the blocks' indices at that level below a voxel
    (``nsub = 1``: the voxels themselves, for continuous positions; on a lattice, blocks of
    at most 4**3 lattice points, :func:`list_free_points`). Returns (codes, count).
    """
    blocks = np.empty(1024, dtype=np.int64)
    n = 0
    for iz in range(nv):
        if not _inside_allowed(iz * vs, ext0, r_lo, L, periodic):
            continue
        for iy in range(nv):
            if not _inside_allowed(iy * vs, ext0, r_lo, L, periodic):
                continue
            base = (iz * nv + iy) * nv
            for ix in range(nv):
                if vox_t[base + ix] < r_lo or not _inside_allowed(ix * vs, ext0, r_lo, L, periodic):
                    continue
                if n + nsub**3 > blocks.size:
                    grown = np.empty(2 * blocks.size + nsub**3, dtype=np.int64)
                    grown[:n] = blocks[:n]
                    blocks = grown
                for c in range(nsub**3):
                    bx = ix * nsub + c % nsub
                    by = iy * nsub + (c // nsub) % nsub
                    bz = iz * nsub + c // (nsub * nsub)
                    blocks[n] = _pack(bx, by, bz)
                    n += 1
    return blocks, n
