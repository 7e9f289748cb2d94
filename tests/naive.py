"""Slow, obvious reference versions of cempack's fast kernels.

Each function here is written literally from its formula or from the paper's description,
with plain Python loops and no cleverness, so that the fast kernels can be compared with it on
small random inputs.
"""

from __future__ import annotations

import itertools
import math
import random

from scipy.optimize import brentq


# ---------------------------------------------------------------------- CPM (docs/cpm.md)
def naive_gamma_i(d, y, beta):
    """gamma_i for every class, classes sorted coarse to fine as in docs/cpm.md (j < i coarser)."""
    n = len(d)
    order = sorted(range(n), key=lambda k: -d[k])
    ds = [d[k] for k in order]
    ys = [y[k] for k in order]
    bs = [beta[k] for k in order]
    g_sorted = []
    for i in range(n):
        s_coarse = 0.0
        for j in range(i):
            b_ij = 1.0 - (1.0 - ds[i] / ds[j]) ** 1.5
            s_coarse += (1.0 - bs[i] + b_ij * bs[i] * (1.0 - 1.0 / bs[j])) * ys[j]
        s_fine = 0.0
        for j in range(i + 1, n):
            a_ij = math.sqrt(1.0 - (1.0 - ds[j] / ds[i]) ** 1.02)
            s_fine += (1.0 - a_ij * bs[i] / bs[j]) * ys[j]
        g_sorted.append(bs[i] / (1.0 - s_coarse - s_fine))
    out = [0.0] * n
    for pos, k in enumerate(order):
        out[k] = g_sorted[pos]
    return out


def naive_gamma(d, y, beta):
    """Virtual packing density: min of gamma_i over the classes present."""
    g = naive_gamma_i(d, y, beta)
    return min(gi for gi, yi in zip(g, y, strict=True) if yi > 0)


def naive_phi(d, y, beta, K):
    """Actual packing density: root of K = sum (y_i/beta_i)/(1/Phi - 1/gamma_i), by brentq."""
    g = naive_gamma_i(d, y, beta)
    terms = [(yi / bi, gi) for yi, bi, gi in zip(y, beta, g, strict=True) if yi > 0]
    gamma = min(gi for _, gi in terms)

    def f(phi):
        return sum(c / (1.0 / phi - 1.0 / gi) for c, gi in terms) - K

    return brentq(f, 1e-12, gamma * (1 - 1e-15), xtol=1e-15, rtol=1e-14, maxiter=500)


# ---------------------------------------------------------------------- simplex grid
def naive_simplex_grid(n, step, lower=None, upper=None):
    """Every tuple of n multiples of step summing to 1, within bounds, by brute force."""
    units = round(1 / step)
    lower = lower or [0.0] * n
    upper = upper or [1.0] * n
    out = []
    for combo in itertools.product(range(units + 1), repeat=n):
        if sum(combo) != units:
            continue
        f = [c / units for c in combo]
        if all(lo - 1e-9 <= v <= hi + 1e-9 for v, lo, hi in zip(f, lower, upper, strict=True)):
            out.append(f)
    return out


# ---------------------------------------------------------------------- placement (paper §7)
def naive_pack(
    radii, box_edge, seed=0, boundary="walls", max_attempts=100_000, resolution=None, inclusions=()
):
    """The paper's placement, written literally in plain Python.

    Spheres one by one, biggest first; a random centre inside the container at least the
    radius from every wall (or anywhere, periodic), on a lattice of spacing ``resolution``
    if given (a uniformly random lattice point that far from the walls); a box around the
    candidate holding every
    placed sphere it could touch (the paper gives the box "an edge length of the sum of the
    radii of the currently placed particle and that of the largest placed particle"; a sphere
    can touch it from up to that distance, so that sum is used here as the half-edge); an
    exact overlap check against the spheres in the box; redraw until it fits.

    ``inclusions``: fixed spheres (x, y, z, r), taken as placed before the first draw.

    Returns a list of (x, y, z, r) in placement order (without the inclusions); stops at the
    first sphere that does not fit within ``max_attempts``.
    """
    rng = random.Random(seed)
    L = box_edge
    periodic = boundary == "periodic"
    order = sorted(range(len(radii)), key=lambda i: -radii[i])
    placed = [tuple(float(v) for v in c) for c in inclusions]
    m = len(placed)
    r_big = max([c[3] for c in placed], default=0.0)
    for i in order:
        r = radii[i]
        for _ in range(max_attempts):
            if resolution is not None:
                h = resolution
                lo = 0 if periodic else math.ceil(r / h - 1e-9)
                hi = round(L / h) - 1 if periodic else math.floor((L - r) / h + 1e-9)
                c = [rng.randint(lo, hi) * h for _ in range(3)]
            elif periodic:
                c = [rng.uniform(0, L) for _ in range(3)]
            else:
                c = [rng.uniform(r, L - r) for _ in range(3)]
            half = r + r_big
            fits = True
            for px, py, pz, pr in placed:
                d = [c[0] - px, c[1] - py, c[2] - pz]
                if periodic:
                    d = [v - L * round(v / L) for v in d]
                if max(abs(v) for v in d) > half:
                    continue  # outside the search box
                if math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2) < r + pr:
                    fits = False
                    break
            if fits:
                placed.append((c[0], c[1], c[2], r))
                r_big = max(r_big, r)
                break
        else:
            return placed[m:]
    return placed[m:]


