"""The paper's placement: random sequential addition of spheres, largest first (paper,
section 7; specification in docs/placement.md).

:func:`pack_rsa` places spheres one by one, largest first, each at a uniformly random centre
(optionally on a lattice, the paper uses 1 um) in a cubic container, redrawing any candidate
that overlaps a placed sphere (centre distance < r_i + r_j). That is the paper's algorithm;
the compiled kernels (:mod:`cempack.simulation.packing._rsa_kernels`) give the same distribution of
packings, only faster: a size-banded grid makes each candidate cost O(log(d_max/d_min))
instead of growing with the size ratio, and once blind draws keep failing they draw
candidates only where a centre can still go, which also detects when no room is left.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import CempackError, JammingError
from . import _rsa_kernels as K
from . import _voxel_kernels as VK
from ._primitives import Voxels
from .core import (
    MAX_GRID_AXIS,
    Boundary,
    Packing,
    ThreadGovernor,
    check_choice,
    check_inclusions,
    check_spheres,
    full_parallel,
    linked_grid,
    numba_threads,
    seed_state,
    thread_count,
)
from .registry import Cost, Option

__all__ = ["pack_rsa", "OPTIONS", "COST", "voxel_bytes"]

#: Options :func:`pack_rsa` takes beyond those of every algorithm (see
#: :func:`cempack.simulation.packing.pack_spheres`).
OPTIONS = (
    Option("resolution", "float", positive=True, description="lattice of the centres (um)"),
    Option("max_attempts", "int", minimum=1, description="candidates for one sphere"),
    Option("tracking", "bool", description="free-region sampling once blind draws fail"),
    Option("group_ratio", "float", minimum=1.0, description="radius ratio of a size group"),
    Option("chunk", "int", minimum=1, description="spheres of a size group at most"),
)

#: Blind draws for one sphere before switching to free-region sampling.
SWITCH_FAILS = 2000
#: Voxels per axis of the grid of exclusion bounds (:func:`voxel_grid`): at most
#: MAX_GRID_AXIS, or up to MAX_VOXEL_AXIS (512**3 float32: 0.5 GB) with up to
#: VOXELS_PER_SPHERE voxels per sphere. Finer voxels reject more blind draws without a
#: neighbour search: for a 2e6-sphere paste at d_min 3 um (2 um voxels instead of 4 um) the
#: paper's placement took 28 instead of 43 s, with the same result (docs/dense.md).
MAX_VOXEL_AXIS, VOXELS_PER_SPHERE = 512, 128
#: The exclusion bounds are kept exact for every radius but those of this share of the
#: spheres, the largest (:class:`cempack.simulation.packing._primitives.Voxels`, ``r_cap``): around
#: a
#: coarse sphere they are written out to r_j + r_cap instead of r_j + r_now, which for the
#: paste M_C28_0.60 at d_min 3 um cut its groups of radius >= 12 um from 3.7 to about 1.8 s.
VOXEL_EXACT_BELOW_SHARE = 0.01
#: On a lattice, blind draws of one group before the switch to free-region sampling is
#: weighed (:func:`_place_blind`), and the cost of listing one voxel counted in blind draws.
#: The listing tests a voxel in about the time of 3-5 blind draws (M_C22_0.60, M_C26_0.60);
#: of 1, 2 and 4, 2 gave the shortest placements of the paper's pastes (docs/performance.md).
PROBE_DRAWS, LIST_COST_DRAWS = 1 << 17, 2.0
#: Voxels sampled (a fixed stride) to estimate how many the listing would test.
OPEN_SAMPLE = 1 << 21
NEVER = 1 << 62
#: Largest batch of candidates tested in parallel.
BATCH_MAX = 4096
#: Failed draws in a free-region entry before it is split in 8.
SPLIT_AFTER = 4
#: Default candidates allowed for one sphere.
MAX_ATTEMPTS = 1_000_000


def check_lattice(resolution: float | None, r_max: float, L: float, periodic: bool) -> float:
    """The lattice spacing h of the centres (0.0 for continuous positions), checked.

    Parameters
    ----------
    resolution : float or None
        Lattice spacing (um), positive; on a periodic box ``L / resolution`` must be whole.
    r_max : float
        Largest radius (um): some lattice point must be at least r_max from every wall.
    L : float
        Box edge (um).
    periodic : bool
        Periodic box or walls.

    Returns
    -------
    float
    """
    if resolution is None:
        return 0.0
    if isinstance(resolution, bool):
        raise CempackError(f"resolution must be a lattice spacing in um, got {resolution!r}")
    h = float(resolution)
    if not (math.isfinite(h) and h > 0):
        raise CempackError(
            f"resolution must be a positive lattice spacing in um, got {resolution!r}"
        )
    if periodic and abs(L / h - round(L / h)) > 1e-9:
        raise CempackError(
            f"a periodic lattice needs box_edge/resolution to be whole, got {L:g}/{h:g}"
        )
    if not periodic and math.ceil(r_max / h - 1e-9) * h > L - r_max + 1e-9:
        raise CempackError(
            f"no lattice point of spacing {h:g} um is at least "
            f"{r_max:g} um from every wall of a {L:g} um box"
        )
    return h


def voxel_grid(
    L: float, r_min: float, h: float, periodic: bool, n: int = 0
) -> tuple[int, float, int]:
    """Voxel grid of exclusion bounds, for blind draws and free-region tracking, for ``n``
    spheres of smallest radius ``r_min`` (um) in a box of edge ``L`` (um), lattice ``h``.

    Returns
    -------
    nv : int
        Voxels per axis (0: the lattice admits no grid that fits; blind draws only).
    vs : float
        Voxel size (um).
    depth : int
        Levels of splitting below a voxel (down to one lattice point, or
        ``MAX_DEPTH_CONTINUOUS`` for continuous positions).
    """
    axis = min(MAX_VOXEL_AXIS, max(MAX_GRID_AXIS, int(np.cbrt(VOXELS_PER_SPHERE * n))))
    target = max(r_min, L / axis)
    if h <= 0:
        nv = int(L // target) if periodic else int(math.ceil(L / target))
        nv = max(1, min(nv, axis))
        vs = L / nv if periodic else target
        if not periodic:
            nv = int(math.ceil(L / vs))
        depth = min(K.MAX_DEPTH_CONTINUOUS, 21 - max(1, nv - 1).bit_length())
        return nv, vs, depth
    k = max(0, int(math.ceil(math.log2(target / h))))
    if periodic:
        m = round(L / h)
        while k > 0 and m % (2**k):
            k -= 1
    vs = h * 2**k
    nv = round(L / vs) if periodic else int(math.ceil(L / vs))
    if nv > MAX_VOXEL_AXIS:
        return 0, vs, k  # too fine to track: blind draws only
    return nv, vs, k


def _groups(rad: NDArray, ratio: float, chunk: int) -> list[tuple[int, int]]:
    """Consecutive runs of the sorted radii within a factor ``ratio``, at most ``chunk`` long.

    A run starting at ``i`` holds the radii ``>= rad[i] / ratio`` (found by bisection of the
    descending radii, one per run instead of a Python step per sphere; the literal loop is
    ``tests.naive.naive_groups``)."""
    out = []
    i, n = 0, rad.size
    neg = -rad  # ascending
    while i < n:
        end = int(np.searchsorted(neg, -(rad[i] / ratio), side="right"))
        j = min(max(end, i + 1), i + chunk, n)
        out.append((i, j))
        i = j
    return out


def _place_blind(pos, rad, start, stop, r_lo, box, grid, vox, key, counter, caps, weigh, stats):
    """Blind draws for spheres start..stop-1 (:func:`~._rsa_kernels.place_group_blind`) until
    the group is placed, jams, or free-region sampling will cost less: (placed, status, next).

    ``caps = (max_attempts, switch_fails)``. Without ``weigh``, a sphere that fails
    ``switch_fails`` draws ends the blind draws (status SWITCH). With it (on a lattice),
    the choice is weighed after :data:`PROBE_DRAWS` draws and at each such failing streak:
    the blind draws still needed, (spheres left) / (acceptance rate), against
    :data:`LIST_COST_DRAWS` per voxel the listing would test (:func:`~._rsa_kernels.count_open`).
    The choice uses counts only, never clocks, so the packing does not depend on the machine.
    """
    max_attempts, switch = caps
    stats[K.ST_RATE] = stats[K.ST_STREAK] = 0.0
    probe = PROBE_DRAWS if weigh else NEVER
    limit = switch
    placed, i = 0, start
    L, periodic, _ = box
    stride = max(1, vox.nv**3 // OPEN_SAMPLE) | 1
    while True:
        k, status, i = K.place_group_blind(
            pos,
            rad,
            i,
            stop,
            r_lo,
            box,
            grid,
            vox,
            key,
            counter,
            (max_attempts, limit, BATCH_MAX, probe),
            stats,
        )
        placed += k
        if status not in (K.SWITCH, K.PROBE) or not weigh:
            return placed, status, i
        left = (stop - i) / max(float(stats[K.ST_RATE]), 1e-12)
        n_open = VK.count_open(vox.t, vox.nv, vox.ext, r_lo, L, periodic, vox.vs, stride)
        if left > LIST_COST_DRAWS * n_open:
            return placed, K.SWITCH, i
        probe = NEVER  # weighed again at the next failing streak
        if status == K.SWITCH:
            limit = int(stats[K.ST_STREAK]) + switch


def pack_rsa(
    radii: ArrayLike,
    box_edge: float,
    *,
    boundary: Boundary = "walls",
    seed: int = 0,
    on_jam: Literal["raise", "stop", "defer"] = "raise",
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    resolution: float | None = None,
    max_attempts: int = MAX_ATTEMPTS,
    tracking: bool = True,
    group_ratio: float = 1.05,
    chunk: int = 200_000,
    inclusions: ArrayLike | None = None,
) -> Packing:
    """Place spheres largest first at uniformly random non-overlapping positions (the paper).

    Parameters
    ----------
    radii : array_like
        Sphere radii in um (any order; placed largest first, ties in input order).
    box_edge : float
        Edge of the cubic container in um (the paper: 1000, twice the largest diameter).
    boundary : {'walls', 'periodic'}
        ``walls``: each centre at least its radius from every face (the paper).
        ``periodic``: minimum-image overlap test, no wall effect; needs every diameter
        <= box_edge / 2.
    seed : int
        Seed of the candidate stream; same seed, same packing.
    on_jam : {'raise', 'stop', 'defer'}
        ``raise``: :class:`cempack.JammingError` naming the sphere, the number placed and
        the packing fraction reached. ``stop``: return what was placed, ``jammed=True``.
        ``defer``: leave out the rest of a size group that jams and go on with the smaller
        spheres (``jam['deferred_groups']`` gives the count and diameter range of each
        left-out group; the left-out spheres are those not in ``index``). This is what
        ``auto`` does before the dense algorithm takes the left-out spheres.
    threads : int, optional
        Threads testing candidates in parallel (default: numba's, i.e. ``NUMBA_NUM_THREADS``
        or all cores, less those other processes keep busy: re-measured every
        :data:`~cempack.simulation.packing.core.RECHECK_S` s between groups for
        :data:`~cempack.simulation.packing.core.ADAPT_MIN_SPHERES` spheres or more,
        ``stats['threads_fewest']``). The packing is the same for any number of threads.
    progress : callable, optional
        ``progress(n_done, n_total)`` called between groups of spheres.
    resolution : float, optional
        Lattice spacing of the centres in um (the paper: 1 um); continuous if None.
    max_attempts : int
        Candidates allowed for one sphere before giving up.
    tracking : bool
        Free-region sampling once blind draws keep failing (default). ``False`` is the
        paper's plain redraw loop: same distribution, but it can only give up by
        ``max_attempts``.
    group_ratio, chunk : float, int
        Spheres within a radius ratio ``group_ratio`` (and at most ``chunk`` of them) share
        one free-region list.
    inclusions : array_like (M, 4), optional
        Fixed spheres (x, y, z, r in um) in place before the first draw, as placed grains
        (aggregate grains; :func:`~.core.check_inclusions`).

    Returns
    -------
    Packing

    Examples
    --------
    >>> p = pack_rsa([5.0] * 20 + [2.0] * 50, 60.0, seed=1)
    >>> p.n, round(p.packing_fraction, 4)
    (70, 0.0562)
    """
    r, L, periodic = check_spheres(radii, box_edge, boundary)
    check_choice("on_jam", on_jam, ("raise", "stop", "defer"))
    h = check_lattice(resolution, float(r.max()), L, periodic)
    fixed = check_inclusions(inclusions, L, periodic, float(r.max()))
    m = 0 if fixed is None else len(fixed)  # the inclusions come first
    if isinstance(max_attempts, bool) or int(max_attempts) < 1:
        raise CempackError(f"max_attempts must be >= 1, got {max_attempts!r}")
    n_threads = thread_count(threads)
    order = np.argsort(-r, kind="stable")
    n = r.size
    pos, rad, grid, vox, depth = _start(r[order], fixed, (L, periodic, h), n_threads, tracking)
    stats = np.zeros(K.N_STATS)
    t0 = time.perf_counter()
    # threads=None: none of the CPUs other processes keep busy (the packing is the same)
    governor = ThreadGovernor(threads, n, n_threads)
    draws = (seed_state(seed), seed_state(seed + 0x5EED)[0], np.zeros(1, dtype=np.int64))
    switch = SWITCH_FAILS if tracking else int(max_attempts) + 1
    limits = (int(max_attempts), switch, group_ratio, chunk, on_jam)
    with numba_threads(n_threads):
        placed, first_status, first_fail, deferred = _place_groups(
            pos, rad, (L, periodic, h), grid, (vox, depth), draws, limits, stats, progress,
            governor, m,
        )  # fmt: skip
    voxel_size = vox.vs if vox.nv else None
    st = _stats_record(stats, placed, voxel_size, grid, t0, n_threads, governor)
    pos, rad, first_fail = pos[m:], rad[m:], first_fail - m  # grains only from here on
    deferred = [(a - m, b - m) for a, b in deferred]
    keep = _kept(n, first_fail if first_status != K.OK and on_jam != "defer" else n, deferred)
    packing = Packing(
        positions=pos[keep],
        radii=rad[keep],
        index=order[keep].astype(np.int64),
        box_edge=L,
        boundary=boundary,
        resolution=None if resolution is None else h,
        seed=int(seed),
        n_requested=int(n),
        stats=st,
        inclusions=fixed,
    )
    if first_status == K.OK:
        return packing
    jam = _jam_record(packing, rad, first_status, first_fail, h, int(max_attempts), deferred)
    return _jammed(packing, jam, on_jam)


def _jammed(packing: Packing, jam: dict, on_jam: str) -> Packing:
    """The packing flagged jammed with its ``jam`` record, or (``on_jam='raise'``) the
    :class:`~cempack.errors.JammingError` that says where it stopped."""
    if on_jam == "raise":
        raise JammingError(
            f"placement jammed at spheres of diameter {jam['diameter_um']:g} um: "
            f"{jam['sphere']:,} of {packing.n_requested:,} placed, packing fraction "
            f"{packing.packing_fraction:.4f} of {jam['requested_packing_fraction']:.4f} "
            f"requested; {jam['message']}"
        )
    if on_jam != "defer":
        jam.pop("deferred_groups")
    return replace(packing, jammed=True, jam=jam)


def _start(rad_g, fixed, box, n_threads, tracking):
    """Arrays, grid and voxels of a placement of the grains ``rad_g`` (largest first) behind
    the inclusions ``fixed`` (rows x, y, z, r, or None): the inclusions come first, as placed
    spheres, registered in the grid and the exclusion voxels (:func:`~._rsa_kernels.place_fixed`).
    Returns (pos, rad, grid, vox, depth)."""
    L, periodic, h = box
    m = 0 if fixed is None else len(fixed)
    rad = np.ascontiguousarray(np.concatenate([fixed[:, 3], rad_g]) if m else rad_g)
    pos = np.zeros((rad.size, 3))
    grid = linked_grid(rad[0], rad[-1], L, rad.size)
    vox, depth = _voxels(rad[m:], L, h, periodic, n_threads, tracking)
    if m:
        pos[:m] = fixed[:, :3]
        K.place_fixed(pos, rad, m, grid, vox, float(rad[m]), L, periodic)
    return pos, rad, grid, vox, depth


def _kept(n, upto, deferred):
    """Which of ``n`` grains a packing keeps: those before ``upto``, less the ``deferred``
    ranges."""
    keep = np.zeros(n, dtype=bool)
    keep[:upto] = True
    for a, b in deferred:
        keep[a:b] = False
    return keep


def _voxels(rad, L, h, periodic, n_threads, tracking):
    """The exclusion voxels of a placement of ``rad`` (sorted largest first) and the depth
    of free-region splitting (:func:`voxel_grid`); none without ``tracking``."""
    n = rad.size
    nv, vs, depth = voxel_grid(L, rad[-1], h, periodic, n) if tracking else (0, 1.0, 0)
    vox = Voxels(
        full_parallel(nv**3 if nv else 1, np.inf, np.float32, n_threads),
        nv,
        vs,
        vs - h if h > 0.0 else vs,
        float(rad[int(n * VOXEL_EXACT_BELOW_SHARE)]),
        n_threads,
    )
    return vox, depth


def _place_groups(pos, rad, box, grid, voxels, draws, limits, stats, progress, governor, first=0):
    """Place the size groups of ``rad[first:]`` largest first (``rad[:first]`` are in place):
    blind draws, then free-region sampling where they stop paying (:func:`_place_blind`,
    :func:`_place_rest`).

    ``voxels = (vox, depth)``, ``draws = (state, key, counter)`` (the random streams),
    ``limits = (max_attempts, switch_fails, group_ratio, chunk, on_jam)``. Returns (spheres
    placed, status of the first group that jammed, its first sphere not placed, the
    ``(first, stop)`` ranges left out with ``on_jam='defer'``).
    """
    vox, depth = voxels
    state, key, counter = draws
    max_attempts, switch, group_ratio, chunk, on_jam = limits
    h = box[2]
    n = rad.size - first
    placed = 0
    first_status, first_fail = K.OK, -1
    deferred: list[tuple[int, int]] = []
    for start, stop in _groups(rad[first:], group_ratio, chunk):
        start, stop = start + first, stop + first
        if governor.check():
            vox = vox._replace(tasks=governor.now)
        r_lo = float(rad[stop - 1])
        # the choice to switch is weighed only where free-region sampling may start at
        # all: with max_attempts <= switch (auto's quick hand-over to the dense algorithm)
        # a sphere gives up first, as before
        weigh = h > 0.0 and vox.nv > 0 and max_attempts > switch
        caps = (max_attempts, switch)
        k, status, nxt_i = _place_blind(
            pos, rad, start, stop, r_lo, box, grid, vox, key, counter, caps, weigh, stats
        )
        placed += k
        fail = nxt_i
        if status == K.SWITCH:  # free-region sampling for the rest of the group
            k, status = _place_rest(
                pos, rad, (nxt_i, stop, r_lo), box, grid, vox, depth, state, max_attempts, stats
            )
            placed += k
            fail = nxt_i + k
        if progress is not None:
            progress(placed, n)
        if status != K.OK:
            if first_status == K.OK:
                first_status, first_fail = status, fail
            if on_jam != "defer":
                break
            deferred.append((fail, stop))
    return placed, first_status, first_fail, deferred


def _place_rest(pos, rad, group, box, grid, vox, depth, state, max_attempts, stats):
    """The spheres ``group = (first, stop, r_lo)`` of a size group that blind draws left:
    free-region sampling over the voxels, or, where no voxel grid fits, sequential blind
    draws until ``max_attempts``. Returns (placed, status)."""
    first, stop, r_lo = group
    if vox.nv > 0:
        limits = (int(max_attempts), SPLIT_AFTER, BATCH_MAX)
        exact = None if box[2] > 0.0 else True  # what to compile (see the kernel)
        return K.place_group_tracked(
            pos, rad, group, box, grid, vox, depth, state, limits, stats, exact
        )
    return K.place_group(pos, rad, first, stop, box, grid, state, int(max_attempts), stats)


def _stats_record(stats, placed, voxel_size, grid, t0, n_threads, governor) -> dict:
    """The ``stats`` of a :func:`pack_rsa` packing from the kernels' counters."""
    return {
        "algorithm": "rsa",
        "attempts": int(stats[K.ST_ATTEMPTS]),
        "attempts_per_sphere": float(stats[K.ST_ATTEMPTS]) / max(placed, 1),
        "tracked_attempts": int(stats[K.ST_TRACKED_ATTEMPTS]),
        "tracked_starts": int(stats[K.ST_TRACKED_STARTS]),
        "tracked_voxels_listed": int(stats[K.ST_TRACKED_ENTRIES]),
        "splits": int(stats[K.ST_SPLITS]),
        "unresolved_volume_um3": float(stats[K.ST_UNRESOLVED_VOLUME]),
        "exact_tests": int(stats[K.ST_EXACT_TESTS]),
        "voxel_size_um": voxel_size,
        "n_bands": int(grid.band_R.size),
        "wall_time_s": time.perf_counter() - t0,
        "threads": n_threads,
        "threads_fewest": governor.fewest,
    }


