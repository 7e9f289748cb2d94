"""Compiled kernels of the paper's placement, random sequential addition largest first (numba).

No materials, no files: spheres, a box and the bundles of
:mod:`cempack.simulation.packing._primitives`
(the size-band grid of placed spheres :class:`LinkedGrid`, the exclusion :class:`Voxels`).
The specification they implement, and why they give the paper's distribution of packings, is
docs/placement.md.

*Exclusion voxels* (where a centre can still go). A voxel of side ``vs`` cannot hold the
centre of a sphere of radius ``r`` if it lies inside the exclusion sphere of radius
``r + r_j`` around some placed sphere ``j``; the test is exact with the voxel's farthest
corner. ``t[v] = min_j (farthest_corner(v, j) - r_j)`` is kept up to date as spheres land, so
the voxel is excluded for every radius ``r > t[v]`` (strictly: at ``r = t[v]`` the farthest
corner touches the exclusion sphere and may hold a centre; ``t`` is stored as float32 rounded
up, so it is never below the true bound). Because radii only decrease, a voxel only
needs updating where ``farthest_corner - r_j <= r`` for the radius being placed now.

*Free-region sampling* (maximal Poisson-disk style). When blind draws fail repeatedly,
candidates are drawn only from where a sphere of the group's smallest radius ``r_lo`` may
still go. On a lattice the free lattice points themselves are listed, each block of at most
64 points of the voxels not excluded tested exactly (:func:`list_free_points`), and points
found covered later are dropped. For continuous positions the voxels not excluded are listed:
a level is chosen with probability proportional to the volume it holds, an entry uniformly
in it, a point uniformly in the entry; entries that keep failing are split in 8 and children
excluded by a single sphere are dropped. This is still exact: a uniform draw over a superset
of the free region followed by the exact overlap test is uniform over the free region. When
no entry is left, no sphere of radius ``>= r_lo`` fits anywhere (jammed).

The box travels as ``box = (L, periodic, h)``: edge (um), periodic or walls, lattice spacing
of the centres (0: continuous).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._primitives import (
    cell_range,
    clearance,
    counter_u01,
    delta,
    gather,
    insert,
    overlaps,
    rand01,
    randint,
    sorted_cells,
)

# status codes returned by the place_group kernels
OK = 0
JAM_NO_ROOM = 1  # the free-region list is empty: provably no room for radius r_lo
JAM_MAX_ATTEMPTS = 2  # one sphere used up max_attempts
SWITCH = 3  # a sphere used up its blind draws; continue with free-region sampling
PROBE = 4  # the blind draws of this call reached their budget: time to weigh a switch

# stats slots
ST_ATTEMPTS = 0
ST_TRACKED_ATTEMPTS = 1
ST_TRACKED_ENTRIES = 2  # voxels listed when entering free-region sampling (summed)
ST_SPLITS = 3
ST_UNRESOLVED_VOLUME = 4  # volume of leaf cells dropped without proof of exclusion (um3)
ST_TRACKED_STARTS = 5
ST_EXACT_TESTS = 6  # exact coverage tests of free-region entries (cell_has_room)
ST_RATE = 7  # in and out of place_group_blind: acceptance rate of the last batches (0: new)
ST_STREAK = 8  # in and out of place_group_blind: failed draws of the current sphere
N_STATS = 9

#: Levels of free-region splitting below a voxel for continuous positions (at most; the
#: entry codes hold 21 bits per axis).
MAX_DEPTH_CONTINUOUS = 18
#: From this level on, an entry that keeps failing is tested exactly (:func:`cell_has_room`)
#: before it is split or dropped: covered entries go, the others are split.
EXACT_FROM = 2
#: A leaf with room at a vertex is tested again every ``split_after`` failed draws; after
#: this many tests without a fitting draw it is dropped and counted as unresolved.
LEAF_RETESTS = 256


#: Relative margin added to an exclusion bound before it is stored as float32 (2**-22: two
#: float32 ulps), so that rounding never makes it smaller than the true bound.
T_MARGIN = 2.0**-22

#: Voxel slabs from which :func:`update_voxels` spreads over threads (a coarse sphere covers
#: millions of fine voxels; a fine one a few dozen, not worth a parallel launch).
PARALLEL_SLABS = 16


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
def _draw_blind(state, r, L, periodic, h):
    if h > 0.0:
        if periodic:
            m = int(np.floor(L / h + 1e-9))
            return (randint(state, m) * h, randint(state, m) * h, randint(state, m) * h)
        k0 = int(np.ceil(r / h - 1e-9))
        k1 = int(np.floor((L - r) / h + 1e-9))
        m = k1 - k0 + 1
        return (
            (k0 + randint(state, m)) * h,
            (k0 + randint(state, m)) * h,
            (k0 + randint(state, m)) * h,
        )
    if periodic:
        return rand01(state) * L, rand01(state) * L, rand01(state) * L
    w = L - 2.0 * r
    return r + rand01(state) * w, r + rand01(state) * w, r + rand01(state) * w


@nb.njit(error_model="numpy", cache=True, inline="always")
def _pack(ix, iy, iz):
    return ix | (iy << 21) | (iz << 42)


@nb.njit(error_model="numpy", cache=True, inline="always")
def _unpack(code):
    m = (1 << 21) - 1
    return code & m, (code >> 21) & m, (code >> 42) & m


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


@nb.njit(error_model="numpy", cache=True)
def _inside_allowed(o, ext, r_lo, L, periodic):
    """Does the candidate box [o, o + ext] meet the allowed centre region [r_lo, L - r_lo]?"""
    if periodic:
        return o < L
    return o + ext >= r_lo and o <= L - r_lo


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
def place_group(pos, rad, start, stop, box, grid, state, max_attempts, stats):
    """Place spheres start..stop-1 one by one by plain redraws (the paper's loop).

    Used when no voxel grid fits the box (free-region sampling impossible): each sphere gets
    uniform candidates until one fits or ``max_attempts`` are spent. Returns (placed, status).
    """
    L, periodic, h = box
    placed = 0
    for i in range(start, stop):
        r = rad[i]
        found = False
        for _ in range(max_attempts):
            stats[ST_ATTEMPTS] += 1
            x, y, z = _draw_blind(state, r, L, periodic, h)
            if not overlaps(x, y, z, r, pos, rad, grid, L, periodic):
                found = True
                break
        if not found:
            return placed, JAM_MAX_ATTEMPTS
        pos[i, 0] = x
        pos[i, 1] = y
        pos[i, 2] = z
        insert(i, pos, rad, grid)
        placed += 1
    return placed, OK


@nb.njit(error_model="numpy", cache=True, inline="always")
def _clear_of_batch(x, y, z, r, acc_idx, n_acc, pos, rad, L, periodic):
    """True if (x, y, z, r) overlaps none of the spheres accepted earlier in the batch."""
    for q in range(n_acc):
        j = acc_idx[q]
        dx = delta(x, pos[j, 0], L, periodic)
        dy = delta(y, pos[j, 1], L, periodic)
        dz = delta(z, pos[j, 2], L, periodic)
        s = r + rad[j]
        if dx * dx + dy * dy + dz * dz < s * s:
            return False
    return True


@nb.njit(error_model="numpy", cache=True, inline="always")
def _counter_candidate(key, n, r, L, periodic, h):
    u0 = counter_u01(key, 3 * n)
    u1 = counter_u01(key, 3 * n + 1)
    u2 = counter_u01(key, 3 * n + 2)
    if h > 0.0:
        if periodic:
            k0, m = 0, int(np.floor(L / h + 1e-9))
        else:
            k0 = int(np.ceil(r / h - 1e-9))
            m = int(np.floor((L - r) / h + 1e-9)) - k0 + 1
        return (
            (k0 + min(int(u0 * m), m - 1)) * h,
            (k0 + min(int(u1 * m), m - 1)) * h,
            (k0 + min(int(u2 * m), m - 1)) * h,
        )
    if periodic:
        return u0 * L, u1 * L, u2 * L
    w = L - 2.0 * r
    return r + u0 * w, r + u1 * w, r + u2 * w


@nb.njit(error_model="numpy", cache=True, parallel=True)
def _pretest(key, n0, nb_, r_reach, r_floor, pos, rad, grid, vox, box, cand, clear):
    """Blind candidates n0..n0 + nb_ - 1 of the counter stream ``key`` into ``cand``, and
    their clearances (:func:`clearance`) into ``clear``, in parallel; a candidate in a voxel
    excluded for ``r_floor`` gets -inf without a neighbour search."""
    L, periodic, h = box
    vox_t, nv, vs = vox.t, vox.nv, vox.vs
    for b in nb.prange(nb_):
        x, y, z = _counter_candidate(key, n0 + b, r_floor, L, periodic, h)
        cand[b, 0] = x
        cand[b, 1] = y
        cand[b, 2] = z
        if nv > 0:
            vx = min(int(x / vs), nv - 1)
            vy = min(int(y / vs), nv - 1)
            vz = min(int(z / vs), nv - 1)
            if vox_t[(vz * nv + vy) * nv + vx] < r_floor:
                clear[b] = -np.inf  # inside an exclusion sphere for every radius it may serve
                continue
        clear[b] = clearance(x, y, z, r_reach, r_floor, pos, rad, grid, L, periodic)


@nb.njit(error_model="numpy", cache=True)
def _batch_voxels(xyzr, n, r_now, vox, L, periodic):
    """The voxel updates (:func:`update_voxels`) of the ``n`` spheres a batch placed, shared
    among ``vox.tasks`` by slabs (:func:`_voxel_updates`); the bounds are those of one-by-one
    updates."""
    if vox.nv > 0 and n > 0:
        _voxel_updates(xyzr, n, r_now, vox, L, periodic)


@nb.njit(error_model="numpy", cache=True)
def place_group_blind(pos, rad, start, stop, r_lo, box, grid, vox, key, counter, limits, stats):
    """Blind (uniform) draws for spheres start..stop-1, candidates tested in parallel.

    A batch of candidates from the counter stream is tested against the placed spheres in
    parallel (read-only); then, in draw order, each candidate is given to the current sphere
    if it clears the placed spheres by that sphere's radius and overlaps none accepted
    earlier in the batch. This is exactly the sequential redraw loop, so the result does not
    depend on the number of threads. Returns (placed, status, index of the next sphere);
    status SWITCH means that sphere had ``switch_fails`` failed draws, PROBE that the call
    made ``probe`` draws (at the end of a batch). ``stats[ST_RATE]`` and
    ``stats[ST_STREAK]`` carry the acceptance rate and the current sphere's failed draws
    from one call to the next, so that a call resumed where one returned continues it
    exactly (0 and 0 for a new group).

    ``limits = (max_attempts, switch_fails, batch_max, probe)``: candidates one sphere may
    use in all, failed draws of one sphere before SWITCH, candidates tested at a time, draws
    of this call before PROBE; ``counter[0]`` is the next candidate of the stream ``key``.
    """
    L, periodic, h = box
    max_attempts, switch_fails, batch_max, probe = limits
    cand = np.empty((batch_max, 3))
    clear = np.empty(batch_max)
    acc_idx = np.empty(batch_max, dtype=np.int64)
    acc_xyzr = np.empty((batch_max, 4))  # their voxel updates wait for the batch's end
    i = start
    attempts_i = int(stats[ST_STREAK])
    rate = stats[ST_RATE] if stats[ST_RATE] > 0.0 else 1.0
    placed = 0
    drawn = 0
    while i < stop:
        if drawn >= probe:
            stats[ST_RATE], stats[ST_STREAK] = rate, attempts_i
            return placed, PROBE, i
        want = 32.0 / max(rate, 1e-6)
        nb_ = int(min(batch_max, max(16.0, want)))
        nb_ = min(nb_, switch_fails - attempts_i, max_attempts - attempts_i)
        if nb_ <= 0:
            nb_ = 1
        r_reach = rad[i]
        r_floor = rad[min(i + nb_ - 1, stop - 1)]
        n0 = counter[0]
        # candidates are drawn for the smallest radius they may serve (the largest region);
        # those outside a larger sphere's region are rejected below, which keeps the draw
        # uniform over each sphere's own region
        _pretest(key, n0, nb_, r_reach, r_floor, pos, rad, grid, vox, box, cand, clear)
        n_acc = 0
        used = 0
        status = OK
        for b in range(nb_):
            used += 1
            attempts_i += 1
            stats[ST_ATTEMPTS] += 1
            r = rad[i]
            x, y, z = cand[b, 0], cand[b, 1], cand[b, 2]
            fits = clear[b] >= r
            if fits and not periodic:
                fits = x >= r and y >= r and z >= r and x <= L - r and y <= L - r and z <= L - r
            if fits:
                fits = _clear_of_batch(x, y, z, r, acc_idx, n_acc, pos, rad, L, periodic)
            if fits:
                pos[i, 0] = x
                pos[i, 1] = y
                pos[i, 2] = z
                insert(i, pos, rad, grid)
                acc_xyzr[n_acc, 0], acc_xyzr[n_acc, 1], acc_xyzr[n_acc, 2] = x, y, z
                acc_xyzr[n_acc, 3] = r
                acc_idx[n_acc] = i
                n_acc += 1
                placed += 1
                i += 1
                attempts_i = 0
                if i == stop:
                    break
            elif attempts_i >= max_attempts:
                status = JAM_MAX_ATTEMPTS
                break
            elif attempts_i >= switch_fails:
                status = SWITCH
                break
        # the voxel bounds of the spheres this batch placed, before the next pretest reads
        # them (nothing in the batch reads them after its pretest); one call site, so that
        # numba compiles it once
        _batch_voxels(acc_xyzr, n_acc, r_lo, vox, L, periodic)
        if status != OK:
            counter[0] = n0 + used
            stats[ST_RATE], stats[ST_STREAK] = rate, attempts_i
            return placed, status, i
        counter[0] = n0 + used
        drawn += used
        rate = 0.5 * rate + 0.5 * (n_acc / used)
    stats[ST_RATE], stats[ST_STREAK] = rate, 0
    return placed, OK, i


@nb.njit(error_model="numpy", cache=True, parallel=True)
def _pretest_points(cand, nb_, r_reach, r_floor, pos, rad, grid, L, periodic, clear):
    """Clearances (:func:`clearance`) of the points ``cand[:nb_]`` into ``clear``, in
    parallel."""
    for b in nb.prange(nb_):
        x, y, z = cand[b, 0], cand[b, 1], cand[b, 2]
        clear[b] = clearance(x, y, z, r_reach, r_floor, pos, rad, grid, L, periodic)


@nb.njit(error_model="numpy", cache=True)
def block_free_mask(jx0, jy0, jz0, mb, hl, r_lo, cells, grid, L, periodic, scratch):
    """The lattice points of a block a sphere of radius ``r_lo`` may be centred on, exactly.

    The block holds ``mb**3 <= 64`` lattice points ``(jx0 + a, jy0 + b, jz0 + c) * hl`` for
    ``a, b, c < mb``. Bit ``a + mb (b + mb c)`` of the returned mask is set iff that point is
    an allowed centre (``r_lo <= x <= L - r_lo`` on every axis with walls, ``x < L``
    periodic) and clears every placed sphere: ``|x - x_j|^2 >= (r_lo + r_j)^2`` with the same
    arithmetic as the overlap test (:func:`clearance`). ``cells = (start, xyzr)``: the placed
    spheres in cell order (:func:`sorted_cells` of ``grid``); ``scratch``: a (3, mb) array.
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
    start, xyzr = cells
    half = 0.5 * (mb - 1) * hl
    cx, cy, cz = jx0 * hl + half, jy0 * hl + half, jz0 * hl + half
    d2x, d2y, d2z = scratch[0], scratch[1], scratch[2]
    for b_ in range(grid.band_R.size):
        reach = r_lo + half + grid.band_R[b_]
        cs = grid.band_cs[b_]
        n = grid.band_n[b_]
        off = grid.band_off[b_]
        x0, x1, wx = cell_range(cx, reach, cs, n, periodic)
        y0, y1, wy = cell_range(cy, reach, cs, n, periodic)
        z0, z1, wz = cell_range(cz, reach, cs, n, periodic)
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


#: Blocks whose free lattice points :func:`_block_masks` finds per parallel chunk.
MASK_CHUNK = 256


@nb.njit(error_model="numpy", cache=True, parallel=True)
def _block_masks(blocks, n, mb, hl, r_lo, cells, grid, L, periodic, out):
    """:func:`block_free_mask` of the blocks ``blocks[:n]`` (codes of their indices, the
    first lattice point of each at ``mb`` times that) into ``out``, in parallel (read-only
    on the placed spheres)."""
    for q in nb.prange((n + MASK_CHUNK - 1) // MASK_CHUNK):
        scratch = np.empty((3, mb))
        for b in range(q * MASK_CHUNK, min(n, (q + 1) * MASK_CHUNK)):
            jx, jy, jz = _unpack(blocks[b])
            out[b] = block_free_mask(
                jx * mb, jy * mb, jz * mb, mb, hl, r_lo, cells, grid, L, periodic, scratch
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
    _block_masks(blocks, n, mb, hl, r_lo, sorted_cells(grid, pos, rad), grid, L, periodic, masks)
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


@nb.njit(error_model="numpy", cache=True)
def place_group_tracked(
    pos, rad, start, stop, r_lo, box, grid, vox, depth, state, limits, stats, exact
):
    """Free-region sampling for spheres start..stop-1, candidates tested in parallel.

    The free lattice points for ``r_lo`` (on a lattice, :func:`list_free_points`) or the
    voxels not excluded for it (continuous) are listed; each batch draws candidates from the
    lists as they stand (level by volume, entry uniformly, point uniformly), tests them in
    parallel against the placed spheres, hands them out in draw order (each also checked
    against those accepted earlier in the batch), and only then updates the lists (entries
    found excluded are dropped, entries that keep failing are split). Every candidate is
    uniform over a superset of the free region at the time it is used, so the placement stays
    exact; the draws are sequential, so the result does not depend on the number of threads.

    ``depth``: levels of splitting below a voxel; ``limits = (max_attempts, split_after,
    batch_max)``: candidates one sphere may use, failed draws in an entry before it is split,
    candidates tested at a time; ``state``: the splitmix64 state of the draws; ``exact``:
    None on a lattice, True for continuous positions. numba drops the branches on
    ``exact is None`` when it compiles, so a lattice run does not compile the exact cell test
    and the splitting of continuous positions, nor a continuous run the test of lattice
    points.
    """
    L, periodic, h = box
    max_attempts, split_after, batch_max = limits
    vox_t, nv, vs = vox.t, vox.nv, vox.vs
    n_levels = depth + 1
    cnt = np.zeros(n_levels, dtype=np.int64)
    size = np.empty(n_levels)
    ext = np.empty(n_levels)
    weight = np.empty(n_levels)
    for lv in range(n_levels):
        size[lv] = vs / (2.0**lv)
        ext[lv] = size[lv] - h if h > 0.0 else size[lv]
        if h > 0.0:
            m = round(size[lv] / h)
            weight[lv] = float(m * m * m)
        else:
            weight[lv] = size[lv] ** 3
    stats[ST_TRACKED_STARTS] += 1
    if exact is None:
        # on a lattice: the free lattice points themselves, found exactly, as leaves
        entries, n_listed = list_free_points(
            vox_t, nv, depth, ext[0], r_lo, pos, rad, grid, L, periodic, size[depth]
        )
        top = depth
    else:  # the voxels not excluded, at level 0
        entries, n_listed = list_blocks(vox_t, nv, vs, ext[0], r_lo, L, periodic, 1)
        entries = entries[:n_listed]
        top = 0
    codes = np.empty((n_levels, max(16, entries.size)), dtype=np.int64)
    fails = np.zeros((n_levels, max(16, entries.size)), dtype=np.int32)
    codes[top, : entries.size] = entries
    cnt[top] = entries.size
    stats[ST_TRACKED_ENTRIES] += n_listed
    cand = np.empty((batch_max, 3))
    clear = np.empty(batch_max)
    c_lv = np.empty(batch_max, dtype=np.int64)
    c_k = np.empty(batch_max, dtype=np.int64)
    acc_idx = np.empty(batch_max, dtype=np.int64)
    act_lv = np.empty(2 * batch_max, dtype=np.int64)
    act_k = np.empty(2 * batch_max, dtype=np.int64)
    act_code = np.empty(2 * batch_max, dtype=np.int64)
    act_split = np.empty(2 * batch_max, dtype=np.bool_)
    buf = np.empty(256, dtype=np.int64)
    o3 = np.empty(3)
    i = start
    attempts_i = 0
    rate = 0.05
    placed = 0
    while i < stop:
        total = 0.0
        for lv in range(n_levels):
            total += cnt[lv] * weight[lv]
        if total <= 0.0:
            return placed, JAM_NO_ROOM
        nb_ = int(min(batch_max, max(16.0, 32.0 / max(rate, 1e-6))))
        nb_ = min(nb_, max_attempts - attempts_i)
        if nb_ <= 0:
            nb_ = 1
        n_act = 0
        # 1. draw (sequential, from the lists as they stand)
        nd = 0
        tries = 0
        while nd < nb_ and tries < 8 * nb_:
            tries += 1
            u = rand01(state) * total
            lv = 0
            while lv < n_levels - 1 and u >= cnt[lv] * weight[lv]:
                u -= cnt[lv] * weight[lv]
                lv += 1
            if cnt[lv] == 0:
                continue
            k = randint(state, cnt[lv])
            if fails[lv, k] < 0:
                continue  # already marked for removal in this batch
            ix, iy, iz = _unpack(codes[lv, k])
            if (lv == 0 or h > 0.0) and vox_t[
                ((iz >> lv) * nv + (iy >> lv)) * nv + (ix >> lv)
            ] < r_lo:
                fails[lv, k] = -1  # its voxel is excluded since it was listed
                act_lv[n_act], act_k[n_act], act_code[n_act] = lv, k, codes[lv, k]
                act_split[n_act] = False
                n_act += 1
                if n_act >= act_lv.size - 1:
                    break
                continue
            s = size[lv]
            if h > 0.0:
                m = int(round(s / h))
                cand[nd, 0] = ix * s + randint(state, m) * h
                cand[nd, 1] = iy * s + randint(state, m) * h
                cand[nd, 2] = iz * s + randint(state, m) * h
            else:
                cand[nd, 0] = ix * s + rand01(state) * s
                cand[nd, 1] = iy * s + rand01(state) * s
                cand[nd, 2] = iz * s + rand01(state) * s
            c_lv[nd] = lv
            c_k[nd] = k
            nd += 1
        # 2. test against the placed spheres in parallel
        r_floor = rad[min(i + nd - 1, stop - 1)] if nd > 0 else rad[i]
        if h > 0.0:
            r_floor = r_lo  # then clear = -inf says exactly: covered for r_lo
        _pretest_points(cand, nd, rad[i], r_floor, pos, rad, grid, L, periodic, clear)
        # 3. hand out in draw order
        n_acc = 0
        used = 0
        status = OK
        for b in range(nd):
            if i >= stop:
                break
            used += 1
            attempts_i += 1
            stats[ST_ATTEMPTS] += 1
            stats[ST_TRACKED_ATTEMPTS] += 1
            r = rad[i]
            x, y, z = cand[b, 0], cand[b, 1], cand[b, 2]
            if periodic:
                inside = x < L and y < L and z < L
            else:
                inside = x >= r and y >= r and z >= r and x <= L - r and y <= L - r and z <= L - r
            fits = inside and clear[b] >= r
            if fits:
                fits = _clear_of_batch(x, y, z, r, acc_idx, n_acc, pos, rad, L, periodic)
            if fits:
                pos[i, 0] = x
                pos[i, 1] = y
                pos[i, 2] = z
                insert(i, pos, rad, grid)
                update_voxels(x, y, z, r, r_lo, vox, L, periodic)
                acc_idx[n_acc] = i
                n_acc += 1
                placed += 1
                i += 1
                attempts_i = 0
                continue
            lv, k = c_lv[b], c_k[b]
            if fails[lv, k] < 0:
                continue
            fails[lv, k] += 1
            leaf = lv == n_levels - 1
            drop = False
            split = False
            if leaf and h > 0.0:
                # one lattice point: drop it once it is excluded for r_lo (exact)
                drop = clear[b] == -np.inf
            elif exact is not None and lv >= EXACT_FROM and fails[lv, k] % split_after == 0:
                # exact test: drop the entry only if the placed spheres cover it
                jx, jy, jz = _unpack(codes[lv, k])
                o3[0], o3[1], o3[2] = jx * size[lv], jy * size[lv], jz * size[lv]
                room, buf = leaf_has_room(o3, size[lv], r_lo, buf, pos, rad, grid, L, periodic)
                stats[ST_EXACT_TESTS] += 1
                if room == 0:
                    drop = True
                elif not leaf:
                    split = True
                elif fails[lv, k] >= split_after * LEAF_RETESTS:
                    # room at a vertex, yet no draw fits: too thin to resolve, said so
                    drop = True
                    stats[ST_UNRESOLVED_VOLUME] += size[lv] ** 3
            elif not leaf and fails[lv, k] >= split_after:
                split = True
            if (drop or split) and n_act < act_lv.size:
                fails[lv, k] = -1
                act_lv[n_act], act_k[n_act], act_code[n_act] = lv, k, codes[lv, k]
                act_split[n_act] = split
                n_act += 1
            if attempts_i >= max_attempts:
                status = JAM_MAX_ATTEMPTS
                break
        rate = 0.5 * rate + 0.5 * (n_acc / max(used, 1))
        # 4. update the lists: removals in descending index order, then the children
        order = np.argsort(-act_k[:n_act], kind="mergesort")
        for q in order:
            lv, k = act_lv[q], act_k[q]
            _remove(codes, fails, cnt, lv, k)
        if exact is not None:  # children of split entries (continuous positions)
            for q in range(n_act):
                if not act_split[q]:
                    continue
                lv = act_lv[q]
                ix, iy, iz = _unpack(act_code[q])
                stats[ST_SPLITS] += 1
                s = size[lv]
                cs = 0.5 * s
                ce = cs - h if h > 0.0 else cs
                hc = 0.5 * ce
                # the placed spheres near the eight children
                cx = ix * s + 0.5 * cs + hc
                cy = iy * s + 0.5 * cs + hc
                cz = iz * s + 0.5 * cs + hc
                buf, nbuf = gather(cx, cy, cz, r_lo, buf, pos, grid, L, periodic)
                for c in range(8):
                    jx = 2 * ix + (c & 1)
                    jy = 2 * iy + ((c >> 1) & 1)
                    jz = 2 * iz + ((c >> 2) & 1)
                    px, py, pz = jx * cs, jy * cs, jz * cs
                    if not (
                        _inside_allowed(px, ce, r_lo, L, periodic)
                        and _inside_allowed(py, ce, r_lo, L, periodic)
                        and _inside_allowed(pz, ce, r_lo, L, periodic)
                    ):
                        continue
                    qx, qy, qz = px + hc, py + hc, pz + hc
                    excluded = False
                    for t in range(nbuf):
                        j = buf[t]
                        dx = abs(delta(qx, pos[j, 0], L, periodic)) + hc
                        dy = abs(delta(qy, pos[j, 1], L, periodic)) + hc
                        dz = abs(delta(qz, pos[j, 2], L, periodic)) + hc
                        sr = r_lo + rad[j]
                        if dx * dx + dy * dy + dz * dz <= sr * sr:
                            excluded = True
                            break
                    if not excluded:
                        codes, fails = _push(codes, fails, cnt, lv + 1, _pack(jx, jy, jz))
        if status != OK:
            return placed, status
    return placed, OK
