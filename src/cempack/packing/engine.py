"""Random sequential placement of spheres, largest first (paper, section 7).

:func:`pack_spheres` places spheres one by one, largest first, each at a uniformly random
centre (optionally on a lattice, the paper uses 1 um) in a cubic container, redrawing any
candidate that overlaps a placed sphere (centre distance < r_i + r_j). That is the paper's
algorithm; the compiled kernel (:mod:`cempack.packing._kernels`) gives the same distribution
of packings, only faster: a size-banded grid makes each candidate cost O(log(d_max/d_min))
instead of growing with the size ratio, and once blind draws keep failing it draws candidates
only where a centre can still go, which also detects exactly when no room is left.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Literal

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CempackError, JammingError
from . import _kernels as K

__all__ = ["Packing", "pack_spheres", "Boundary"]

Boundary = Literal["walls", "periodic"]

#: Blind draws for one sphere before switching to free-region sampling.
SWITCH_FAILS = 2000
#: ``auto``: candidates one sphere may use in the paper's placement before the rest of its
#: size group is left to the dense algorithm (random placement "can no longer proceed"):
#: the blind draws only, as the free-region sampling is what gets slow near saturation.
AUTO_MAX_ATTEMPTS = SWITCH_FAILS
#: Cap on cells per axis of one band grid (memory bound).
MAX_GRID_AXIS = 256
#: Voxels per axis of the grid of exclusion bounds (:func:`_voxels`): at most
#: MAX_GRID_AXIS, or up to MAX_VOXEL_AXIS (512**3 float32: 0.5 GB) with up to
#: VOXELS_PER_SPHERE voxels per sphere. Finer voxels reject more blind draws without a
#: neighbour search: for a 2e6-sphere paste at d_min 3 um (2 um voxels instead of 4 um) the
#: paper's placement took 28 instead of 43 s, with the same result (docs/dense.md).
MAX_VOXEL_AXIS, VOXELS_PER_SPHERE = 512, 128
#: Largest batch of candidates tested in parallel.
BATCH_MAX = 4096
#: Failed draws in a free-region entry before it is split in 8.
SPLIT_AFTER = 4


@dataclass(frozen=True, eq=False)
class Packing:
    """A packing of spheres in a cube.

    Attributes
    ----------
    positions : ndarray (N, 3)
        Centres of the placed spheres (um), in placement order (largest first).
    radii : ndarray (N,)
        Their radii (um).
    index : ndarray (N,)
        Index of each placed sphere in the radii given to :func:`pack_spheres`.
    box_edge : float
        Edge of the cubic container (um).
    boundary : {'walls', 'periodic'}
    resolution : float or None
        Lattice spacing of the centres (um), None for continuous positions.
    seed : int
    n_requested : int
        Number of spheres asked for.
    jammed : bool
        True if not every sphere could be placed (only with ``on_jam='stop'`` or
        ``'defer'``).
    jam : dict or None
        What stopped the placement: sphere, radius, criterion, fraction reached.
    stats : dict
        Attempts and the work of the free-region sampling.
    """

    positions: NDArray[np.float64]
    radii: NDArray[np.float64]
    index: NDArray[np.int64]
    box_edge: float
    boundary: str
    resolution: float | None
    seed: int
    n_requested: int
    jammed: bool = False
    jam: dict[str, Any] | None = None
    stats: dict[str, Any] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of placed spheres."""
        return int(self.radii.size)

    @property
    def packing_fraction(self) -> float:
        """Solid volume fraction of the container, sum(4/3 pi r^3) / L^3."""
        return float(np.sum(4.0 / 3.0 * np.pi * self.radii**3) / self.box_edge**3)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (no per-particle arrays)."""
        return {
            "n_requested": self.n_requested,
            "n_placed": self.n,
            "packing_fraction": self.packing_fraction,
            "box_edge_um": self.box_edge,
            "boundary": self.boundary,
            "resolution_um": self.resolution,
            "seed": self.seed,
            "jammed": self.jammed,
            "jam": self.jam,
            "stats": self.stats,
        }


def _thread_count(threads: int | None) -> int:
    """numba threads to use: ``threads``, or numba's current number if None."""
    n = nb.get_num_threads() if threads is None else int(threads)
    if not 1 <= n <= nb.config.NUMBA_NUM_THREADS:
        raise CempackError(f"threads must be in 1..{nb.config.NUMBA_NUM_THREADS}, got {threads!r}")
    return n