def naive_nearest_neighbour_distances(points, box_edge=None):
    """Distance from each point to its nearest other point, by brute force."""
    out = []
    for i, p in enumerate(points):
        best = math.inf
        for j, q in enumerate(points):
            if i == j:
                continue
            d = [p[k] - q[k] for k in range(3)]
            if box_edge is not None:
                d = [v - box_edge * round(v / box_edge) for v in d]
            best = min(best, math.sqrt(sum(v * v for v in d)))
        out.append(best)
    return out


def naive_overlapping_pairs(positions, radii, box_edge=None):
    """Pairs (i, j) with centre distance < r_i + r_j, by brute force."""
    bad = []
    n = len(radii)
    for i in range(n):
        for j in range(i + 1, n):
            d = [positions[i][k] - positions[j][k] for k in range(3)]
            if box_edge is not None:
                d = [v - box_edge * round(v / box_edge) for v in d]
            if math.sqrt(sum(v * v for v in d)) < radii[i] + radii[j] - 1e-9:
                bad.append((i, j))
    return bad


# ---------------------------------------------------------------------- spacing
def naive_knn_distances(points, k, box_edge=None):
    """For each point, the sorted distances to its k nearest other points (brute force)."""
    out = []
    for i, p in enumerate(points):
        ds = []
        for j, q in enumerate(points):
            if i == j:
                continue
            d = [p[c] - q[c] for c in range(3)]
            if box_edge is not None:
                d = [v - box_edge * round(v / box_edge) for v in d]
            ds.append(math.sqrt(sum(v * v for v in d)))
        out.append(sorted(ds)[:k])
    return out


def naive_knn_stats(points, radii, k, box_edge, surface, edges):
    """Twin of ``spacing._knn_kernels.knn_stats`` by brute force: per point the mean,
    variance and k-th (by centre) of its k values (centre distances, or the surface gaps of
    the k nearest by centre), the guard-zone test, and histograms counted bin by bin."""
    nbins = len(edges) - 1
    mean, var, kth, keep = [], [], [], []
    hist, hist_g = [0] * nbins, [0] * nbins
    for i, p in enumerate(points):
        near = sorted((math.dist(p, q), j) for j, q in enumerate(points) if j != i)[:k]
        vals = [d - radii[i] - radii[j] if surface else d for d, j in near]
        mu = sum(vals) / k
        mean.append(mu)
        var.append(sum((v - mu) ** 2 for v in vals) / k)
        kth.append(vals[-1])
        wall = min(min(p), min(box_edge - c for c in p))
        kept = wall >= near[-1][0]
        keep.append(kept)
        for v in vals:
            for b in range(nbins):
                last = b == nbins - 1
                if edges[b] <= v < edges[b + 1] or (last and v == edges[b + 1]):
                    hist[b] += 1
                    if kept:
                        hist_g[b] += 1
                    break
    return mean, var, kth, keep, hist, hist_g


