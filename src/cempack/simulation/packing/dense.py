"""Dense packing: soft-sphere energy minimisation (FIRE) of the exact particle list.

Random sequential placement (the paper's method) cannot go beyond its saturation: 0.384 for
equal spheres, more for wide PSDs but below real pastes for a fine ``d_min``. This algorithm
packs a given list of spheres, with their exact radii, at solid fractions random placement
cannot reach:

1. start from a random sequential placement of the spheres shrunk by a factor ``s0`` (so that
   it succeeds easily: solid fraction 0.25), or, in ``auto`` mode, from the paper's placement
   of every sphere it could place, each left-out sphere at the best of 16 uniform
   candidates (largest clearance; it still overlaps);
2. give every sphere its radius inflated by :math:`1 + \\epsilon` (:data:`EPS`) and minimise
   the overlap energy

   .. math:: E = \\sum_{i<j} \\tfrac12 \\min(r_i, r_j)^2\\, \\max(0, r_i + r_j - d_{ij})^2

   with FIRE (Bitzek et al., Phys. Rev. Lett. 97, 170201, 2006; the 2.0 variant of
   Guénolé et al., Comput. Mater. Sci. 175, 109584, 2020), masses :math:`r_i^2`
   (:mod:`cempack.simulation.packing._fire_kernels`), until every overlap is below
   :math:`\\epsilon/2` of its contact distance. That leaves the exact radii strictly apart
   (:math:`d > (r_i + r_j)(1 + \\epsilon)(1 - \\epsilon/2) > r_i + r_j`); an independent check
   (:func:`cempack.simulation.packing.verify_packing`) confirms it at the end.

Below jamming the minimum of :math:`E` is zero, and FIRE reaches it in a few hundred to a few
thousand steps; at and above jamming it cannot, and the run stops (no radii are ever changed
silently). Walls are hard (centres kept at least their radius from each face). Every
configuration met gives an overlap-free packing once all radii are scaled by
:math:`s^* = \\min d_{ij} / (r_i + r_j)`; the best such packing is the "fraction
reached" of the error, and what ``on_jam="stop"`` returns (radii scaled, flagged ``jammed``).

Why this algorithm (measured, 2-core machine; docs/dense.md): the earlier candidate, growth
with Gauss-Seidel overlap removal weighted by volume, stalled at 0.62 for a 70/30 binary
mixture of size ratio 10 because the coarse spheres hardly moved; FIRE with inertia and
stiffness-per-mass independent of size packs the same mixture at 0.81, and equal spheres at
0.64 (random close packing), bisecting the radius scale from an unreachable target.

Examples
--------
>>> import numpy as np
>>> from cempack.simulation.packing import pack_spheres, verify_packing
>>> radii = np.full(500, 0.5)
>>> L = (500 * 4 / 3 * np.pi * 0.5**3 / 0.60) ** (1 / 3)  # solid fraction 0.60
>>> p = pack_spheres(radii, L, boundary="periodic", algorithm="dense", seed=1)
>>> round(p.packing_fraction, 2), verify_packing(p.positions, p.radii, L, "periodic").ok
(0.6, True)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._docs import shared
from ...errors import CempackError, JammingError
from . import _fire_kernels as FK
from .core import (
    Boundary,
    Packing,
    ThreadGovernor,
    check_choice,
    check_spheres,
    linked_grid,
    numba_threads,
    thread_count,
)
from .fire import SKIN, _Fire
from .registry import Cost, Option
from .relax import NEAR_CONTACT_GAP
from .rsa import pack_rsa, voxel_bytes
from .verify import contact_network

__all__ = ["pack_dense", "OPTIONS"]

#: Options :func:`pack_dense` takes beyond those of every algorithm (see
#: :func:`cempack.simulation.packing.pack_spheres`).
OPTIONS = (Option("max_steps", "int", minimum=1, description="budget of FIRE steps"),)
#: Memory of the FIRE arrays and neighbour lists, about three times the placement's per
#: particle (docs/performance.md; the voxels of a start by random placement counted too), and
#: a rough rate on 2 cores.
COST = Cost(bytes_per_particle=1800, particles_per_second=3e4, extra_bytes=voxel_bytes)
#: Default budget of FIRE steps (a target that is reached takes hundreds to a few thousand;
#: finding the jamming point of 1000-4000 spheres 15,000-30,000).
MAX_STEPS = 200_000
#: Relative gap counted as a contact in the jammed state's contact network
#: (:func:`cempack.simulation.packing.verify.contact_network`): the jamming point is bracketed to
#: 1e-4
#: in radius and the last jammed state overlaps by up to about 3e-4.
CONTACT_GAP = 1e-3

#: Relative inflation of the radii during minimisation (the safety margin of exactness).
EPS = 1e-4
#: ``auto``: uniform candidates per left-out sphere; it starts at the one with most room.
N_CANDIDATES = 16
#: ``auto``: left-out spheres whose candidates are tested in parallel at a time (2e6-sphere
#: paste, 145,019 left out: 64 / 128 / 256 / 2048 -> 3.2-3.7 / 3.3 / 3.6-4.2 / 10.3 s; a batch
#: checks its own earlier spheres one by one).
BEST_OF_BATCH = 128


def _exact_check(
    p: NDArray, r: NDArray, L: float, periodic: bool, near: float | None = None
) -> tuple[int, float | None]:
    """Spheres that overlap another (d^2 < (r_i + r_j)^2, in floating point, no tolerance)
    or cross a wall, on a fresh neighbour list of the final positions.

    With ``near``, also the share of spheres within a relative gap ``near`` of another
    (d < (r_i + r_j)(1 + near)) or of a wall (centre closer than r_i (1 + 2 near)), as
    :func:`cempack.simulation.packing.verify.contact_network` counts them: the list is then built
    for the radii x (1 + near), so that it holds the pairs of both questions. Returns (spheres
    that fail, the near share or None)."""
    if r.size == 0:
        return 0, None if near is None else 0.0
    grow = 1.0 + (near or 0.0)
    f = _Fire(p, r * grow, L, periodic, skin=1e-3 * SKIN)  # a short list: no motion to come
    share = None
    if near is not None:
        f.evaluate()
        close = f.rel > 0.0
        if not periodic:
            lim = (r * (1 + 2 * near))[f.idx, None]
            close |= np.any((f.pos < lim) | (f.pos > L - lim), axis=1)
        share = float(close.mean())
        f.rad = r[f.idx]  # the same list, the exact radii
        f.fresh = True
    f.evaluate()
    bad = f.rel > 0.0
    if not periodic:
        bad |= np.any((f.pos < f.rad[:, None]) | (f.pos > L - f.rad[:, None]), axis=1)
    return int(np.count_nonzero(bad)), share


def _start_positions(rad, order, L, boundary, seed, threads, n_threads, start):
    """Where the FIRE minimisation starts, for ``rad`` sorted largest first: a random
    placement of the spheres shrunk to a solid fraction it reaches easily, or (``auto``) the
    spheres of ``start`` where it put them and the others at the best of
    :data:`N_CANDIDATES` uniform candidates. Returns (positions, shrink factor of the
    random start, spheres placed by ``start``)."""
    n = rad.size
    periodic = boundary == "periodic"
    target = float(np.sum(4 / 3 * np.pi * rad**3) / L**3)
    pos = np.empty((n, 3))
    if start is None:
        # a random placement of the shrunk spheres at a solid fraction it reaches easily
        s0 = min(1.0, (0.25 / target) ** (1 / 3))
        while True:
            first = pack_rsa(
                rad * s0, L, boundary=boundary, seed=seed, on_jam="stop", threads=threads
            )
            if not first.jammed:
                break
            s0 *= 0.85
        pos[first.index] = first.positions
        rsa_n = 0
    else:
        s0 = 1.0
        rsa_n = start.n
        where = np.empty(n, dtype=np.int64)
        where[order] = np.arange(n)
        kept = np.zeros(n, dtype=bool)
        kept[where[start.index]] = True
        pos[where[start.index]] = start.positions
        key = np.random.SeedSequence(seed).spawn(1)[0].generate_state(1, dtype=np.uint64)[0]
        rest = np.flatnonzero(~kept)
        grid = linked_grid(rad.max(), rad.min(), L, n)
        with numba_threads(n_threads):
            FK.insert_best_of(
                pos,
                rad,
                np.flatnonzero(kept),
                rest,
                key,
                N_CANDIDATES,
                L,
                periodic,
                grid,
                BEST_OF_BATCH,
            )
    return pos, s0, rsa_n


def contact_gap(shrink: float) -> float:
    """The relative gap counted as a contact in the state a jammed dense packing returns.

    That state is the jammed one with every radius shrunk by ``shrink`` (< 1) until no
    overlap is left, so its contacts stand up to ``1 / shrink - 1`` of the contact distance
    apart: a fixed :data:`CONTACT_GAP` smaller than that counted an isostatic, force-balanced
    packing as one without contacts. The gap is 1.5 times the shrink's, and at least
    :data:`CONTACT_GAP`.

    Parameters
    ----------
    shrink : float
        The factor the radii were scaled by (0 < shrink <= 1).

    Returns
    -------
    float

    Examples
    --------
    >>> contact_gap(1.0), round(contact_gap(1 / 1.002), 6)
    (0.001, 0.003)
    """
    return max(CONTACT_GAP, 1.5 * (1.0 / shrink - 1.0))


def _jam_record(p, out_r, L, boundary, stats, res, target, what):
    """The ``jam`` of a dense packing that stopped short of the target: why, the bracket
    of the jamming point, and the contact network of the state returned (contacts within
    :func:`contact_gap` of the contact distance)."""
    n = out_r.size
    gap = contact_gap(res.get("best_shrink", 1.0))
    net = contact_network(p, out_r, L, boundary, gap=gap)
    stats["contacts"] = net.to_dict()
    stats["contact_gap"] = gap
    return {
        "criterion": "dense_jammed" if stats["converged"] else "dense_not_converged",
        "reason": res["criterion"],
        "converged": stats["converged"],
        "bracket": stats["jamming_bracket"],
        "contact_number": net.contact_number,
        "rattler_fraction": net.rattler_fraction,
        "packing_fraction_reached": stats["fraction_reached"],
        "requested_packing_fraction": target,
        "n_placed": n,
        "n_requested": n,
        "message": f"{what}; every radius scaled by {stats['scale_reached']:.6f} "
        f"(on_jam 'stop'); contact number {net.contact_number:.2f} over the non-rattlers, "
        f"{100 * net.rattler_fraction:.1f} % rattlers (contacts within {gap:.3g} of the "
        "contact distance: the shrink that removed the state's overlaps, or at least "
        f"{CONTACT_GAP:g})",
    }


def _run_stats(fire, res, start, n_dense, s0, clock, n_threads):
    """The ``stats`` of a dense packing: what placed the spheres, the FIRE run (steps, list
    builds, time by part, the trace of the largest overlap) and the threads."""
    t_start, t0 = clock
    return {
        "algorithm": "dense" if start is None else "auto",
        "method": "FIRE minimisation of the overlap energy",
        "placed_by_random_placement": 0 if start is None else int(start.n),
        "placed_by_dense": int(n_dense),
        "initial_scale": s0,
        "steps": fire.steps,
        "neighbour_list_builds": fire.rebuilds,
        "partial_list_updates": fire.partial_updates,
        "seconds_by_part": dict(fire.seconds),
        "overlap_trace": [list(t) for t in fire.trace],  # [step, largest overlap, s*]
        "final_max_overlap": res["final_max_overlap"],
        "start_seconds": t_start,
        "wall_time_s": time.perf_counter() - t0,
        "threads": n_threads,
        "threads_fewest": fire.governor.fewest,
    }


def _final_state(fire, res, rad, target, fraction, max_steps, stats):
    """The state a dense packing returns: every sphere at its exact radius where the target
    was reached, else the densest overlap-free state met, all radii scaled down (recorded in
    ``stats``). Returns (positions, radii, None or the sentence saying why the target was
    not reached)."""
    n = rad.size
    what = None
    if res["complete"]:
        p = np.empty((n, 3))
        p[fire.idx] = fire.pos
        out_r = rad
        stats["stopped"] = "at the target, as soon as no overlap was left (not relaxed further)"
    else:
        reached = fraction(res["best_scale"])
        converged = bool(res.get("converged", False))
        lo, hi = res.get("bracket", (res["best_scale"], 1.0))
        bracket = [target * ((1 + EPS) * lo) ** 3, target * ((1 + EPS) * hi) ** 3]
        stats.update(
            converged=converged,
            jamming_bracket=bracket,
            bisections=res.get("bisections", 0),
            force_residual=res.get("residual"),
        )
        if converged:
            what = (
                f"the spheres jam between solid fractions {bracket[0]:.5f} and "
                f"{bracket[1]:.5f} (the jamming point), below the {target:.4f} requested; the "
                f"state returned, every radius scaled down until no overlap is left, has "
                f"{reached:.5f}"
            )
        else:
            what = (
                f"not converged: the step budget ({max_steps:,} FIRE steps) ran out before "
                f"the jamming point was found (it lies above {bracket[0]:.4f}); the densest "
                f"overlap-free state met has solid fraction {reached:.4f}, which is not a "
                "jammed packing (raise max_steps)"
            )
        best_pos, best_idx = res["best"]
        p = np.empty((n, 3))
        p[best_idx] = best_pos
        scale = (1 + EPS) * res["best_scale"] * (1 - 1e-9)
        out_r = rad * scale
        stats.update(scale_reached=scale, fraction_reached=reached)
    return p, out_r, what


@shared
def pack_dense(
    radii: ArrayLike,
    box_edge: float,
    *,
    boundary: Boundary = "walls",
    seed: int = 0,
    on_jam: Literal["raise", "stop"] = "raise",
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_steps: int = MAX_STEPS,
    start: Packing | None = None,
) -> Packing:
    """Dense packing of exactly these spheres by FIRE minimisation (see the module docstring).

    Parameters
    ----------
    %(radii)s
    %(box_edge)s
    boundary : {'walls', 'periodic'}
        Hard walls, or a periodic box (every diameter <= box_edge / 2).
    seed : int
        Seed of the start configuration; same seed, same packing.
    on_jam : {'raise', 'stop'}
        If the target is not reached: ``raise`` a :class:`cempack.JammingError` giving the
        fraction reached, or ``stop``: return the best overlap-free packing (all radii
        scaled by the reported factor, ``jammed=True``).
    threads : int, optional
        numba threads (the packing does not depend on it). None: numba's, less the CPUs
        other processes keep busy, re-measured during the minimisation for
        :data:`cempack.simulation.packing.core.ADAPT_MIN_SPHERES` spheres or more
        (``stats['threads_fewest']``).
    progress : callable, optional
        A progress callback; if it has a method ``dense(fraction, max_overlap)``, that is
        called about twice a second with the solid fraction of the best overlap-free state
        so far and the current largest relative overlap.
    max_steps : int
        Budget of FIRE steps.
    start : Packing, optional
        A packing of some of the spheres by the paper's placement (``auto``): they start
        where it put them, the others at the best of :data:`N_CANDIDATES` uniform candidates.

    Returns
    -------
    Packing
        Continuous positions (``resolution`` None).

    Raises
    ------
    JammingError
        The target was not reached and ``on_jam`` is ``raise``: the message gives the
        fraction reached and why it gave up.
    """
    r, L, periodic = check_spheres(radii, box_edge, boundary)
    check_choice("on_jam", on_jam, ("raise", "stop"))
    if isinstance(max_steps, bool) or int(max_steps) < 1:
        raise CempackError(f"max_steps must be >= 1, got {max_steps!r}")
    keep_best = on_jam == "stop"
    dense_progress = getattr(progress, "dense", None)
    n = r.size
    order = np.argsort(-r, kind="stable")
    rad = r[order]
    target = float(np.sum(4 / 3 * np.pi * rad**3) / L**3)
    n_threads = thread_count(threads)
    t0 = time.perf_counter()
    pos, s0, rsa_n = _start_positions(rad, order, L, boundary, seed, threads, n_threads, start)
    t_start = time.perf_counter() - t0

    def fraction(scale: float) -> float:
        return target * min(1.0, (1 + EPS) * max(scale, 0.0)) ** 3

    if not periodic:  # hard walls for the inflated radii (a step only moves what is pushed)
        np.clip(pos, rad[:, None] * (1 + EPS), L - rad[:, None] * (1 + EPS), out=pos)
    with numba_threads(n_threads):
        fire = _Fire(pos, rad * (1 + EPS), L, periodic)
        fire.governor = ThreadGovernor(threads, n, n_threads)
        res = fire.densest(EPS / 2, int(max_steps), dense_progress, fraction)
    complete = res["complete"]
    stats = _run_stats(fire, res, start, n - rsa_n, s0, (t_start, t0), n_threads)
    if start is not None:
        stats["random_placement"] = start.stats
    p, out_r, what = _final_state(fire, res, rad, target, fraction, int(max_steps), stats)
    if what is not None and not keep_best:
        raise JammingError(
            f"dense packing cannot reach {target:.4f}: {what}; no radii were changed"
        )
    if periodic:
        p = np.mod(p, L)
    with numba_threads(n_threads):
        # with the near contacts at the target (relax_sweeps brings their share down)
        n_bad, near = _exact_check(p, out_r, L, periodic, NEAR_CONTACT_GAP if complete else None)
    if n_bad:  # cannot happen unless a kernel is wrong: never return such a packing
        raise CempackError(
            f"dense packing: the exact final check found {n_bad} spheres overlapping or "
            "outside the box; please report this as a bug"
        )
    stats["exact_check"] = "passed: every centre distance >= r_i + r_j, every sphere inside"
    if complete:
        stats["near_contact_fraction"] = near
    jam = None if complete else _jam_record(p, out_r, L, boundary, stats, res, target, what)
    return Packing(
        positions=p,
        radii=out_r,
        index=order.astype(np.int64),
        box_edge=L,
        boundary=boundary,
        resolution=None,
        seed=int(seed),
        n_requested=n,
        jammed=not complete,
        jam=jam,
        stats=stats,
    )
