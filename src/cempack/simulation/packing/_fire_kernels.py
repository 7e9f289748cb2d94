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
side that costs less (:func:`cempack.simulation.packing.fire._scan_plan`), and those within a band
from each sphere to the later ones. The list is stored both ways (CSR), so forces are gathered
per sphere in a fixed order: the result does not depend on the number of threads. The
spheres themselves are kept in Morton order (:func:`morton_order`), the cell grids reach
them through an index (:func:`cell_sort`).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ._locality import CellGrid, cell_sort, clearance, delta, insert, visit_window
from ._primitives import counter_u01


@nb.njit(cache=True, parallel=True)
def best_of_candidates(key, rad, rest, q0, q1, n_cand, L, periodic):
    """Uniform candidate centres for the spheres ``rest[q0:q1]`` (``auto``): ``n_cand`` per
    sphere, inside the walls for its radius; candidate k of the q-th sphere comes from
    outputs 3 (q n_cand + k) + (0, 1, 2) of a counter-based stream keyed by ``key``, so the
    draw does not depend on the number of threads or on how ``rest`` is cut into batches."""
    cand = np.empty((q1 - q0, n_cand, 3))
    for t in nb.prange(q1 - q0):
        q = q0 + t
        r = rad[rest[q]]
        lo = 0.0 if periodic else r
        span = L if periodic else L - 2 * r
        for k in range(n_cand):
            for c in range(3):
                cand[t, k, c] = lo + counter_u01(key, 3 * (q * n_cand + k) + c) * span
    return cand


@nb.njit(cache=True, parallel=True)
def _clearances(cand, q0, rest, pos, rad, L, periodic, grid, out):
    """Clearance (:func:`cempack.simulation.packing._locality.clearance`, reach r_i) of the
    candidates ``cand`` of spheres q0, q0 + 1, ... of ``rest`` from the spheres in the
    :class:`~cempack.simulation.packing._locality.LinkedGrid` ``grid``, in parallel."""
    n_cand = cand.shape[1]
    for t in nb.prange(cand.shape[0] * n_cand):
        q = t // n_cand
        k = t % n_cand
        x, y, z = cand[q, k, 0], cand[q, k, 1], cand[q, k, 2]
        out[t] = clearance(x, y, z, rad[rest[q0 + q]], 0.0, pos, rad, grid, L, periodic)


@nb.njit(cache=True)
def insert_best_of(pos, rad, placed, rest, key, n_cand, L, periodic, grid, batch):
    """Start positions for the spheres random placement left out (``auto``).

    Spheres ``rest`` (largest first) each go to the first of their ``n_cand`` candidates
    (:func:`best_of_candidates` with ``key``) where they fit, or else to the one with the largest
    clearance min_j(d_j - r_j) from the spheres already there (``placed``, then the earlier
    ones of ``rest``). They still overlap; the minimisation removes that, and starting from
    shallow overlaps it needs fewer steps than from uniformly random centres.

    ``batch`` spheres at a time have their candidates' clearances from the spheres in the
    grid computed in parallel; the earlier spheres of the same batch are then taken into
    account one by one, so the result is the same for any batch size and thread count.
    (Clearances as in the search: from the spheres within reach r_i, so a candidate farther
    than that from every sphere fits, and -inf for a candidate inside a sphere.)

    ``grid``: an empty :class:`~cempack.simulation.packing._locality.LinkedGrid` for the spheres.
    """
    for j in placed:
        insert(j, pos, rad, grid)
    cl = np.empty(batch * n_cand)
    for q0 in range(0, rest.size, batch):
        q1 = min(rest.size, q0 + batch)
        cand = best_of_candidates(key, rad, rest, q0, q1, n_cand, L, periodic)
        _clearances(cand, q0, rest, pos, rad, L, periodic, grid, cl)
        for q in range(q0, q1):
            i = rest[q]
            r = rad[i]
            best, pick = -np.inf, 0
            for k in range(n_cand):
                c = cl[(q - q0) * n_cand + k]
                x, y, z = cand[q - q0, k, 0], cand[q - q0, k, 1], cand[q - q0, k, 2]
                for p in range(q0, q):  # earlier spheres of the batch: not in the grid yet
                    j = rest[p]
                    dx = delta(x, pos[j, 0], L, periodic)
                    dy = delta(y, pos[j, 1], L, periodic)
                    dz = delta(z, pos[j, 2], L, periodic)
                    d2 = dx * dx + dy * dy + dz * dz
                    s = r + rad[j]
                    if d2 < rad[j] * rad[j]:  # centre inside j: -inf, as the search says
                        c = -np.inf
                    elif d2 < s * s:
                        c = min(c, np.sqrt(d2) - rad[j])
                if k == 0 or c > best:
                    best, pick = c, k
                if c >= r:  # fits: no overlap at all
                    break
            pos[i, 0] = cand[q - q0, pick, 0]
            pos[i, 1] = cand[q - q0, pick, 1]
            pos[i, 2] = cand[q - q0, pick, 2]
        for q in range(q0, q1):
            insert(rest[q], pos, rad, grid)