def naive_pairs_within(positions, radii, skin, box_edge=None):
    """All pairs (i, j), i < j, with centre distance < r_i + r_j + skin (minimum image if
    ``box_edge``): the twin of the dense packing's Verlet list."""
    out = set()
    n = len(radii)
    for i in range(n):
        for j in range(i + 1, n):
            d_vec = [positions[i][c] - positions[j][c] for c in range(3)]
            if box_edge is not None:
                d_vec = [x - box_edge * round(x / box_edge) for x in d_vec]
            if math.sqrt(sum(x * x for x in d_vec)) < radii[i] + radii[j] + skin:
                out.add((i, j))
    return out


def naive_overlap_forces(positions, radii, box_edge, periodic):
    """Forces of the dense packing's energy, pair by pair: for an overlap h = r_i + r_j - d,
    k = min(r_i, r_j)^2 pushes i away from j with k h (walls are hard constraints, no force).
    Also the largest relative overlap and the smallest d / (r_i + r_j) per sphere, over
    overlapping contacts only (inf without)."""
    n = len(radii)
    F = [[0.0, 0.0, 0.0] for _ in range(n)]
    rel = [0.0] * n
    smin = [math.inf] * n
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            d_vec = [positions[i][c] - positions[j][c] for c in range(3)]
            if periodic:
                d_vec = [x - box_edge * round(x / box_edge) for x in d_vec]
            d = math.sqrt(sum(x * x for x in d_vec))
            s = radii[i] + radii[j]
            if d < s:
                h = s - d
                k = min(radii[i], radii[j]) ** 2
                for c in range(3):
                    F[i][c] += k * h * d_vec[c] / d
                rel[i] = max(rel[i], h / s)
                smin[i] = min(smin[i], d / s)
    return F, rel, smin


def naive_free_lattice_points(positions, radii, r, h, box_edge, periodic):
    """Every lattice point (i h, j h, k h) a sphere of radius r may be centred on, literally:
    inside the box (at least r from every wall, or i h < L periodic) and at least r + r_j
    from every sphere j (minimum image when periodic). A set of (i, j, k)."""
    L = box_edge
    m = round(L / h) + 1
    free = set()
    for ijk in itertools.product(range(m), repeat=3):
        c = [v * h for v in ijk]
        if periodic:
            if max(c) >= L:
                continue
        elif min(c) < r or max(c) > L - r:
            continue
        for p, rj in zip(positions, radii, strict=True):
            d = [a - b for a, b in zip(c, p, strict=True)]
            if periodic:
                d = [v - L * round(v / L) for v in d]
            if d[0] ** 2 + d[1] ** 2 + d[2] ** 2 < (r + rj) ** 2:
                break
        else:
            free.add(ijk)
    return free


def naive_voxel_bounds(positions, radii, r_now, nv, vs, ext, box_edge, periodic):
    """Exclusion bound of every voxel, literally: voxel (ix, iy, iz) holds the candidate
    points of the box [i vs, i vs + ext] per axis; t = min over spheres j of (distance from
    the centre of j to the farthest point of the box) - r_j, over the spheres whose farthest
    point is within r_j + r_now (inf if none). Index (iz * nv + iy) * nv + ix."""
    t = [math.inf] * nv**3
    for ix, iy, iz in itertools.product(range(nv), repeat=3):
        for p, r in zip(positions, radii, strict=True):
            far2 = 0.0
            for i, x in zip((ix, iy, iz), p, strict=True):
                lo, hi = i * vs - x, i * vs + ext - x
                if periodic:  # the nearest image of the box's centre, as the kernel takes
                    shift = box_edge * round((i * vs + ext / 2 - x) / box_edge)
                    lo, hi = lo - shift, hi - shift
                far2 += max(lo * lo, hi * hi)
            far = math.sqrt(far2)
            if far <= r + r_now:
                k = (iz * nv + iy) * nv + ix
                t[k] = min(t[k], far - r)
    return t


def naive_best_of(positions, radii, placed, rest, cand, box_edge, periodic):
    """Start positions of the left-out spheres, one by one: the clearance of a candidate x
    is min_j(|x - x_j| - r_j) over the spheres already there (``placed``, then the earlier
    ones of ``rest``) with |x - x_j| < r_i + r_j (-inf if x lies inside one, inf if none);
    sphere i takes its first candidate with clearance >= r_i, or else the first with the
    largest clearance."""
    pos = {j: list(positions[j]) for j in placed}
    for q, i in enumerate(rest):
        r = radii[i]
        best, pick = -math.inf, 0
        for k, x in enumerate(cand[q]):
            c = math.inf
            for j, p in pos.items():
                d_vec = [a - b for a, b in zip(x, p, strict=True)]
                if periodic:
                    d_vec = [v - box_edge * round(v / box_edge) for v in d_vec]
                d = math.sqrt(sum(v * v for v in d_vec))
                if d < radii[j]:
                    c = -math.inf
                elif d < r + radii[j]:
                    c = min(c, d - radii[j])
            if k == 0 or c > best:
                best, pick = c, k
            if c >= r:
                break
        pos[i] = list(cand[q][pick])
    return [pos[i] for i in rest]