@contextmanager
def _numba_threads(n: int) -> Iterator[None]:
    """Run the block with n numba threads, then restore the number there was."""
    prev = nb.get_num_threads()
    nb.set_num_threads(n)
    try:
        yield
    finally:
        nb.set_num_threads(prev)


def _seed_state(seed: int) -> NDArray[np.uint64]:
    ss = np.random.SeedSequence(int(seed))
    return ss.generate_state(1, dtype=np.uint64).copy()


def _bands(r_max: float, r_min: float, L: float) -> tuple[NDArray, ...]:
    n_bands = max(1, int(math.floor(math.log2(r_max / r_min))) + 1)
    band_R = r_max / 2.0 ** np.arange(n_bands)
    band_n = np.maximum(1, np.minimum(MAX_GRID_AXIS, np.floor(L / (2 * band_R)))).astype(np.int64)
    band_cs = L / band_n
    band_off = np.concatenate([[0], np.cumsum(band_n**3)[:-1]]).astype(np.int64)
    head = np.full(int(np.sum(band_n**3)), -1, dtype=np.int32)
    return band_R, band_cs, band_n, band_off, head


def _voxels(L: float, r_min: float, h: float, periodic: bool, n: int = 0) -> tuple[int, float, int]:
    """Voxel grid of exclusion bounds, for blind draws and free-region tracking, for n
    spheres: (cells per axis, voxel size, lattice depth)."""
    axis = min(MAX_VOXEL_AXIS, max(MAX_GRID_AXIS, int(np.cbrt(VOXELS_PER_SPHERE * n))))
    target = max(r_min, L / axis)
    if h <= 0:
        nv = int(L // target) if periodic else int(math.ceil(L / target))
        nv = max(1, min(nv, axis))
        vs = L / nv if periodic else target
        if not periodic:
            nv = int(math.ceil(L / vs))
        return nv, vs, K.MAX_DEPTH_CONTINUOUS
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
    out = []
    i, n = 0, rad.size
    while i < n:
        j = i + 1
        lim = rad[i] / ratio
        while j < n and rad[j] >= lim and j - i < chunk:
            j += 1
        out.append((i, j))
        i = j
    return out


def pack_spheres(
    radii: ArrayLike,
    box_edge: float,
    *,
    boundary: Boundary = "walls",
    seed: int = 0,
    resolution: float | None = None,
    max_attempts: int = 1_000_000,
    on_jam: Literal["raise", "stop", "defer"] = "raise",
    tracking: bool = True,
    progress: Callable[[int, int], None] | None = None,
    group_ratio: float = 1.05,
    chunk: int = 200_000,
    threads: int | None = None,
    algorithm: Literal["rsa", "dense", "auto"] = "rsa",
    max_steps: int = 20_000,
    dense_progress: Callable[[float, float], None] | None = None,
) -> Packing:
    """Place spheres largest first at uniformly random non-overlapping positions.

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
    resolution : float, optional
        Lattice spacing of the centres in um (the paper: 1 um); continuous if None.
    max_attempts : int
        Candidates allowed for one sphere before giving up.
    on_jam : {'raise', 'stop', 'defer'}
        ``raise``: :class:`cempack.JammingError` naming the sphere, the number placed and
        the packing fraction reached. ``stop``: return what was placed, ``jammed=True``.
        ``defer``: leave out the rest of a size group that jams and go on with the smaller
        spheres (``jam['deferred']`` lists the left-out input indices; what ``auto`` does
        before the dense algorithm takes the left-out spheres).
    tracking : bool
        Free-region sampling once blind draws keep failing (default). ``False`` is the
        paper's plain redraw loop: same distribution, but it can only give up by
        ``max_attempts``.
    progress : callable, optional
        ``progress(n_done, n_total)`` called between groups of spheres.
    group_ratio, chunk : float, int
        Spheres within a radius ratio ``group_ratio`` (and at most ``chunk`` of them) share
        one free-region list.
    threads : int, optional
        Threads testing candidates in parallel (default: numba's, i.e. ``NUMBA_NUM_THREADS``
        or all cores). The packing is the same for any number of threads.
    algorithm : {'rsa', 'dense', 'auto'}
        ``rsa``: the paper's random sequential placement. ``dense``: FIRE minimisation of
        the overlap energy (:mod:`cempack.packing.dense`) for solid fractions random
        placement cannot reach. ``auto``: the paper's placement while it can proceed, the
        dense algorithm for the rest when it jams (recorded in ``stats``).
    max_steps : int
        Budget of FIRE steps for ``dense``/``auto``.
    dense_progress : callable, optional
        ``dense_progress(fraction, max_overlap)`` during the dense algorithm: the solid
        fraction of the best overlap-free state so far and the largest relative overlap.

    Returns
    -------
    Packing

    Examples
    --------
    >>> p = pack_spheres([5.0] * 20 + [2.0] * 50, 60.0, seed=1)
    >>> p.n, round(p.packing_fraction, 4)
    (70, 0.0562)
    """
    r = np.asarray(radii, dtype=float).ravel()
    L = float(box_edge)
    if not (math.isfinite(L) and L > 0):
        raise CempackError(f"box_edge must be a positive number of um, got {box_edge!r}")
    if r.size == 0:
        raise CempackError("no spheres to place")
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        bad = r[~(np.isfinite(r) & (r > 0))][0]
        raise CempackError(f"radii must be positive numbers, got {bad!r}")
    if boundary not in ("walls", "periodic"):
        raise CempackError(f"boundary must be 'walls' or 'periodic', got {boundary!r}")
    if on_jam not in ("raise", "stop", "defer"):
        raise CempackError(f"on_jam must be 'raise', 'stop' or 'defer', got {on_jam!r}")
    periodic = boundary == "periodic"
    d_max = 2 * float(r.max())
    if not periodic and d_max > L:
        raise CempackError(
            f"the largest sphere (diameter {d_max:g} um) is larger than the box edge {L:g} um"
        )
    if periodic and d_max > L / 2:
        raise CempackError(
            f"a periodic box needs every diameter <= box_edge/2 = {L / 2:g} um; "
            f"the largest is {d_max:g} um"
        )
    h = 0.0
    if resolution is not None:
        h = float(resolution)
        if not (math.isfinite(h) and h > 0):
            raise CempackError(
                f"resolution must be a positive lattice spacing in um, got {resolution!r}"
            )
        if periodic and abs(L / h - round(L / h)) > 1e-9:
            raise CempackError(
                f"a periodic lattice needs box_edge/resolution to be whole, got {L:g}/{h:g}"
            )
        if not periodic and math.ceil(r.max() / h - 1e-9) * h > L - r.max() + 1e-9:
            raise CempackError(
                f"no lattice point of spacing {h:g} um is at least "
                f"{r.max():g} um from every wall of a {L:g} um box"
            )
    if int(max_attempts) < 1:
        raise CempackError(f"max_attempts must be >= 1, got {max_attempts!r}")

    if algorithm not in ("rsa", "dense", "auto"):
        raise CempackError(f"algorithm must be 'rsa', 'dense' or 'auto', got {algorithm!r}")
    if algorithm != "rsa":
        from .dense import pack_dense

        start = None
        if algorithm == "auto":
            start = pack_spheres(
                r,
                L,
                boundary=boundary,
                seed=seed,
                resolution=resolution,
                max_attempts=min(int(max_attempts), AUTO_MAX_ATTEMPTS),
                on_jam="defer",
                tracking=tracking,
                progress=progress,
                threads=threads,
            )
            if not start.jammed:
                return Packing(
                    **{**start.__dict__, "stats": {**start.stats, "algorithm": "auto (rsa only)"}}
                )
        return pack_dense(
            r,
            L,
            boundary=boundary,
            seed=seed,
            resolution=resolution,
            start=start,
            max_steps=max_steps,
            keep_best=on_jam == "stop",
            progress=dense_progress,
            threads=threads,
        )
    order = np.argsort(-r, kind="stable")
    rad = np.ascontiguousarray(r[order])
    n = rad.size
    pos = np.zeros((n, 3))
    band_R, band_cs, band_n, band_off, head = _bands(rad[0], rad[-1], L)
    band_count = np.zeros(band_R.size, dtype=np.int64)
    nxt = np.full(n, -1, dtype=np.int32)
    if tracking:
        nv, vs, depth = _voxels(L, rad[-1], h, periodic, n)
    else:
        nv, vs, depth = 0, 1.0, 0
    vox_t = np.full(max(nv, 1) ** 3 if nv else 1, np.inf, dtype=np.float32)
    state = _seed_state(seed)
    key = _seed_state(seed + 0x5EED)[0]
    counter = np.zeros(1, dtype=np.int64)
    stats = np.zeros(K.N_STATS)
    switch = SWITCH_FAILS if tracking else int(max_attempts) + 1
    n_threads = _thread_count(threads)
    t0 = time.perf_counter()
    placed = 0
    status = K.OK
    first_status, first_fail = K.OK, -1
    deferred: list[tuple[int, int]] = []
    with _numba_threads(n_threads):
        for start, stop in _groups(rad, group_ratio, chunk):
            r_lo = float(rad[stop - 1])
            k, status, nxt_i = K.place_group_blind(
                pos,
                rad,
                start,
                stop,
                r_lo,
                L,
                periodic,
                h,
                band_R,
                band_cs,
                band_n,
                band_off,
                band_count,
                head,
                nxt,
                vox_t,
                nv,
                vs,
                key,
                counter,
                int(max_attempts),
                switch,
                stats,
                BATCH_MAX,
            )
            placed += k
            fail = nxt_i
            if status == K.SWITCH:
                # free-region sampling for the rest of the group
                if nv > 0:
                    k, status = K.place_group_tracked(
                        pos,
                        rad,
                        nxt_i,
                        stop,
                        r_lo,
                        L,
                        periodic,
                        h,
                        band_R,
                        band_cs,
                        band_n,
                        band_off,
                        band_count,
                        head,
                        nxt,
                        vox_t,
                        nv,
                        vs,
                        depth,
                        state,
                        int(max_attempts),
                        stats,
                        SPLIT_AFTER,
                        BATCH_MAX,
                    )
                else:  # no voxel grid fits: sequential blind draws until max_attempts
                    k, status = K.place_group(
                        pos,
                        rad,
                        nxt_i,
                        stop,
                        L,
                        periodic,
                        h,
                        band_R,
                        band_cs,
                        band_n,
                        band_off,
                        band_count,
                        head,
                        nxt,
                        state,
                        int(max_attempts),
                        stats,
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
                status = K.OK
    wall = time.perf_counter() - t0
    st = {
        "attempts": int(stats[K.ST_ATTEMPTS]),
        "attempts_per_sphere": float(stats[K.ST_ATTEMPTS]) / max(placed, 1),
        "tracked_attempts": int(stats[K.ST_TRACKED_ATTEMPTS]),
        "tracked_starts": int(stats[K.ST_TRACKED_STARTS]),
        "tracked_voxels_listed": int(stats[K.ST_TRACKED_ENTRIES]),
        "splits": int(stats[K.ST_SPLITS]),
        "unresolved_volume_um3": float(stats[K.ST_UNRESOLVED_VOLUME]),
        "voxel_size_um": vs if nv else None,
        "n_bands": int(band_R.size),
        "wall_time_s": wall,
        "threads": n_threads,
    }
    keep = np.zeros(n, dtype=bool)
    keep[: first_fail if first_status != K.OK and on_jam != "defer" else n] = True
    for a, b in deferred:
        keep[a:b] = False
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
    )
    if first_status == K.OK:
        return packing
    f = first_fail
    criterion = (
        f"no room left anywhere for radius {rad[f]:g} um (free-region search exhausted)"
        if first_status == K.JAM_NO_ROOM
        else f"{int(max_attempts):,} candidates for one sphere all overlapped (max_attempts)"
    )
    jam = {
        "sphere": int(f),
        "radius_um": float(rad[f]),
        "diameter_um": float(2 * rad[f]),
        "n_placed": int(packing.n),
        "n_requested": int(n),
        "packing_fraction_reached": packing.packing_fraction,
        "requested_packing_fraction": float(np.sum(4 / 3 * np.pi * rad**3) / L**3),
        "criterion": "no_room" if first_status == K.JAM_NO_ROOM else "max_attempts",
        "message": criterion,
    }
    if on_jam == "defer":  # the left-out spheres: those not in packing.index
        jam["deferred_groups"] = [
            {"n": b - a, "diameter_um": [float(2 * rad[b - 1]), float(2 * rad[a])]}
            for a, b in deferred
        ]
    if on_jam == "raise":
        raise JammingError(
            f"placement jammed at spheres of diameter {2 * rad[f]:g} um: {f:,} of "
            f"{n:,} placed, packing fraction {packing.packing_fraction:.4f} of "
            f"{jam['requested_packing_fraction']:.4f} requested; {criterion}"
        )
    return Packing(**{**packing.__dict__, "jammed": True, "jam": jam})
