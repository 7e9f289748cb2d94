"""What every packing algorithm shares: the :class:`Packing` result, checks of the input,
the size bands of the neighbour grids, seeds and the numba thread count.

An algorithm (:mod:`cempack.simulation.packing.rsa`, :mod:`cempack.simulation.packing.dense`, or
one registered
from outside, :func:`cempack.simulation.packing.register_algorithm`) takes radii and a box, checks
them with :func:`check_spheres`, and returns a :class:`Packing`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Literal

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._docs import shared
from ...errors import CempackError
from ._locality import LinkedGrid

__all__ = [
    "Packing",
    "Boundary",
    "check_spheres",
    "check_inclusions",
    "paste_volume",
    "check_choice",
    "band_table",
    "linked_grid",
    "thread_count",
    "numba_threads",
    "seed_state",
    "MAX_GRID_AXIS",
]

Boundary = Literal["walls", "periodic"]

#: Cap on cells per axis of one band grid (memory bound).
MAX_GRID_AXIS = 256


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
        Index of each placed sphere in the radii given to the algorithm.
    box_edge : float
        Edge of the cubic container (um).
    boundary : {'walls', 'periodic'}
        ``walls``: every sphere inside the cube; ``periodic``: minimum-image distances.
    resolution : float or None
        Lattice spacing of the centres (um), None for continuous positions.
    seed : int
        Seed of the algorithm's random streams.
    n_requested : int
        Number of spheres asked for.
    jammed : bool
        True if not every sphere could be placed at its radius (only with ``on_jam='stop'``
        or ``'defer'``).
    jam : dict or None
        What stopped the placement: sphere, radius, criterion, fraction reached.
    stats : dict
        The algorithm's record of its work (attempts, steps, seconds, threads).
    inclusions : ndarray (M, 4) or None
        Fixed spheres placed before the grains, rows (x, y, z, r) in um: aggregate grains
        the paste packs around (docs/spacing.md, "Profiles around an aggregate"). They are
        not in ``positions``; the grains' packing fraction is taken over the volume they
        leave.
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
    inclusions: NDArray[np.float64] | None = None

    @property
    def n(self) -> int:
        """Number of placed spheres."""
        return int(self.radii.size)

    @property
    def paste_volume(self) -> float:
        """Volume the grains may fill (um3): L^3 less the inclusions' volume."""
        return paste_volume(self.box_edge, self.inclusions)

    @property
    def packing_fraction(self) -> float:
        """Solid volume fraction of the paste, sum(4/3 pi r^3) / (L^3 - V_inclusions)."""
        return float(np.sum(4.0 / 3.0 * np.pi * self.radii**3) / self.paste_volume)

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
            "inclusions": None if self.inclusions is None else self.inclusions.tolist(),
        }


def paste_volume(box_edge: float, inclusions: ArrayLike | None) -> float:
    """The cube's volume less that of the inclusions (rows x, y, z, r; um3).

    Parameters
    ----------
    box_edge : float
        Edge of the cube (um).
    inclusions : array_like (M, 4) or None
        The inclusions (:func:`check_inclusions`), None for none.
    """
    v = float(box_edge) ** 3
    if inclusions is None:
        return v
    r = np.asarray(inclusions, dtype=float).reshape(-1, 4)[:, 3]
    return v - float(np.sum(4.0 / 3.0 * np.pi * r**3))


def check_inclusions(
    inclusions: ArrayLike | None, box_edge: float, periodic: bool, r_max: float
) -> NDArray[np.float64] | None:
    """Fixed spheres (rows x, y, z, r in um) checked: inside the box, apart, larger than
    every grain.

    Parameters
    ----------
    inclusions : array_like (M, 4) or None
        Centres and radii (um); None or empty for none.
    box_edge : float
        Edge of the cube (um).
    periodic : bool
        Periodic box (centres in [0, L), diameters <= L/2) or walls (each inside the cube).
    r_max : float
        Largest radius of the grains: an inclusion is placed before them, so it may not be
        smaller.

    Returns
    -------
    ndarray (M, 4) or None
    """
    if inclusions is None:
        return None
    a = np.asarray(inclusions, dtype=float)
    if a.size == 0:
        return None
    if a.ndim != 2 or a.shape[1] != 4:
        raise CempackError(f"inclusions must be rows (x, y, z, r) in um, got shape {a.shape}")
    L = float(box_edge)
    for k, (x, y, z, r) in enumerate(a):
        name = f"inclusion {k + 1} (centre {x:g}, {y:g}, {z:g} um, radius {r:g} um)"
        if not (np.isfinite([x, y, z, r]).all() and r > 0):
            raise CempackError(f"{name}: centre and radius must be finite, the radius positive")
        if r < r_max:
            raise CempackError(
                f"{name}: an inclusion must be at least as large as every grain "
                f"(the largest has radius {r_max:g} um)"
            )
        lo, hi = (0.0, L) if periodic else (r, L - r)
        if periodic and 2 * r > L / 2:
            raise CempackError(f"{name}: a periodic box needs its diameter <= {L / 2:g} um")
        if min(x, y, z) < lo or max(x, y, z) > hi or (periodic and max(x, y, z) >= L):
            raise CempackError(f"{name} does not lie inside the {L:g} um box")
    c, r = a[:, :3], a[:, 3]
    for i in range(len(a)):
        d = c[i + 1 :] - c[i]
        if periodic:
            d -= L * np.round(d / L)
        dist = np.sqrt((d**2).sum(axis=1))
        bad = np.flatnonzero(dist < r[i] + r[i + 1 :])
        if bad.size:
            raise CempackError(f"inclusions {i + 1} and {i + 2 + int(bad[0])} overlap")
    if paste_volume(L, a) <= 0:
        raise CempackError("the inclusions leave no volume for the paste")
    return np.ascontiguousarray(a)