def naive_morton_order(positions, box_edge):
    """Spheres sorted by the Morton code of their cell, then by index: 2^k cells per axis
    with the smallest k >= 1 (at most 10) that gives at least one cell per sphere; the code
    interleaves the bits of the cell's (x, y, z) indices, x lowest."""
    n = len(positions)
    k = 1
    while k < 10 and 8**k < n:
        k += 1
    m = 2**k

    def code(p):
        cell = [min(max(int(x / box_edge * m), 0), m - 1) for x in p]
        return sum(((cell[a] >> b) & 1) << (3 * b + a) for b in range(k) for a in range(3))

    return sorted(range(n), key=lambda i: (code(positions[i]), i))


# ---------------------------------------------------------------------- saturation proof
def naive_cell_has_room(lo, hi, centres, radii):
    """Does the box [lo, hi] hold a point outside every open ball (centres[j], radii[j])?

    Enumerates, with numpy and itertools, every point where three of the boundary surfaces
    (the six faces, the spheres) meet and tests it against the other balls; docs/placement.md
    ("Proof of saturation") explains why these points suffice.
    """
    import numpy as np

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.asarray(centres, float).reshape(-1, 3)
    R = np.asarray(radii, float)
    faces = [("plane", a, v) for a in range(3) for v in (lo[a], hi[a])]
    balls = [("ball", j) for j in range(len(R))]

    def free(v, used):
        if np.any(v < lo - 1e-9 * (1 + hi - lo)) or np.any(v > hi + 1e-9 * (1 + hi - lo)):
            return False
        for j in range(len(R)):
            if j not in used and np.linalg.norm(v - c[j]) < R[j] * (1 - 1e-9):
                return False
        return True

    for trio in itertools.combinations(faces + balls, 3):
        used = {t[1] for t in trio if t[0] == "ball"}
        ball_list = [t[1] for t in trio if t[0] == "ball"]
        rows, rhs = [], []
        for t in trio:
            if t[0] == "plane":
                e = np.zeros(3)
                e[t[1]] = 1.0
                rows.append(e)
                rhs.append(t[2])
        if not ball_list:  # three faces: a corner (or none, if two are parallel)
            A = np.array(rows)
            if abs(np.linalg.det(A)) < 0.5:
                continue
            if free(np.linalg.solve(A, rhs), used):
                return True
            continue
        j0 = ball_list[0]
        for k in ball_list[1:]:  # |x - c_k|^2 = R_k^2 minus |x - c_j0|^2 = R_j0^2
            rows.append(2 * (c[k] - c[j0]))
            rhs.append(R[j0] ** 2 - R[k] ** 2 + c[k] @ c[k] - c[j0] @ c[j0])
        A, b = np.array(rows), np.array(rhs)
        d = np.cross(A[0], A[1])
        if np.linalg.norm(d) < 1e-14 * (1 + np.linalg.norm(A[0]) * np.linalg.norm(A[1])):
            continue
        p = np.linalg.lstsq(A, b, rcond=None)[0]  # a point of the line A x = b
        # |p + t d - c|^2 = R^2
        o = p - c[j0]
        qa, qb, qc = d @ d, 2 * (o @ d), o @ o - R[j0] ** 2
        disc = qb * qb - 4 * qa * qc
        if disc < 0:
            continue
        for t in ((-qb - math.sqrt(disc)) / (2 * qa), (-qb + math.sqrt(disc)) / (2 * qa)):
            if free(p + t * d, used):
                return True
    return False