def _jam_record(packing, rad, status, f, h, max_attempts, deferred) -> dict:
    """What stopped a :func:`pack_rsa` placement at sphere ``f`` (radii sorted largest
    first): the criterion, whether it is proven, and the groups left out (``defer``)."""
    unresolved = packing.stats["unresolved_volume_um3"]
    n = rad.size
    if status != K.JAM_NO_ROOM:
        criterion = f"{max_attempts:,} candidates for one sphere all overlapped (max_attempts)"
    elif h > 0.0:
        criterion = (
            f"no room left anywhere for radius {rad[f]:g} um (proven: every lattice point "
            "is blocked by a placed sphere)"
        )
    elif unresolved == 0.0:
        criterion = (
            f"no room left anywhere for radius {rad[f]:g} um (proven: every free-region cell "
            "was shown to be covered by the placed spheres)"
        )
    else:
        criterion = (
            f"no room found for radius {rad[f]:g} um, but not proven: {unresolved:.3g} um3 "
            "of cells had room at a vertex too thin for any draw to hit"
        )
    return {
        "sphere": int(f),
        "radius_um": float(rad[f]),
        "diameter_um": float(2 * rad[f]),
        "n_placed": int(packing.n),
        "n_requested": int(n),
        "packing_fraction_reached": packing.packing_fraction,
        "requested_packing_fraction": float(np.sum(4 / 3 * np.pi * rad**3) / packing.paste_volume),
        "criterion": "no_room" if status == K.JAM_NO_ROOM else "max_attempts",
        "proven": status == K.JAM_NO_ROOM and (h > 0.0 or unresolved == 0.0),
        "message": criterion,
        # the left-out spheres of on_jam='defer': those not in packing.index
        "deferred_groups": [
            {"n": b - a, "diameter_um": [float(2 * rad[b - 1]), float(2 * rad[a])]}
            for a, b in deferred
        ],
    }