def check_choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``, else a :class:`CempackError` naming ``name``.

    Parameters
    ----------
    name : str
        The option's name, for the message.
    value : object
        The value given.
    allowed : tuple of str
        The values the option takes.

    Returns
    -------
    str
        ``value``.
    """
    if value not in allowed:
        choices = ", ".join(repr(a) for a in allowed)
        raise CempackError(f"{name} must be one of {choices}, got {value!r}")
    return value


def check_spheres(
    radii: ArrayLike, box_edge: float, boundary: str
) -> tuple[NDArray[np.float64], float, bool]:
    """Check radii, box and boundary as every algorithm needs them.

    Parameters
    ----------
    radii : array_like
        Sphere radii (um): positive and finite.
    box_edge : float
        Edge of the cube (um): positive and finite, at least the largest diameter (walls) or
        twice it (periodic, so that the minimum image is unique).
    boundary : {'walls', 'periodic'}
        The container's boundary.

    Returns
    -------
    radii : ndarray
        The radii as a flat float array.
    box_edge : float
    periodic : bool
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
    check_choice("boundary", boundary, ("walls", "periodic"))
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
    return r, L, periodic


@shared
def band_table(r_max: float, r_min: float, L: float) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Size bands (radii within a factor 2) and their uniform grids in a box of edge L.

    Band ``b`` holds radii in ``(R_b / 2, R_b]``, ``R_b = r_max / 2**b``, down to ``r_min``;
    its grid has cells at least ``2 R_b`` wide, at most :data:`MAX_GRID_AXIS` per axis
    (docs/placement.md, "Neighbour search").

    Parameters
    ----------
    %(band_range)s

    Returns
    -------
    band_R, band_cs, band_n, band_off : ndarray
        Band radii (um), cell sizes (um), cells per axis, offset of each band's first cell.
    """
    n_bands = max(1, int(math.floor(math.log2(r_max / r_min))) + 1)
    band_R = r_max / 2.0 ** np.arange(n_bands)
    band_n = np.maximum(1, np.minimum(MAX_GRID_AXIS, np.floor(L / (2 * band_R)))).astype(np.int64)
    band_cs = L / band_n
    band_off = np.concatenate([[0], np.cumsum(band_n**3)[:-1]]).astype(np.int64)
    return band_R, band_cs, band_n, band_off


@shared
def linked_grid(r_max: float, r_min: float, L: float, n: int) -> LinkedGrid:
    """An empty :class:`~cempack.simulation.packing._locality.LinkedGrid` for ``n`` spheres with
    radii in ``[r_min, r_max]`` (um) in a box of edge ``L`` (um), bands as :func:`band_table`.

    Parameters
    ----------
    %(band_range)s
    n : int
        Number of spheres.
    """
    band_R, band_cs, band_n, band_off = band_table(r_max, r_min, L)
    return LinkedGrid(
        band_R,
        band_cs,
        band_n,
        band_off,
        np.zeros(band_R.size, dtype=np.int64),
        np.full(int(np.sum(band_n**3)), -1, dtype=np.int32),
        np.full(n, -1, dtype=np.int32),
    )


#: Arrays above this many bytes are filled by several threads (:func:`full_parallel`).
PARALLEL_FILL_BYTES = 16 * 2**20


def full_parallel(size: int, value: float, dtype: Any, threads: int) -> NDArray:
    """``numpy.full(size, value, dtype)``, filled by ``threads`` threads when large.

    Writing fresh memory the first time costs a page fault per page, and on a virtual
    machine that can cost more than the write itself: the 0.5 GB voxel array of a 2e6-sphere
    paste took 1.2-4.4 s to fill on one thread here, 0.7 s on two. numpy's fill releases
    the GIL, so plain threads share the faults.

    Parameters
    ----------
    size : int
        Number of elements.
    value : float
        Fill value.
    dtype : numpy dtype
        Element type.
    threads : int
        Threads to fill with (one below :data:`PARALLEL_FILL_BYTES`).

    Returns
    -------
    ndarray

    Examples
    --------
    >>> full_parallel(5, 2.5, np.float32, 2)
    array([2.5, 2.5, 2.5, 2.5, 2.5], dtype=float32)
    """
    a = np.empty(int(size), dtype=dtype)
    if threads <= 1 or a.nbytes < PARALLEL_FILL_BYTES:
        a.fill(value)
        return a
    from concurrent.futures import ThreadPoolExecutor

    cuts = np.linspace(0, a.size, 8 * threads + 1).astype(np.int64)
    with ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(lambda k: a[cuts[k] : cuts[k + 1]].fill(value), range(cuts.size - 1)))
    return a


def thread_count(threads: int | None) -> int:
    """numba threads to use: ``threads``, or if None numba's current number, at most the
    CPUs this process may run on (:func:`cempack.limits.available_cpus`: a container or
    ``taskset`` limit is kept to, instead of overcommitting the cores it was given).

    Parameters
    ----------
    threads : int or None
        Between 1 and ``NUMBA_NUM_THREADS``.

    Returns
    -------
    int
    """
    from ...limits import available_cpus

    n = min(nb.get_num_threads(), available_cpus()) if threads is None else int(threads)
    if not 1 <= n <= nb.config.NUMBA_NUM_THREADS:
        raise CempackError(f"threads must be in 1..{nb.config.NUMBA_NUM_THREADS}, got {threads!r}")
    return n


@contextmanager
def numba_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` numba threads, then restore the number there was.

    Parameters
    ----------
    n : int
        Threads for the block (checked by :func:`thread_count`).
    """
    prev = nb.get_num_threads()
    nb.set_num_threads(n)
    try:
        yield
    finally:
        nb.set_num_threads(prev)