@nb.njit(cache=True, inline="always")
def _spread3(x):
    """The low 10 bits of x spread to every third bit (for a Morton code)."""
    x = x & 0x3FF
    x = (x | (x << 16)) & 0x30000FF
    x = (x | (x << 8)) & 0x300F00F
    x = (x | (x << 4)) & 0x30C30C3
    x = (x | (x << 2)) & 0x9249249
    return x


@nb.njit(cache=True)
def morton_order(pos, L):
    """An order of the spheres along a Morton (Z-order) curve through a grid of about one
    sphere per cell (2^k cells per axis, k <= 10), ties in index order: a counting sort.

    Spheres close in space end up close in memory, whatever their size, so the gathers of
    the neighbour loops (:func:`forces`, :func:`_scan`) hit the cache more often."""
    n = pos.shape[0]
    k = 1
    while k < 10 and (1 << (3 * k)) < n:
        k += 1
    m = 1 << k
    code = np.empty(n, dtype=np.int64)
    count = np.zeros((1 << (3 * k)) + 1, dtype=np.int64)
    for i in range(n):
        ix = min(max(int(pos[i, 0] / L * m), 0), m - 1)
        iy = min(max(int(pos[i, 1] / L * m), 0), m - 1)
        iz = min(max(int(pos[i, 2] / L * m), 0), m - 1)
        code[i] = _spread3(ix) | (_spread3(iy) << 1) | (_spread3(iz) << 2)
        count[code[i] + 1] += 1
    for c in range(count.size - 1):
        count[c + 1] += count[c]
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        order[count[code[i]]] = i
        count[code[i]] += 1
    return order


@nb.njit(cache=True)
def _scan(i, pos, rad, bnd, grid, scans, L, periodic, skin, out, at, end):
    """Pairs (i, j) closer than r_i + r_j + skin, j in a band that i's band scans
    (``scans[b_i, b]``; within its own band, j > i). Writes the j into ``out[at:end]`` as
    far as they fit; returns their number. ``grid``: a :class:`CellGrid`."""
    xi, ri, bi = (pos[i, 0], pos[i, 1], pos[i, 2]), rad[i], bnd[i]  # held, not re-read
    ctx = (
        i,
        xi,
        ri,
        bi,
        pos,
        rad,
        bnd,
        grid.members,
        grid.start,
        (L, periodic, skin),
        (out, at, end),
    )
    c = 0
    for b in range(grid.band_R.size):
        if scans[bi, b]:
            reach = ri + grid.band_R[b] + skin
            c, _ = visit_window(grid, b, xi[0], xi[1], xi[2], reach, periodic, _scan_cell, ctx, c)
    return c


@nb.njit(cache=True, inline="always")
def _scan_cell(cell, ctx, c):
    """Visitor of :func:`_scan`: the partners of sphere i in one cell."""
    i, xi, ri, bi, pos, rad, bnd, members, start, box, dest = ctx
    L, periodic, skin = box
    out, at, end = dest
    for p in range(start[cell], start[cell + 1]):
        j = members[p]
        if j > i or bnd[j] != bi:
            dx = delta(xi[0], pos[j, 0], L, periodic)
            dy = delta(xi[1], pos[j, 1], L, periodic)
            dz = delta(xi[2], pos[j, 2], L, periodic)
            lim = ri + rad[j] + skin
            if dx * dx + dy * dy + dz * dz < lim * lim:
                if at + c < end:
                    out[at + c] = j
                c += 1
    return c, False