def voxel_bytes(
    n: float,
    *,
    box_edge: float | None = None,
    r_min: float | None = None,
    resolution: float | None = None,
    periodic: bool = False,
) -> float:
    """Bytes of the exclusion voxels (float32) of a placement of ``n`` spheres: the grid of
    :func:`voxel_grid` where the geometry is given, else the largest it could be for that
    many spheres.

    Parameters
    ----------
    n : float
        Number of spheres.
    box_edge, r_min, resolution, periodic : optional
        The box edge, the smallest radius, the lattice (um) and the boundary of the run.

    Returns
    -------
    float

    Examples
    --------
    >>> voxel_bytes(1) == 4.0 * MAX_GRID_AXIS**3
    True
    >>> voxel_bytes(2e6, box_edge=1000.0, r_min=1.5, resolution=1.0) == 4.0 * 500**3
    True
    """
    if box_edge is None or r_min is None:
        axis = min(MAX_VOXEL_AXIS, max(MAX_GRID_AXIS, int(np.cbrt(VOXELS_PER_SPHERE * max(n, 1)))))
        return 4.0 * axis**3
    h = 0.0 if resolution is None else float(resolution)
    nv, _, _ = voxel_grid(float(box_edge), float(r_min), h, bool(periodic), int(max(n, 1)))
    return 4.0 * max(nv, 1) ** 3


#: Peak memory and rate of :func:`pack_rsa` as measured for the paper paste M_C28_0.60 in the
#: paper's box at d_min 6, 3, 2 and 1 um (3.6e5 to 2.2e7 particles; benchmarks/bench_estimate.py,
#: docs/performance.md): a peak RSS of 0.21 GB before the first particle (imports, kernels),
#: 120 B per particle (population, packing, grid, labels) and the exclusion voxels; about
#: 9e4 particles per second on 2 cores on the paper's 1 um lattice. With continuous centres
#: the voxel test rejects fewer draws: 3.9e4 per second measured for d_min 1 um in the
#: paper's box (22.3 million particles in 577 s), 4-7e4 in a 500 um box.
COST = Cost(
    bytes_per_particle=120, particles_per_second=9e4, extra_bytes=voxel_bytes, base_bytes=2.1e8,
    continuous_particles_per_second=3.9e4,
)  # fmt: skip