#: With ``threads=None``, computations on at least this many spheres check every
#: RECHECK_S seconds how many CPUs other processes keep busy, and run on the rest
#: (:class:`ThreadGovernor`): sharing two cores with one other job, the paste M_C28_0.60 at
#: d_min 3 um placed in 120 s on two spinning threads, 41 s on one.
ADAPT_MIN_SPHERES, RECHECK_S = 100_000, 0.5


class ThreadGovernor:
    """numba threads for a long computation, re-chosen from the CPUs other processes leave
    free (:class:`cempack.limits.CpuMeter`), for ``threads=None`` and at least
    :data:`ADAPT_MIN_SPHERES` spheres; otherwise it keeps ``n_threads``.

    Call :meth:`check` where the thread count may change (between kernel calls); the
    computations using it give the same result for any number of threads.

    Parameters
    ----------
    threads : int or None
        The count asked for (None: adapt).
    n_spheres : int
        Spheres of the computation.
    n_threads : int
        Threads wanted (:func:`thread_count`), the most it uses.

    Attributes
    ----------
    now, fewest : int
        The thread count set now, and the fewest set so far.

    Examples
    --------
    >>> g = ThreadGovernor(2, 10, 2)
    >>> g.check(), g.now, g.fewest
    (False, 2, 2)
    """

    def __init__(self, threads: int | None, n_spheres: int, n_threads: int) -> None:
        from ...limits import CpuMeter

        self.wanted = self.now = self.fewest = n_threads
        adapt = threads is None and n_spheres >= ADAPT_MIN_SPHERES
        self._meter = CpuMeter() if adapt else None
        self._next = time.perf_counter() + RECHECK_S

    def check(self) -> bool:
        """At most every :data:`RECHECK_S` s: set numba's thread count to the CPUs left free
        (at most the count wanted, at least one). Returns True when it changed."""
        if self._meter is None or time.perf_counter() < self._next:
            return False
        self._next = time.perf_counter() + RECHECK_S
        k = self._meter.free_cpus(self.wanted)
        if k == self.now:
            return False
        nb.set_num_threads(k)
        self.now, self.fewest = k, min(self.fewest, k)
        return True


def seed_state(seed: int) -> NDArray[np.uint64]:
    """A one-word splitmix64 state derived from ``seed`` by :class:`numpy.random.SeedSequence`.

    Parameters
    ----------
    seed : int
        Non-negative seed.

    Returns
    -------
    ndarray of uint64, shape (1,)
    """
    ss = np.random.SeedSequence(int(seed))
    return ss.generate_state(1, dtype=np.uint64).copy()