@nb.njit(cache=True, parallel=True)
def verlet_pairs(pos, rad, bnd, grid, scans, L, periodic, skin, guess, chunks):
    """Verlet list in CSR form, both directions: neighbours of i are nbr[off[i]:off[i+1]].

    ``grid``: the size bands' cell grids, a :class:`CellGrid`
    (:func:`cempack.simulation.packing.fire._search_grid`, :func:`cell_sort`); ``bnd``: the
    band of each sphere.

    ``scans[a, b]``: spheres of band a search band b for partners; for a != b exactly one of
    ``scans[a, b]`` and ``scans[b, a]`` must be set, and every ``scans[a, a]`` (each pair is
    found once, from the side that is cheaper to search from:
    :func:`cempack.simulation.packing.fire._scan_plan`).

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
        cnt[i] = _scan(i, pos, rad, bnd, grid, scans, L, periodic, skin, buf, cap[i], cap[i + 1])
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
            _scan(i, pos, rad, bnd, grid, scans, L, periodic, skin, buf2, extra[k], extra[k + 1])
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


@nb.njit(cache=True, inline="always")
def _contact(i, j, pos, rad, L, periodic, near, flag):
    """Force on i from j, h / (r_i + r_j) and d / (r_i + r_j) if they overlap (else h = 0);
    ``flag[j] = 1`` if d < (r_i + r_j) + ``near`` (with ``near`` >= 0)."""
    dx = delta(pos[i, 0], pos[j, 0], L, periodic)
    dy = delta(pos[i, 1], pos[j, 1], L, periodic)
    dz = delta(pos[i, 2], pos[j, 2], L, periodic)
    s = rad[i] + rad[j]
    d2 = dx * dx + dy * dy + dz * dz
    if near >= 0.0:
        lim = (s + near) * (1.0 + 1e-9)
        if d2 < lim * lim:
            flag[j] = 1
    if d2 >= s * s:
        return 0.0, 0.0, 0.0, 0.0, np.inf
    d = np.sqrt(d2)
    h = s - d
    k = min(rad[i], rad[j]) ** 2
    if d < 1e-12 * s:  # coincident centres: opposite fixed directions
        sign = 1.0 if i < j else -1.0
        return sign * k * h * 0.6, sign * k * h * 0.48, sign * k * h * 0.64, h / s, d / s
    f = k * h / d
    return f * dx, f * dy, f * dz, h / s, d / s


@nb.njit(cache=True, inline="always")
def _gather(i, nbr, rows, skip_redone, redone, spheres, box, near, flag, acc):
    """Adds the contacts of i with ``nbr[q0:q1]`` (without the spheres with ``redone[j]``
    if ``skip_redone``) to ``acc`` = (fx, fy, fz, largest h / s, smallest d / s)."""
    q0, q1 = rows
    pos, rad = spheres
    L, periodic = box
    fx, fy, fz, worst, lo = acc
    for q in range(q0, q1):
        j = nbr[q]
        if skip_redone and redone[j] != 0:
            continue
        gx, gy, gz, h, ds = _contact(i, j, pos, rad, L, periodic, near, flag)
        if h > 0.0:
            fx += gx
            fy += gy
            fz += gz
            worst = max(worst, h)
            lo = min(lo, ds)
    return fx, fy, fz, worst, lo


@nb.njit(cache=True, parallel=True)
def forces(rows, spheres, lists, box, out, jump, flag):
    """Contact forces ``F`` on the spheres ``rows`` (``spheres = (pos, rad)``, the Verlet
    list ``lists = (off, nbr, extra)``, ``box = (L, periodic)``, ``out = (F, rel, smin)``);
    per sphere the largest relative overlap
    ``rel[i]`` (h / (r_i + r_j)) and the smallest ``d / (r_i + r_j)`` over its overlapping
    neighbours, ``smin[i]`` (infinite without overlaps). Walls are hard (:func:`md_step`),
    so they add nothing.

    ``extra = (redone, xoff, xnbr)``: after a partial update of the list (:func:`new_pairs`,
    :func:`pairs_both_ways`), the pairs of a sphere with ``redone[i]`` come from the extra
    rows ``xnbr[xoff[i]:xoff[i + 1]]`` only (an empty ``redone`` array: no partial update).

    ``jump`` (empty: not used): the spheres ``rows`` moved by at most ``jump[i]`` since the
    forces were last computed; then ``flag[j] = 1`` for each neighbour j with
    d_ij < r_i + r_j + jump_i, the only ones whose forces can have changed too (an unmoved j
    overlapped i before the move only if then d_ij < r_i + r_j, and the move changed d_ij
    by at most jump_i). The others keep their forces exactly."""
    off, nbr, extra = lists
    F, rel, smin = out
    redone, xoff, xnbr = extra
    partial = redone.size > 0
    marking = jump.size > 0
    for t in nb.prange(rows.size):
        i = rows[t]
        near = jump[i] if marking else -1.0
        acc = (0.0, 0.0, 0.0, 0.0, np.inf)  # force, largest h / s, smallest d / s
        if not (partial and redone[i] != 0):
            acc = _gather(
                i, nbr, (off[i], off[i + 1]), partial, redone, spheres, box, near, flag, acc
            )
        if partial:
            acc = _gather(
                i, xnbr, (xoff[i], xoff[i + 1]), False, redone, spheres, box, near, flag, acc
            )
        fx, fy, fz, worst, lo = acc
        F[i, 0] = fx
        F[i, 1] = fy
        F[i, 2] = fz
        rel[i] = worst
        smin[i] = lo


@nb.njit(cache=True)
def _scan_new(i, spheres, redone, new, R, grid, box, dest):
    """Partners of sphere i (``spheres = (ref, rad, s)``, ``box = (L, periodic)``, written
    into ``dest = (out, at, end)``; just moved past its skin: new reference position ``ref[i]``
    and skin ``s[i]``): every j with |ref_i - ref_j| < (r_i + s_i) + (r_j + s_j). Spheres
    never updated come from the cell grid of the last full build (still valid for them);
    those updated since (``R``, ``redone[j] = 1``) from a grid of their own
    (:func:`_grid_of`), the ones updated now (``new[j] = 1``) only for j > i. Writes into
    ``out[at:end]`` as far as they fit; returns their number."""
    ref = spheres[0]
    ri = spheres[1][i] + spheres[2][i]
    rgrid, r_reach = R
    c = 0
    ctx = (i, ri, grid, False, spheres, redone, new, box, dest)
    for b in range(grid.band_R.size):
        reach = ri + grid.band_R[b]  # band_R[b] bounds r_j + s_j of the band's spheres
        c, _ = visit_window(
            grid, b, ref[i, 0], ref[i, 1], ref[i, 2], reach, box[1], _new_cell, ctx, c
        )
    ctx = (i, ri, rgrid, True, spheres, redone, new, box, dest)
    reach = ri + r_reach
    c, _ = visit_window(rgrid, 0, ref[i, 0], ref[i, 1], ref[i, 2], reach, box[1], _new_cell, ctx, c)
    return c


@nb.njit(cache=True, inline="always")
def _new_cell(cell, ctx, c):
    """Visitor of :func:`_scan_new`: the partners of sphere i in one cell, of the last full
    build's grid (spheres not updated since) or of the updated ones' own grid (``updated``)."""
    i, ri, grid, updated, spheres, redone, new, box, dest = ctx
    ref, rad, s = spheres
    L, periodic = box
    out, at, end = dest
    for p in range(grid.start[cell], grid.start[cell + 1]):
        j = grid.members[p]
        if (j != i and (new[j] == 0 or j > i)) if updated else redone[j] == 0:
            c += _listed(i, j, ri, ref, rad, s, L, periodic, out, at + c, end)
    return c, False


@nb.njit(cache=True)
def _grid_of(R, ref, rad, s, L):
    """A :class:`CellGrid` of one band holding the spheres R by reference position, cells no
    smaller than the largest r_j + s_j among them: (grid, largest r_j + s_j)."""
    reach = 0.0
    for j in R:
        reach = max(reach, rad[j] + s[j])
    m = max(1, min(64, int(L / max(reach, 1e-300))))
    band = (np.full(1, reach), np.full(1, L / m), np.full(1, m), np.zeros(1, dtype=np.int64))
    perm, start, _ = cell_sort(ref[R], np.full(R.size, reach), *band, m**3)
    return CellGrid(band[0], band[1], band[2], band[3], start, R[perm]), reach


@nb.njit(cache=True, inline="always")
def _listed(i, j, ri, ref, rad, s, L, periodic, out, at, end):
    dx = delta(ref[i, 0], ref[j, 0], L, periodic)
    dy = delta(ref[i, 1], ref[j, 1], L, periodic)
    dz = delta(ref[i, 2], ref[j, 2], L, periodic)
    lim = ri + rad[j] + s[j]
    if dx * dx + dy * dy + dz * dz < lim * lim:
        if at < end:
            out[at] = j
        return 1
    return 0


@nb.njit(cache=True)
def new_pairs(moved_now, R, ref, rad, s, redone, new, grid, L, periodic):
    """Partial update of a Verlet list: the pairs (a, b) of the spheres ``moved_now`` that
    moved past their skin (they have a new reference position and skin) with every other
    sphere, each pair once (:func:`_scan_new`). The pairs of two other spheres stay valid:
    those of the last full build, and those found at earlier partial updates. ``grid``:
    the :class:`CellGrid` of the last full build; ``R``: the spheres updated since."""
    rgrid, r_reach = _grid_of(R, ref, rad, s, L)
    return _new_pairs(moved_now, rgrid, r_reach, ref, rad, s, redone, new, grid, L, periodic)


@nb.njit(cache=True, parallel=True)
def _new_pairs(moved_now, rgrid, r_reach, ref, rad, s, redone, new, grid, L, periodic):
    """:func:`new_pairs` once the updated spheres have a grid, ``rgrid`` (the bundles are
    put together inside the parallel loops: numba's parallel loops take no nested tuple
    from outside)."""
    m = moved_now.size
    box = (L, periodic)
    cnt = np.zeros(m, dtype=np.int64)
    none = np.empty(0, dtype=np.int32)
    for q in nb.prange(m):
        R = (rgrid, r_reach)
        cnt[q] = _scan_new(moved_now[q], (ref, rad, s), redone, new, R, grid, box, (none, 0, 0))
    at = np.zeros(m + 1, dtype=np.int64)
    for q in range(m):
        at[q + 1] = at[q] + cnt[q]
    b = np.empty(at[m], dtype=np.int32)
    a = np.empty(at[m], dtype=np.int32)
    for q in nb.prange(m):
        R = (rgrid, r_reach)
        _scan_new(moved_now[q], (ref, rad, s), redone, new, R, grid, box, (b, at[q], at[q + 1]))
        a[at[q] : at[q + 1]] = moved_now[q]
    return a, b


@nb.njit(cache=True)
def pairs_both_ways(a, b, n):
    """CSR (off, nbr) over n spheres of the pairs (a[p], b[p]) in both directions, rows in
    the order of the pairs."""
    off = np.zeros(n + 1, dtype=np.int64)
    for p in range(a.size):
        off[a[p] + 1] += 1
        off[b[p] + 1] += 1
    for i in range(n):
        off[i + 1] += off[i]
    at = off[:-1].copy()
    nbr = np.empty(off[n], dtype=np.int32)
    for p in range(a.size):
        nbr[at[a[p]]] = b[p]
        at[a[p]] += 1
        nbr[at[b[p]]] = a[p]
        at[b[p]] += 1
    return off, nbr


@nb.njit(cache=True, parallel=True)
def in_motion(v, F, out):
    """``out[i]`` = sphere i has a velocity or a force (the only ones a FIRE step moves)."""
    for i in nb.prange(v.shape[0]):
        out[i] = (
            v[i, 0] != 0.0
            or v[i, 1] != 0.0
            or v[i, 2] != 0.0
            or F[i, 0] != 0.0
            or F[i, 1] != 0.0
            or F[i, 2] != 0.0
        )


#: Fixed pieces of the sums of :func:`power` (any thread count gives the same sums).
POWER_CHUNKS = 64


@nb.njit(cache=True, parallel=True)
def power(rows, F, v, mass):
    """FIRE's power P = F.v and the norms |v| and |a| (a = F / m), summed over ``rows``
    (the other spheres have no velocity and no force, so the sums are those over all).

    Each of :data:`POWER_CHUNKS` contiguous pieces of ``rows`` is summed in order, in
    parallel, then the pieces in order: a summation order fixed by ``rows`` alone keeps the
    trajectory, and so the packing, the same for any number of threads."""
    bounds = np.linspace(0, rows.size, POWER_CHUNKS + 1).astype(np.int64)
    part = np.zeros((POWER_CHUNKS, 3))
    for b in nb.prange(POWER_CHUNKS):
        p = 0.0
        vv = 0.0
        aa = 0.0
        for t in range(bounds[b], bounds[b + 1]):
            i = rows[t]
            m = mass[i]
            for c in range(3):
                p += F[i, c] * v[i, c]
                vv += v[i, c] * v[i, c]
                a = F[i, c] / m
                aa += a * a
        part[b, 0] = p
        part[b, 1] = vv
        part[b, 2] = aa
    p = 0.0
    vv = 0.0
    aa = 0.0
    for b in range(POWER_CHUNKS):
        p += part[b, 0]
        vv += part[b, 1]
        aa += part[b, 2]
    return p, np.sqrt(vv), np.sqrt(aa)


@nb.njit(cache=True, parallel=True)
def md_step(rows, state, fire, ref, box, out):
    """Semi-implicit Euler step with FIRE's velocity mixing (``state = (pos, v, F, mass,
    rad)``, ``fire = (dt, alpha, vnorm, anorm)``, ``box = (L, periodic)``, ``out = (disp,
    moved, jump)``) for the spheres ``rows`` (those
    with a velocity or a force; the step leaves the others where they are); ``disp[i]``
    receives the squared displacement since the Verlet list was built (positions ``ref``),
    ``moved[i] = 1`` if the centre changed, and then ``jump[i]`` grows by the length of the
    move (it holds the move of :func:`retreat` if there was one since the forces).
    Periodic: centres wrap. Walls: hard, a centre is put back at r_i from a face it crossed
    and its velocity towards the face is removed."""
    pos, v, F, mass, rad = state
    dt, alpha, vnorm, anorm = fire
    L, periodic = box
    disp, moved, jump = out
    mix = alpha * vnorm / anorm if anorm > 0 else 0.0
    for t in nb.prange(rows.size):
        i = rows[t]
        m = mass[i]
        was = 0
        d2 = 0.0
        step2 = 0.0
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
            if x != pos[i, c]:
                was = 1
                dd = delta(x, pos[i, c], L, periodic)
                step2 += dd * dd
            pos[i, c] = x
            dd = delta(x, ref[i, c], L, periodic)
            d2 += dd * dd
        disp[i] = d2
        if was:
            jump[i] = (jump[i] if moved[i] else 0.0) + np.sqrt(step2)
            moved[i] = 1


@nb.njit(cache=True, parallel=True)
def retreat(rows, pos, v, rad, dt, L, periodic, moved, jump):
    """FIRE's reaction to uphill motion (P <= 0): every sphere of ``rows`` goes back half a
    step (x -= dt v / 2, wrapped or kept inside the walls) and stops; ``jump[i]``: the
    length of that move."""
    for t in nb.prange(rows.size):
        i = rows[t]
        step2 = 0.0
        for c in range(3):
            vc = v[i, c]
            if vc != 0.0:
                x = pos[i, c] - 0.5 * dt * vc
                if periodic:
                    x -= L * np.floor(x / L)
                    if x >= L:
                        x = 0.0
                else:
                    x = min(max(x, rad[i]), L - rad[i])
                if x != pos[i, c]:
                    moved[i] = 1
                    dd = delta(x, pos[i, c], L, periodic)
                    step2 += dd * dd
                pos[i, c] = x
                v[i, c] = 0.0
        jump[i] = np.sqrt(step2)
