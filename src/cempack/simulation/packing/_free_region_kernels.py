"""Compiled geometry of free-region sampling (numba): the entries of the free-region list and
the exact tests of whether a cell, a leaf or a block of lattice points can still hold a
centre (docs/placement.md, "Free-region sampling"; the sampling itself is
:mod:`cempack.simulation.packing._rsa_kernels`).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._locality import delta, gather, sorted_cells, window
from ._voxel_kernels import _pack, _unpack, list_blocks


@nb.njit(error_model="numpy", cache=True)
def _push(codes, fails, cnt, level, code):
    if cnt[level] == codes.shape[1]:
        new_c = np.empty((codes.shape[0], 2 * codes.shape[1]), dtype=np.int64)
        new_f = np.zeros((fails.shape[0], 2 * fails.shape[1]), dtype=np.int32)
        new_c[:, : codes.shape[1]] = codes
        new_f[:, : fails.shape[1]] = fails
        codes = new_c
        fails = new_f
    codes[level, cnt[level]] = code
    fails[level, cnt[level]] = 0
    cnt[level] += 1
    return codes, fails


@nb.njit(error_model="numpy", cache=True, inline="always")
def _remove(codes, fails, cnt, level, i):
    last = cnt[level] - 1
    codes[level, i] = codes[level, last]
    fails[level, i] = fails[level, last]
    cnt[level] = last


#: Relative tolerance of the exact cell test (:func:`cell_has_room`): a vertex counts as
#: covered only if it lies deeper than this (times the exclusion radius) inside a ball.
ROOM_TOL = 1e-9


@nb.njit(error_model="numpy", cache=True, inline="always")
def _line_ball_roots(p, d, c, R, out, n_out):
    """Points p + t d on the sphere |x - c| = R appended to ``out`` (0, 1 or 2 of them)."""
    ox, oy, oz = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    if a == 0.0:
        return n_out
    b = ox * d[0] + oy * d[1] + oz * d[2]
    q = ox * ox + oy * oy + oz * oz - R * R
    disc = b * b - a * q
    if disc < 0.0:
        return n_out
    s = np.sqrt(disc)
    for t in ((-b - s) / a, (-b + s) / a):
        out[n_out, 0] = p[0] + t * d[0]
        out[n_out, 1] = p[1] + t * d[1]
        out[n_out, 2] = p[2] + t * d[2]
        n_out += 1
    return n_out


@nb.njit(error_model="numpy", cache=True)
def cell_has_room(lo, hi, cen, R):
    """Exact test: does the box [lo, hi] hold a point outside every open ball (cen[j], R[j])?

    Returns 1 if it does (up to :data:`ROOM_TOL`), 0 if the box is proven covered by the
    union of the balls. If the box minus the balls is not empty, a generic linear function
    takes its minimum over it at a point where three of its boundary surfaces meet (at a point
    on fewer, the first-order conditions with curved ball surfaces cannot hold), so it is
    enough to test every such *vertex*: corners, edge-sphere, face-sphere-sphere and
    sphere-sphere-sphere intersections, each against the balls that do not define it
    (docs/placement.md, "Proof of saturation").
    """
    n = R.size
    pts = np.empty((2, 3))
    p = np.empty(3)
    d = np.empty(3)
    c0 = np.empty(3)
    # linear constraints: planes n.x = h (6 faces) and radical planes of ball pairs
    for cz in range(2):
        for cy in range(2):
            for cx in range(2):
                p[0] = hi[0] if cx else lo[0]
                p[1] = hi[1] if cy else lo[1]
                p[2] = hi[2] if cz else lo[2]
                if _vertex_free(p, lo, hi, cen, R, -1, -1, -1):
                    return 1
    # edges (two faces) with one ball
    for ax in range(3):
        a1, a2 = (ax + 1) % 3, (ax + 2) % 3
        for s1 in range(2):
            for s2 in range(2):
                p[ax] = 0.0
                p[a1] = hi[a1] if s1 else lo[a1]
                p[a2] = hi[a2] if s2 else lo[a2]
                d[ax], d[a1], d[a2] = 1.0, 0.0, 0.0
                for j in range(n):
                    m = _line_ball_roots(p, d, cen[j], R[j], pts, 0)
                    for q in range(m):
                        if _vertex_free(pts[q], lo, hi, cen, R, j, -1, -1):
                            return 1
    # a face with two balls: the face plane and the radical plane of the pair
    for ax in range(3):
        for side in range(2):
            hv = hi[ax] if side else lo[ax]
            for j in range(n):
                for k in range(j + 1, n):
                    # radical plane 2 (c_k - c_j).x = R_j^2 - R_k^2 + |c_k|^2 - |c_j|^2
                    nx = 2.0 * (cen[k, 0] - cen[j, 0])
                    ny = 2.0 * (cen[k, 1] - cen[j, 1])
                    nz = 2.0 * (cen[k, 2] - cen[j, 2])
                    rhs = (
                        R[j] * R[j]
                        - R[k] * R[k]
                        + (cen[k, 0] ** 2 + cen[k, 1] ** 2 + cen[k, 2] ** 2)
                        - (cen[j, 0] ** 2 + cen[j, 1] ** 2 + cen[j, 2] ** 2)
                    )
                    if not _two_planes(ax, hv, nx, ny, nz, rhs, p, d):
                        continue
                    m = _line_ball_roots(p, d, cen[j], R[j], pts, 0)
                    for q in range(m):
                        if _vertex_free(pts[q], lo, hi, cen, R, j, k, -1):
                            return 1
    # three balls: two radical planes and the first ball
    for j in range(n):
        c0[0], c0[1], c0[2] = cen[j, 0], cen[j, 1], cen[j, 2]
        for k in range(j + 1, n):
            ux = cen[k, 0] - c0[0]
            uy = cen[k, 1] - c0[1]
            uz = cen[k, 2] - c0[2]
            # in coordinates centred on ball j: 2 u.x = R_j^2 - R_k^2 + |u|^2
            hu = 0.5 * (R[j] * R[j] - R[k] * R[k] + ux * ux + uy * uy + uz * uz)
            for m_ in range(k + 1, n):
                vx = cen[m_, 0] - c0[0]
                vy = cen[m_, 1] - c0[1]
                vz = cen[m_, 2] - c0[2]
                hv = 0.5 * (R[j] * R[j] - R[m_] * R[m_] + vx * vx + vy * vy + vz * vz)
                # line of the planes u.x = hu, v.x = hv
                dx = uy * vz - uz * vy
                dy = uz * vx - ux * vz
                dz = ux * vy - uy * vx
                dd = dx * dx + dy * dy + dz * dz
                uu = ux * ux + uy * uy + uz * uz
                vv = vx * vx + vy * vy + vz * vz
                uv = ux * vx + uy * vy + uz * vz
                det = uu * vv - uv * uv
                if dd == 0.0 or det <= 0.0:
                    continue
                a = (hu * vv - hv * uv) / det
                b = (hv * uu - hu * uv) / det
                p[0] = c0[0] + a * ux + b * vx
                p[1] = c0[1] + a * uy + b * vy
                p[2] = c0[2] + a * uz + b * vz
                d[0], d[1], d[2] = dx, dy, dz
                mm = _line_ball_roots(p, d, c0, R[j], pts, 0)
                for q in range(mm):
                    if _vertex_free(pts[q], lo, hi, cen, R, j, k, m_):
                        return 1
    return 0


@nb.njit(error_model="numpy", cache=True, inline="always")
def _two_planes(ax, hv, nx, ny, nz, rhs, p, d):
    """Line of the planes x[ax] = hv and (nx, ny, nz).x = rhs into (p, d); False if parallel."""
    nvec = (nx, ny, nz)
    a1, a2 = (ax + 1) % 3, (ax + 2) % 3
    n1, n2 = nvec[a1], nvec[a2]
    w = n1 * n1 + n2 * n2
    if w == 0.0:
        return False
    # a point: x[ax] = hv, then the in-plane part along (n1, n2)
    t = (rhs - nvec[ax] * hv) / w
    p[ax] = hv
    p[a1] = t * n1
    p[a2] = t * n2
    d[ax] = 0.0
    d[a1] = -n2
    d[a2] = n1
    return True


@nb.njit(error_model="numpy", cache=True, inline="always")
def _vertex_free(v, lo, hi, cen, R, j0, j1, j2):
    """Is v in the box and outside every ball other than j0, j1, j2 (which define it)?"""
    for a in range(3):
        tol = ROOM_TOL * (1.0 + hi[a] - lo[a] + abs(lo[a]))
        if v[a] < lo[a] - tol or v[a] > hi[a] + tol:
            return False
    for j in range(R.size):
        if j == j0 or j == j1 or j == j2:
            continue
        dx = v[0] - cen[j, 0]
        dy = v[1] - cen[j, 1]
        dz = v[2] - cen[j, 2]
        lim = R[j] * (1.0 - ROOM_TOL)
        if dx * dx + dy * dy + dz * dz < lim * lim:
            return False
    return True


@nb.njit(error_model="numpy", cache=True)
def leaf_has_room(o, size, r_lo, buf, pos, rad, grid, L, periodic):
    """:func:`cell_has_room` for the cell [o, o + size] and a sphere of radius ``r_lo``: the
    placed spheres near it as balls of radius r_lo + r_j, in coordinates centred on the cell
    (minimum image), the cell clipped to the allowed centres [r_lo, L - r_lo] with walls.

    Returns (room, buffer); the buffer of neighbour indices grows when full.
    """
    half = 0.5 * size
    c = np.empty(3)
    lo = np.empty(3)
    hi = np.empty(3)
    for a in range(3):
        c[a] = o[a] + half
        lo[a] = -half
        hi[a] = half
        if not periodic:
            lo[a] = max(lo[a], r_lo - c[a])
            hi[a] = min(hi[a], L - r_lo - c[a])
            if lo[a] > hi[a]:
                return 0, buf
    buf, nbuf = gather(c[0], c[1], c[2], r_lo + half, buf, pos, grid, L, periodic)
    cen = np.empty((nbuf, 3))
    R = np.empty(nbuf)
    m = 0
    for t in range(nbuf):
        j = buf[t]
        dx = delta(pos[j, 0], c[0], L, periodic)
        dy = delta(pos[j, 1], c[1], L, periodic)
        dz = delta(pos[j, 2], c[2], L, periodic)
        Rj = r_lo + rad[j]
        # keep only balls that reach the cell
        ex = max(abs(dx) - half, 0.0)
        ey = max(abs(dy) - half, 0.0)
        ez = max(abs(dz) - half, 0.0)
        if ex * ex + ey * ey + ez * ez < Rj * Rj:
            cen[m, 0], cen[m, 1], cen[m, 2] = dx, dy, dz
            R[m] = Rj
            m += 1
    return cell_has_room(lo, hi, cen[:m], R[:m]), buf


@nb.njit(error_model="numpy", cache=True)
def block_free_mask(jx0, jy0, jz0, mb, hl, r_lo, cells, L, periodic, scratch):
    """The lattice points of a block a sphere of radius ``r_lo`` may be centred on, exactly.

    The block holds ``mb**3 <= 64`` lattice points ``(jx0 + a, jy0 + b, jz0 + c) * hl`` for
    ``a, b, c < mb``. Bit ``a + mb (b + mb c)`` of the returned mask is set iff that point is
    an allowed centre (``r_lo <= x <= L - r_lo`` on every axis with walls, ``x < L``
    periodic) and clears every placed sphere: ``|x - x_j|^2 >= (r_lo + r_j)^2`` with the same
    arithmetic as the overlap test (:func:`clearance`). ``cells = (grid, xyzr)``: the placed
    spheres in the sorted layout (:func:`sorted_cells`); ``scratch``: a (3, mb) array.
    """
    mask = np.uint64(0)
    one = np.uint64(1)
    for c in range(mb):
        z = (jz0 + c) * hl
        if not (z < L if periodic else (z >= r_lo and z <= L - r_lo)):
            continue
        for b in range(mb):
            y = (jy0 + b) * hl
            if not (y < L if periodic else (y >= r_lo and y <= L - r_lo)):
                continue
            for a in range(mb):
                x = (jx0 + a) * hl
                if x < L if periodic else (x >= r_lo and x <= L - r_lo):
                    mask |= one << np.uint64(a + mb * (b + mb * c))
    if mask == 0:
        return mask
    grid, xyzr = cells
    start = grid.start
    half = 0.5 * (mb - 1) * hl
    cx, cy, cz = jx0 * hl + half, jy0 * hl + half, jz0 * hl + half
    d2x, d2y, d2z = scratch[0], scratch[1], scratch[2]
    # the window walk written out, not visit_window: a visitor this large is not inlined,
    # and the call per cell made the placement a third slower (docs/architecture.md)
    for b_ in range(grid.band_R.size):
        reach = r_lo + half + grid.band_R[b_]
        n, off, (x0, x1, wx), (y0, y1, wy), (z0, z1, wz) = window(
            grid, b_, cx, cy, cz, reach, periodic
        )
        for kz in range(z0, z1 + 1):
            iz = kz % n if wz else kz
            for ky in range(y0, y1 + 1):
                iy = ky % n if wy else ky
                for kx in range(x0, x1 + 1):
                    ix = kx % n if wx else kx
                    cell = off + (iz * n + iy) * n + ix
                    for q in range(start[cell], start[cell + 1]):
                        px, py, pz = xyzr[q, 0], xyzr[q, 1], xyzr[q, 2]
                        s = r_lo + xyzr[q, 3]
                        s2 = s * s
                        # does the ball reach the block (with a margin of one spacing)?
                        ex = max(abs(delta(cx, px, L, periodic)) - half - hl, 0.0)
                        ey = max(abs(delta(cy, py, L, periodic)) - half - hl, 0.0)
                        ez = max(abs(delta(cz, pz, L, periodic)) - half - hl, 0.0)
                        if ex * ex + ey * ey + ez * ez >= s2:
                            continue
                        for a in range(mb):
                            dx = delta((jx0 + a) * hl, px, L, periodic)
                            dy = delta((jy0 + a) * hl, py, L, periodic)
                            dz = delta((jz0 + a) * hl, pz, L, periodic)
                            d2x[a], d2y[a], d2z[a] = dx * dx, dy * dy, dz * dz
                        for c in range(mb):
                            if d2z[c] >= s2:
                                continue
                            for b in range(mb):
                                dyz = d2y[b] + d2z[c]
                                if dyz >= s2:
                                    continue
                                for a in range(mb):
                                    # the sum in the order clearance() takes it
                                    if (d2x[a] + d2y[b]) + d2z[c] < s2:
                                        mask &= ~(one << np.uint64(a + mb * (b + mb * c)))
                        if mask == 0:
                            return mask
    return mask


#: Blocks whose free lattice points :func:`_block_masks` finds per parallel chunk.
MASK_CHUNK = 256


@nb.njit(error_model="numpy", cache=True, parallel=True)
def _block_masks(blocks, n, mb, hl, r_lo, grid, xyzr, L, periodic, out):
    """:func:`block_free_mask` of the blocks ``blocks[:n]`` (codes of their indices, the
    first lattice point of each at ``mb`` times that) into ``out``, in parallel (read-only
    on the placed spheres)."""
    for q in nb.prange((n + MASK_CHUNK - 1) // MASK_CHUNK):
        scratch = np.empty((3, mb))
        cells = (grid, xyzr)
        for b in range(q * MASK_CHUNK, min(n, (q + 1) * MASK_CHUNK)):
            jx, jy, jz = _unpack(blocks[b])
            out[b] = block_free_mask(
                jx * mb, jy * mb, jz * mb, mb, hl, r_lo, cells, L, periodic, scratch
            )


@nb.njit(error_model="numpy", cache=True)
def list_free_points(vox_t, nv, depth, ext0, r_lo, pos, rad, grid, L, periodic, hl):
    """Every lattice point a sphere of radius ``r_lo`` may be centred on, exactly.

    The blocks of :func:`list_blocks` are tested in parallel (:func:`block_free_mask`, on a
    copy of the placed spheres in cell order, :func:`sorted_cells`), and the free points
    are returned as lattice codes (``_pack(i, j, k)`` of the point ``(i, j, k) * hl``), with
    the number of blocks tested: (codes, n_blocks).
    """
    lm = max(0, depth - 2)  # level of the blocks below a voxel
    mb = 1 << (depth - lm)  # lattice points per axis of a block
    blocks, n = list_blocks(vox_t, nv, hl * (1 << depth), ext0, r_lo, L, periodic, 1 << lm)
    masks = np.empty(n, dtype=np.uint64)
    cgrid, xyzr = sorted_cells(grid, pos, rad)
    _block_masks(blocks, n, mb, hl, r_lo, cgrid, xyzr, L, periodic, masks)
    total = 0
    for b in range(n):
        m = masks[b]
        while m:
            m &= m - np.uint64(1)
            total += 1
    out = np.empty(total, dtype=np.int64)
    k = 0
    for b in range(n):
        m = masks[b]
        if m == 0:
            continue
        jx, jy, jz = _unpack(blocks[b])
        for bit in range(mb * mb * mb):
            if (m >> np.uint64(bit)) & np.uint64(1):
                out[k] = _pack(
                    jx * mb + bit % mb, jy * mb + (bit // mb) % mb, jz * mb + bit // (mb * mb)
                )
                k += 1
    return out, n
