"""Compiled kernels of the paper's placement, random sequential addition largest first (numba).

No materials, no files: spheres, a box and the bundles of
:mod:`cempack.simulation.packing._locality` (the size-band grid of placed spheres
:class:`LinkedGrid`) and :mod:`cempack.simulation.packing._primitives` (the exclusion
:class:`Voxels`, random numbers).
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

from ._free_region_kernels import (
    _push,
    _remove,
    leaf_has_room,
    list_free_points,
)
from ._locality import clearance, delta, gather, insert, overlaps
from ._primitives import counter_u01, prefetch, rand01, randint
from ._voxel_kernels import (
    _batch_voxels,
    _inside_allowed,
    _pack,
    _unpack,
    list_blocks,
    update_voxels,
)

# status codes returned by the place_group kernels
OK = 0
JAM_NO_ROOM = 1  # the free-region list is empty: provably no room for radius r_lo
JAM_MAX_ATTEMPTS = 2  # one sphere used up max_attempts
SWITCH = 3  # a sphere used up its blind draws; continue with free-region sampling
PROBE = 4  # the blind draws of this call reached their budget: time to weigh a switch

#: Candidates ahead whose voxel the pretest asks the caches for (:func:`_pretest`).
PREFETCH_AHEAD = 16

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


@nb.njit(error_model="numpy", cache=True)
def place_fixed(pos, rad, m, grid, vox, r_next, L, periodic):
    """Register the first ``m`` spheres, whose positions are set (inclusions placed before
    the grains), in the grid, and lower the exclusion bounds around them for spheres of
    radius up to ``r_next``: placed as if drawn, only not drawn."""
    for j in range(m):
        insert(j, pos, rad, grid)
        if vox.nv > 0:
            update_voxels(pos[j, 0], pos[j, 1], pos[j, 2], rad[j], r_next, vox, L, periodic)


@nb.njit(error_model="numpy", cache=True, inline="always")
def _take(i, x, y, z, acc_idx, n_acc, pos, rad, grid, L, periodic):
    """Place sphere i at (x, y, z) if it overlaps none of the ``n_acc`` spheres accepted
    earlier in the batch (the frozen packing was tested already): set its position, put it in
    the grid and append it to ``acc_idx``. Returns whether it was placed."""
    if not _clear_of_batch(x, y, z, rad[i], acc_idx, n_acc, pos, rad, L, periodic):
        return False
    pos[i, 0] = x
    pos[i, 1] = y
    pos[i, 2] = z
    insert(i, pos, rad, grid)
    acc_idx[n_acc] = i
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


@nb.njit(error_model="numpy", cache=True, inline="always")
def _voxel_of(x, y, z, vs, nv):
    """The voxel that holds the point (x, y, z)."""
    vx = min(int(x / vs), nv - 1)
    vy = min(int(y / vs), nv - 1)
    vz = min(int(z / vs), nv - 1)
    return (vz * nv + vy) * nv + vx


@nb.njit(error_model="numpy", cache=True, parallel=True)
def _pretest(key, n0, nb_, r_reach, r_floor, pos, rad, grid, vox, box, cand, clear):
    """Blind candidates n0..n0 + nb_ - 1 of the counter stream ``key`` into ``cand``, and
    their clearances (:func:`clearance`) into ``clear``, in parallel; a candidate in a voxel
    excluded for ``r_floor`` gets -inf without a neighbour search. The voxel of the candidate
    :data:`PREFETCH_AHEAD` further on is asked of the caches first: its read then does not
    wait on memory (the placement of a 2e6-sphere paste spent 16 % of its samples there)."""
    L, periodic, h = box
    vox_t, nv, vs = vox.t, vox.nv, vox.vs
    for b in nb.prange(nb_):
        x, y, z = _counter_candidate(key, n0 + b, r_floor, L, periodic, h)
        cand[b, 0] = x
        cand[b, 1] = y
        cand[b, 2] = z
        if nv > 0:
            if b + PREFETCH_AHEAD < nb_:
                ax, ay, az = _counter_candidate(
                    key, n0 + b + PREFETCH_AHEAD, r_floor, L, periodic, h
                )
                prefetch(vox_t, _voxel_of(ax, ay, az, vs, nv))
            if vox_t[_voxel_of(x, y, z, vs, nv)] < r_floor:
                clear[b] = -np.inf  # inside an exclusion sphere for every radius it may serve
                continue
        clear[b] = clearance(x, y, z, r_reach, r_floor, pos, rad, grid, L, periodic)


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
            if fits and _take(i, x, y, z, acc_idx, n_acc, pos, rad, grid, L, periodic):
                acc_xyzr[n_acc, 0], acc_xyzr[n_acc, 1], acc_xyzr[n_acc, 2] = x, y, z
                acc_xyzr[n_acc, 3] = r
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
def place_group_tracked(pos, rad, group, box, grid, vox, depth, state, limits, stats, exact):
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
    start, stop, r_lo = group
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
            if fits and _take(i, x, y, z, acc_idx, n_acc, pos, rad, grid, L, periodic):
                update_voxels(x, y, z, r, r_lo, vox, L, periodic)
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