# ---------------------------------------------------------------------- relaxation
class NaiveSplitmix:
    """splitmix64 written out with Python integers (the stream of cempack's kernels)."""

    def __init__(self, state: int):
        self.state = state

    def rand01(self) -> float:
        m = (1 << 64) - 1
        self.state = (self.state + 0x9E3779B97F4A7C15) & m
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
        z ^= z >> 31
        return (z >> 11) * (1.0 / 9007199254740992.0)

    def randint(self, n: int) -> int:
        return min(int(self.rand01() * n), n - 1)


def naive_mc_moves(positions, radii, box_edge, periodic, steps, n_trials, state):
    """Hard-sphere Monte Carlo moves, one by one, testing every other sphere (no grid)."""
    pos = [list(p) for p in positions]
    L = box_edge
    rng = NaiveSplitmix(state)
    accepted = 0
    for _ in range(n_trials):
        i = rng.randint(len(radii))
        r = radii[i]
        new = [pos[i][c] + (2.0 * rng.rand01() - 1.0) * steps[i] for c in range(3)]
        if periodic:
            new = [x - L * math.floor(x / L) for x in new]
            new = [0.0 if x >= L else x for x in new]
        elif any(x < r or x > L - r for x in new):
            continue
        ok = True
        for j in range(len(radii)):
            if j == i:
                continue
            d2 = 0.0
            for c in range(3):
                d = new[c] - pos[j][c]
                if periodic:
                    d -= L * math.floor(d / L + 0.5)
                d2 += d * d
            if d2 < (r + radii[j]) ** 2:
                ok = False
                break
        if ok:
            pos[i] = new
            accepted += 1
    return pos, accepted


def naive_groups(rad, ratio, chunk):
    """Literal twin of ``cempack.simulation.packing.rsa._groups``: walk the descending radii one by
    one, a run ending at the first radius below its first one / ratio or at ``chunk`` spheres."""
    out = []
    i, n = 0, len(rad)
    while i < n:
        j = i + 1
        lim = rad[i] / ratio
        while j < n and rad[j] >= lim and j - i < chunk:
            j += 1
        out.append((i, j))
        i = j
    return out


def naive_window_cells(x, reach, cs, n, off, periodic):
    """Literal twin of ``_locality.visit_window``'s cells: per axis every cell index k with
    floor((x - reach) / cs) <= k <= floor((x + reach) / cs), taken modulo n in a periodic box
    (all n once the span covers the box) and clipped to 0..n-1 with walls; the global number
    off + (iz n + iy) n + ix of each combination, as a set."""
    axes = []
    for a in range(3):
        lo = math.floor((x[a] - reach) / cs)
        hi = math.floor((x[a] + reach) / cs)
        if periodic:
            ks = range(n) if hi - lo + 1 >= n else {k % n for k in range(lo, hi + 1)}
        else:
            ks = [k for k in range(lo, hi + 1) if 0 <= k < n]
        axes.append(set(ks))
    return {off + (iz * n + iy) * n + ix for ix in axes[0] for iy in axes[1] for iz in axes[2]}


def naive_clearance(x, r_reach, r_floor, positions, radii, box_edge, periodic):
    """Literal twin of ``_locality.clearance`` over every placed sphere: -inf if some sphere
    has |x - x_j| < r_floor + r_j, else min (|x - x_j| - r_j) over the spheres with
    |x - x_j| < r_reach + r_j (inf if none)."""
    best = math.inf
    for p, r in zip(positions, radii, strict=True):
        d2 = 0.0
        for c in range(3):
            d = x[c] - p[c]
            if periodic:
                d -= box_edge * math.floor(d / box_edge + 0.5)
            d2 += d * d
        if d2 < (r_floor + r) ** 2:
            return -math.inf
        if d2 < (r_reach + r) ** 2:
            best = min(best, math.sqrt(d2) - r)
    return best


def _naive_distance(a, b, box_edge):
    d = [float(a[c]) - float(b[c]) for c in range(3)]
    if box_edge is not None:
        d = [v - box_edge * round(v / box_edge) for v in d]
    return math.sqrt(sum(v * v for v in d))


def naive_surface_gaps(positions, radii, sources, targets, box_edge=None):
    """The surface gap of each source grain to its nearest target, by a double loop."""
    out = []
    for i in range(len(positions)):
        if not sources[i]:
            continue
        gaps = [
            _naive_distance(positions[i], positions[j], box_edge) - radii[i] - radii[j]
            for j in range(len(positions))
            if j != i and targets[j]
        ]
        out.append(min(gaps))
    return out


