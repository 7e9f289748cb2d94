"""The paper's placement split into subdomains run as Dask tasks (``algorithm = "split"``;
docs/placement.md, "Split over Dask workers").

The box (walls) is cut into ``parts``\\ :sup:`3` cubic subdomains of edge
:math:`s = L / p \\ge d_{max}`. Size groups are placed largest first, as in
:func:`~cempack.simulation.packing.rsa.pack_rsa`; the spheres of a group are dealt to the
subdomains at random in proportion to the volume where their centres may go, and the
subdomains place their shares in eight colour phases (the parity of the subdomain's index on
each axis). Two subdomains of one colour are at least one subdomain apart, :math:`s \\ge
d_{max} \\ge r_i + r_j`, so no sphere placed in one can touch a sphere placed at the same time
in the other: the tasks of one phase are independent, and the overlap test against the
spheres of the neighbouring subdomains (the ghosts, those within reach) is exact. Spheres a
subdomain cannot place in ``max_attempts`` draws are dealt again to the subdomains that have
not failed a sphere of the group (up to :data:`ROUNDS` deals) before the group counts as
jammed.

The ensemble is not exactly the sequential one: within a group a sphere lands in a subdomain
in proportion to the volume of the subdomain, not to its free volume, and the colour phases
order the placement in space. Groups span a radius ratio of ``group_ratio`` (1.05), so
within a group this changes where spheres go, not which sizes go first. Positions of the
spheres live in the tasks' results on the workers; only the final packing is gathered.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import CempackError, JammingError
from . import _split_kernels as SK
from .core import Packing, check_choice, check_spheres, linked_grid, numba_threads
from .registry import Cost, Option
from .rsa import _groups, check_lattice

__all__ = ["pack_split", "OPTIONS", "COST", "ROUNDS"]

#: Options of :func:`pack_split` beyond those of every algorithm.
OPTIONS = (
    Option("parts", "int", minimum=2, description="subdomains per axis"),
    Option("scheduler", "str", description="'serial', 'local' or a tcp:// Dask scheduler"),
    Option("workers", "int", minimum=1, description="workers of a local cluster"),
    Option("resolution", "float", positive=True, description="lattice of the centres (um)"),
    Option("max_attempts", "int", minimum=1, description="candidates for one sphere"),
    Option("group_ratio", "float", minimum=1.0, description="radius ratio of a size group"),
)
#: Deals of a group's spheres at most: those a subdomain could not place are dealt again to
#: the subdomains that have not yet failed a sphere of the group.
ROUNDS = 8
#: The colour phases: the parity of a subdomain's index on each axis.
COLOURS = tuple(itertools.product((0, 1), repeat=3))


def _own(pos=None, rad=None, idx=None) -> dict[str, NDArray]:
    """The spheres a subdomain holds (global coordinates, sorted-radius indices)."""
    return {
        "pos": np.empty((0, 3)) if pos is None else pos,
        "rad": np.empty(0) if rad is None else rad,
        "idx": np.empty(0, dtype=np.int64) if idx is None else idx,
    }


def _windows(rad, lo, hi, L, h):
    """Per sphere and axis the centres it may take in the subdomain [lo, hi) of a box with
    walls: continuous ``[a, b)`` or lattice indices ``a..b`` (global)."""
    r = rad[:, None]
    a = np.maximum(lo[None, :], r)
    top = L - r  # a centre at least r from the far wall
    if h <= 0.0:
        return a, np.minimum(hi[None, :], top)
    ka = np.ceil(a / h - 1e-9)
    kb = np.floor(top / h + 1e-9) * np.ones_like(a)
    inner = hi < L  # an inner face: the lattice points below it
    kb[:, inner] = np.minimum(kb[:, inner], np.ceil(hi[inner] / h - 1e-9) - 1.0)
    return ka, kb


def subdomain_task(own: dict, neighbours: list[dict], job: dict) -> dict:
    """Place ``job['rad']`` in one subdomain around its own spheres and the ghosts of its
    ``neighbours`` (:func:`~._split_kernels.place_in_window`); the subdomain's spheres after,
    with the spheres it left (``unplaced``) and the candidates drawn.

    Parameters
    ----------
    own : dict
        The subdomain's spheres (``pos``, ``rad``, ``idx``).
    neighbours : list of dict
        The spheres of the adjacent subdomains near their faces (:func:`shell`).
    job : dict
        ``rad``, ``idx`` (to place, largest first), ``lo``, ``hi`` (the subdomain), ``L``,
        ``h`` (lattice or 0), ``r_max`` (largest radius of the packing), ``state`` (the
        splitmix64 seed) and ``max_attempts``.

    Returns
    -------
    dict
    """
    lo, hi, L, h = job["lo"], job["hi"], job["L"], job["h"]
    rad_new = job["rad"]
    reach = float(rad_new.max()) + job["r_max"]
    parts = [own] + list(neighbours)
    gp = np.concatenate([p["pos"] for p in parts])
    gr = np.concatenate([p["rad"] for p in parts])
    near = np.all((gp >= lo - reach) & (gp <= hi + reach), axis=1)
    gp, gr = gp[near], gr[near]
    origin = lo - reach
    if h > 0.0:
        origin = np.floor(origin / h) * h
    a, b = _windows(rad_new, lo, hi, L, h)
    if h > 0.0:  # local lattice indices
        a, b = a - np.round(origin / h), b - np.round(origin / h)
    else:
        a, b = a - origin, b - origin
    m = gr.size
    pos = np.concatenate([gp - origin, np.zeros((rad_new.size, 3))])
    rad = np.ascontiguousarray(np.concatenate([gr, rad_new]))
    edge = float(np.max(hi - origin) + reach + max(h, 0.0))
    grid = linked_grid(float(max(job["r_max"], rad.max())), float(rad.min()), edge, rad.size)
    SK.register(pos, rad, m, grid)
    state = job["state"].copy()
    with numba_threads(1):
        _, drawn = SK.place_in_window(
            pos, rad, m, np.ascontiguousarray(a), np.ascontiguousarray(b), float(h), grid, edge,
            state, int(job["max_attempts"]),
        )  # fmt: skip
    new = pos[m:] + origin
    ok = np.isfinite(new[:, 0])
    out = _own(
        np.concatenate([own["pos"], new[ok]]),
        np.concatenate([own["rad"], rad_new[ok]]),
        np.concatenate([own["idx"], job["idx"][ok]]),
    )
    out["unplaced"] = job["idx"][~ok]
    out["drawn"] = int(drawn)
    return out


def shell(state: dict, lo: NDArray, hi: NDArray, reach: float) -> dict:
    """The spheres of a subdomain [lo, hi) whose centres lie within ``reach`` of its faces:
    all that a neighbouring task can need of it while no sphere is larger than
    ``reach - r_max`` (computed where ``state`` lives, so that only these travel).

    Parameters
    ----------
    state : dict
        The subdomain's spheres (``pos``, ``rad``, ``idx``).
    lo, hi : ndarray (3,)
        The subdomain.
    reach : float
        Largest centre distance that can still overlap (um).

    Returns
    -------
    dict
    """
    x = state["pos"]
    near = np.any((x - lo < reach) | (hi - x < reach), axis=1)
    return _own(x[near], state["rad"][near], state["idx"][near])


def _meta(result: dict) -> tuple[NDArray, int]:
    return result["unplaced"], result["drawn"]


class _Runner:
    """Runs subdomain tasks in this process (``serial``) or as Dask futures."""

    def __init__(self, scheduler: str, workers: int | None):
        self.client = self.cluster = None
        if scheduler == "serial":
            return
        from ..._dask import dask_client

        if scheduler == "local":
            self.client, self.cluster = dask_client(None, workers or 2)
        elif scheduler.startswith("tcp://"):
            self.client, self.cluster = dask_client(scheduler, None)
        else:
            raise CempackError(
                f"scheduler must be 'serial', 'local' or tcp://host:port, got {scheduler!r}"
            )

    def submit(self, own, neighbours, job):
        if self.client is None:
            return subdomain_task(own, neighbours, job)
        return self.client.submit(subdomain_task, own, neighbours, job, pure=False)

    def shell(self, state, lo, hi, reach):
        if self.client is None:
            return shell(state, lo, hi, reach)
        return self.client.submit(shell, state, lo, hi, reach, pure=False)

    def metas(self, futures):
        if self.client is None:
            return [_meta(f) for f in futures]
        return self.client.gather([self.client.submit(_meta, f) for f in futures])

    def gather(self, futures):
        return futures if self.client is None else self.client.gather(futures)

    def close(self):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _allowed_volume(r, lo, hi, L, h):
    """Volume (continuous) or lattice points where a centre of radius ``r`` may go in each
    subdomain: the weights of the deal."""
    w = np.empty(lo.shape[0])
    for ci in range(lo.shape[0]):
        a, b = _windows(np.array([r]), lo[ci], hi[ci], L, h)
        span = (b - a) if h <= 0.0 else (b - a + 1.0)
        w[ci] = np.prod(np.clip(span, 0.0, None))
    return w


def pack_split(
    radii: ArrayLike,
    box_edge: float,
    *,
    boundary: Literal["walls"] = "walls",
    seed: int = 0,
    on_jam: Literal["raise", "stop", "defer"] = "raise",
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    parts: int = 2,
    scheduler: str = "local",
    workers: int | None = None,
    resolution: float | None = None,
    max_attempts: int = 100_000,
    group_ratio: float = 1.05,
) -> Packing:
    """Place spheres largest first in ``parts``\\ :sup:`3` subdomains run as Dask tasks.

    Parameters
    ----------
    radii : array_like
        Sphere radii in um.
    box_edge : float
        Edge of the cube in um.
    boundary : {'walls'}
        Walls only: each centre at least its radius from every face.
    seed : int
        Seed; same seed, same packing, whatever the number of workers.
    on_jam : {'raise', 'stop', 'defer'}
        When a group keeps spheres no subdomain could place: raise
        :class:`cempack.JammingError`, stop there (``jammed=True``), or leave them out and
        go on with the smaller spheres.
    threads : int, optional
        Unused (each task runs on one thread); accepted as for every algorithm.
    progress : callable, optional
        ``progress(n_done, n_total)`` after each size group.
    parts : int
        Subdomains per axis (>= 2); their edge ``box_edge / parts`` must be at least the
        largest diameter.
    scheduler : str
        ``'local'`` (a LocalCluster of ``workers`` processes on 127.0.0.1), ``'serial'``
        (in this process, the same packing) or ``tcp://host:port`` of a running scheduler.
    workers : int, optional
        Worker processes of the local cluster (default 2).
    resolution : float, optional
        Lattice spacing of the centres in um; continuous if None.
    max_attempts : int
        Candidates one sphere may use in one subdomain before it is dealt again.
    group_ratio : float
        Spheres within this radius ratio form one group.

    Returns
    -------
    Packing
    """
    del threads
    r, L, periodic = check_spheres(radii, box_edge, boundary)
    check_choice("on_jam", on_jam, ("raise", "stop", "defer"))
    if periodic:
        raise CempackError("algorithm 'split' places in a box with walls, not a periodic one")
    p = int(parts)
    if p < 2:
        raise CempackError(f"parts must be at least 2, got {parts!r}")
    if L / p < 2.0 * float(r.max()) - 1e-9:
        raise CempackError(
            f"parts = {p} gives subdomains of {L / p:g} um, smaller than the largest "
            f"diameter {2 * r.max():g} um; use parts <= {int(L // (2 * r.max()))}"
        )
    h = check_lattice(resolution, float(r.max()), L, False)
    order = np.argsort(-r, kind="stable")
    rs = r[order]
    t0 = time.perf_counter()
    runner = _Runner(str(scheduler), workers)
    try:
        state, leftover, drawn = _place(rs, (L, h, p), (seed, max_attempts, group_ratio),
                                        on_jam, runner, progress)  # fmt: skip
        done = runner.gather(list(state.values()))
    finally:
        runner.close()
    pos = np.concatenate([d["pos"] for d in done])
    idx = np.concatenate([d["idx"] for d in done])
    srt = np.argsort(idx)
    pos, idx = pos[srt], idx[srt]
    stats = {
        "algorithm": "split",
        "parts": p,
        "tasks": int(drawn[1]),
        "attempts": int(drawn[0]),
        "attempts_per_sphere": drawn[0] / max(idx.size, 1),
        "wall_time_s": time.perf_counter() - t0,
        "scheduler": "serial" if runner.client is None else str(scheduler),
    }
    packing = Packing(
        positions=pos, radii=rs[idx], index=order[idx].astype(np.int64), box_edge=L,
        boundary="walls", resolution=None if resolution is None else h, seed=int(seed),
        n_requested=int(r.size), stats=stats,
    )  # fmt: skip
    if not leftover:
        return packing
    return _jam(packing, rs, leftover, on_jam)


def _jam(packing: Packing, rs: NDArray, leftover: list[NDArray], on_jam: str) -> Packing:
    left = np.concatenate(leftover)
    first = int(left.min())
    jam = {
        "sphere": first,
        "radius_um": float(rs[first]),
        "diameter_um": float(2 * rs[first]),
        "n_placed": packing.n,
        "n_requested": packing.n_requested,
        "packing_fraction_reached": packing.packing_fraction,
        "criterion": "max_attempts",
        "proven": False,
        "message": f"{left.size:,} spheres found no room in up to {ROUNDS} deals to the subdomains",
    }
    if on_jam == "raise":
        raise JammingError(
            f"split placement jammed at spheres of diameter {jam['diameter_um']:g} um: "
            f"{packing.n:,} of {packing.n_requested:,} placed; {jam['message']}"
        )
    from dataclasses import replace

    return replace(packing, jammed=True, jam=jam)


def _place(rs, geometry, how, on_jam, runner, progress) -> tuple[dict, list, tuple]:
    """The groups of the sorted radii ``rs``, colour phase by colour phase: the subdomains'
    final states, the sphere indices left out, and (candidates drawn, tasks run)."""
    L, h, p = geometry
    seed, max_attempts, group_ratio = how
    s = L / p
    cells = list(itertools.product(range(p), repeat=3))
    lo = np.array(cells, dtype=float) * s
    hi = lo + s
    hi[np.isclose(hi, L)] = L
    state: dict[tuple, Any] = {c: _own() for c in cells}
    shells: dict[tuple, Any] = {c: _own() for c in cells}  # what neighbours see of each
    r_max = float(rs[0])
    leftover: list[NDArray] = []
    drawn = [0, 0]
    # the share of a subdomain's draws that fitted when it last placed spheres: an estimate
    # of the free share of its volume, so that a deal follows the free volume
    free = np.ones(len(cells))
    for g, (a, b) in enumerate(_groups(rs, group_ratio, 1 << 62)):
        pending = np.arange(a, b)
        full = np.zeros(len(cells), dtype=bool)  # left a sphere of this group: no more of it
        for rnd in range(ROUNDS):
            w = _allowed_volume(float(rs[pending].mean()), lo, hi, L, h) * free
            w[full] = 0.0
            if not w.sum() > 0:
                break
            rng = np.random.default_rng([int(seed), g, rnd])
            where = rng.choice(len(cells), size=pending.size, p=w / w.sum())
            missed = []
            for colour in COLOURS:
                futures, ids = [], []
                for ci, c in enumerate(cells):
                    if tuple(v % 2 for v in c) != colour:
                        continue
                    mine = pending[where == ci]
                    if mine.size == 0:
                        continue
                    nbrs = [shells[n] for n in _adjacent(c, p)]
                    job = {
                        "rad": rs[mine], "idx": mine, "lo": lo[ci], "hi": hi[ci], "L": L,
                        "h": h, "r_max": r_max, "max_attempts": max_attempts,
                        "state": np.random.SeedSequence([int(seed), g, rnd, ci]).generate_state(
                            1, dtype=np.uint64
                        ),
                    }  # fmt: skip
                    futures.append(runner.submit(state[c], nbrs, job))
                    ids.append(ci)
                reach = float(rs[a]) + r_max  # no sphere to come is larger than rs[a]
                for ci, f in zip(ids, futures, strict=True):
                    state[cells[ci]] = f
                    shells[cells[ci]] = runner.shell(f, lo[ci], hi[ci], reach)
                for ci, (un, k) in zip(ids, runner.metas(futures), strict=True):
                    missed.append(un)
                    full[ci] |= un.size > 0
                    drawn[0] += k
                    free[ci] = max(int((where == ci).sum()) - un.size, 0.5) / max(k, 1)
                drawn[1] += len(futures)
            pending = np.concatenate(missed) if missed else np.empty(0, dtype=np.int64)
            if pending.size == 0:
                break
        if progress is not None:
            progress(int(b), int(rs.size))
        if pending.size:
            leftover.append(pending)
            if on_jam != "defer":
                break
    return state, leftover, tuple(drawn)


def _adjacent(c: tuple, p: int) -> list[tuple]:
    """The up to 26 subdomains next to ``c`` (no wrap: walls)."""
    out = []
    for d in itertools.product((-1, 0, 1), repeat=3):
        n = tuple(ci + di for ci, di in zip(c, d, strict=True))
        if n != c and all(0 <= v < p for v in n):
            out.append(n)
    return out


#: Per particle as :func:`~cempack.simulation.packing.rsa.pack_rsa` on the client's side
#: (the gathered packing); the rate is that of one worker without exclusion voxels.
COST = Cost(bytes_per_particle=120, particles_per_second=2e4, base_bytes=2.1e8)