def naive_contact_distances(positions, radii, points, targets, box_edge=None):
    """The distance of each point to the nearest target surface, by a double loop."""
    return [
        min(
            _naive_distance(y, positions[j], box_edge) - radii[j]
            for j in range(len(positions))
            if targets[j]
        )
        for y in points
    ]


def naive_pair_correlation(points, edges, box_edge, periodic):
    """g(r) by a double loop: pairs in each shell (r_a < d <= r_b) from the centres whose
    shells lie in the box (all, when periodic), over the ideal-gas count."""
    n = len(points) / box_edge**3
    reach = edges[-1]
    src = [p for p in points if periodic or all(reach <= c <= box_edge - reach for c in p)]
    if not src:
        return [math.nan] * (len(edges) - 1)
    counts = [0] * (len(edges) - 1)
    for p in src:
        for q in points:
            d = _naive_distance(p, q, box_edge if periodic else None)
            for s in range(len(edges) - 1):
                if edges[s] < d <= edges[s + 1]:
                    counts[s] += 1
    return [
        counts[s] / len(src) / (n * 4 / 3 * math.pi * (edges[s + 1] ** 3 - edges[s] ** 3))
        for s in range(len(edges) - 1)
    ]


def naive_clusters(points, radii, gap, box_edge, periodic):
    """Cluster sizes (largest first) of grains linked by surface gaps <= gap, by a search
    over all pairs, and whether one cluster touches two opposite faces (walls only)."""
    n = len(points)
    seen = [-1] * n
    sizes = []
    for start in range(n):
        if seen[start] >= 0:
            continue
        label = len(sizes)
        stack, seen[start], size = [start], label, 0
        while stack:
            i = stack.pop()
            size += 1
            for j in range(n):
                if seen[j] < 0:
                    d = _naive_distance(points[i], points[j], box_edge if periodic else None)
                    if d - radii[i] - radii[j] <= gap:
                        seen[j] = label
                        stack.append(j)
        sizes.append(size)
    spans = False
    if not periodic:
        for axis in range(3):
            low = {seen[i] for i in range(n) if points[i][axis] - radii[i] <= gap}
            high = {seen[i] for i in range(n) if points[i][axis] + radii[i] >= box_edge - gap}
            spans = spans or bool(low & high)
    return sorted(sizes, reverse=True), spans


def naive_near_contacts(points, radii, gap, box_edge=None):
    """Per grain, the other grains with surface gap in [0, gap]: a double loop."""
    out = []
    for i, a in enumerate(points):
        n = 0
        for j, b in enumerate(points):
            if i != j and 0 <= _naive_distance(a, b, box_edge) - radii[i] - radii[j] <= gap:
                n += 1
        out.append(n)
    return out


def naive_window(ghost_pos, ghost_rad, rad, lo, hi, h, state, max_attempts):
    """One subdomain of the split placement (``_split_kernels.place_in_window``), literally:
    each sphere in turn draws centres uniformly in its window (per axis ``[lo, hi)``, or the
    lattice points ``k * h`` with ``lo <= k <= hi``) from the same splitmix64 stream, and
    keeps the first that overlaps none of the ghosts and the spheres placed before it
    (centre distance < r_i + r_j, checked against every one). Returns the positions, None
    for a sphere that used up ``max_attempts``."""
    from cempack.simulation.packing._primitives import rand01, randint

    placed = [(tuple(p), r) for p, r in zip(ghost_pos, ghost_rad, strict=True)]
    out = []
    for q, r in enumerate(rad):
        got = None
        if h > 0:
            m = [int(hi[q][a] - lo[q][a]) + 1 for a in range(3)]
            empty = min(m) <= 0
        else:
            empty = any(hi[q][a] <= lo[q][a] for a in range(3))
        for _ in range(0 if empty else max_attempts):
            if h > 0:
                c = [(lo[q][a] + randint(state, m[a])) * h for a in range(3)]
            else:
                c = [lo[q][a] + rand01(state) * (hi[q][a] - lo[q][a]) for a in range(3)]
            if all(sum((c[a] - p[a]) ** 2 for a in range(3)) >= (r + rj) ** 2 for p, rj in placed):
                got = tuple(c)
                break
        if got is not None:
            placed.append((got, r))
        out.append(got)
    return out
