"""Dense packing: gradual growth with overlap removal (collective rearrangement).

Random sequential placement (the paper's method) cannot go beyond its saturation: 0.384 for
equal spheres, more for wide PSDs but well below real pastes for fine ``d_min``. This
algorithm packs a given list of spheres, with their exact radii, at solid fractions random
placement cannot reach:

1. start from a random sequential placement of the spheres shrunk by a factor ``s0`` (so that
   it succeeds easily), or, in ``auto`` mode, from the paper's placement of every sphere it
   could place plus the rest shrunk and dropped at random;
2. grow the shrunk spheres step by step, each step followed by Gauss-Seidel sweeps that move
   every overlapping pair apart along its line of centres, each sphere by its volume share
   (:mod:`cempack.packing._dense_kernels`), until no overlap is left at that size; a step that
   does not relax is undone and retried smaller;
3. finish at radii inflated by ``1 + eps`` and relax until every overlap is below ``eps/2``
   of the contact distance, which leaves the exact radii strictly apart; an independent
   check (:func:`cempack.packing.verify_packing`) confirms it.

Why this one: it needs only the size-banded grid of the placement, has no time step or
stiffness to tune, handles size ratios of 80 (small spheres move most), and its stopping
rule is the quantity that must vanish (the overlap). Force-biased algorithms
(Jodrey-Tory, Moscinski-Bargiel) reach similar densities with more parameters. If the target
cannot be reached, it stops with the fraction reached and the criterion (no radii are ever
changed silently); ``keep_best`` returns the last overlap-free packing instead.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..errors import JammingError
from . import _dense_kernels as DK
from .engine import Packing, _bands

EPS = 1e-4


def _relax(pos, cur, L, periodic, grid, max_sweeps, tol, stats, direction):
    band_R, band_cs, band_n, band_off, head = grid
    band_count = np.zeros(band_R.size, dtype=np.int64)
    nxt = np.full(cur.size, -1, dtype=np.int32)
    worst = math.inf
    for _ in range(max_sweeps):
        DK.rebuild(pos, cur, band_R, band_cs, band_n, band_off, band_count, head, nxt, L, periodic)
        worst = DK.relax_sweep(
            pos,
            cur,
            band_R,
            band_cs,
            band_n,
            band_off,
            band_count,
            head,
            nxt,
            L,
            periodic,
            direction,
        )
        stats["sweeps"] += 1
        if worst < tol:
            return worst
    return worst


def grow_and_relax(
    pos: NDArray,
    radii: NDArray,
    grow: NDArray,
    s0: float,
    box_edge: float,
    periodic: bool,
    *,
    max_sweeps: int = 20_000,
    step_tol: float = 2e-3,
    progress: Callable | None = None,
    keep_best: bool = False,
) -> tuple[NDArray, dict]:
    """Grow the spheres flagged ``grow`` from ``s0`` x radius to full size, relaxing overlaps.

    ``pos`` is modified in place and returned. Raises :class:`JammingError` (or, with
    ``keep_best``, returns the last overlap-free state at reduced size with
    ``stats['complete'] = False``).
    """
    L = float(box_edge)
    R = np.asarray(radii, dtype=float)
    final = R * (1 + EPS)
    grid = _bands(final.max(), final.min(), L)
    direction = np.array([0.6, 0.48, 0.64])
    stats = {"sweeps": 0, "growth_steps": 0, "retries": 0}
    s = s0
    delta = 0.02
    best = (pos.copy(), s)
    t0 = time.perf_counter()

    def fraction(scale: float) -> float:
        r = np.where(grow, R * scale, R)
        return float(np.sum(4 / 3 * np.pi * r**3) / L**3)

    while True:
        done = s >= 1 + EPS - 1e-15
        cur = np.where(grow, R * min(s, 1 + EPS), final)
        left = max_sweeps - stats["sweeps"]
        if left <= 0:
            break
        tol = EPS / 2 if done else step_tol
        saved = pos.copy()
        worst = _relax(
            pos, cur, L, periodic, grid, min(left, 400 if not done else left), tol, stats, direction
        )
        if progress is not None:
            progress(fraction(min(s, 1.0)), worst)
        if worst < tol:
            best = (pos.copy(), min(s, 1.0))
            if done:
                stats.update(
                    complete=True, seconds=time.perf_counter() - t0, final_max_overlap=worst
                )
                return pos, stats
            stats["growth_steps"] += 1
            s = min(1 + EPS, s * (1 + delta))
            delta = min(0.05, delta * 1.5)
        else:
            pos[:] = saved
            stats["retries"] += 1
            if done:
                s = best[1]
            else:
                s = s / (1 + delta) * (1 + delta / 4)
            delta /= 4
            if delta < 1e-6:
                break
    reached = fraction(best[1])
    stats.update(
        complete=False,
        seconds=time.perf_counter() - t0,
        scale_reached=best[1],
        fraction_reached=reached,
    )
    if keep_best:
        # intermediate states are relaxed only to step_tol: back off a little and relax to
        # the final tolerance so that what is returned is free of overlaps
        pos[:] = best[0]
        s_keep = best[1] * (1 - 2 * step_tol)
        cur = np.where(grow, R * s_keep * (1 + EPS), final)
        worst = _relax(pos, cur, L, periodic, grid, 5000, EPS / 2, stats, direction)
        if worst >= EPS / 2:
            raise JammingError(
                f"dense packing stalled at solid fraction {reached:.4f} and could not be "
                "relaxed to an overlap-free state for keep_best"
            )
        stats.update(scale_reached=s_keep, fraction_reached=fraction(s_keep))
        return pos, stats
    target = float(np.sum(4 / 3 * np.pi * R**3) / L**3)
    why = (
        "the sweep budget ran out"
        if stats["sweeps"] >= max_sweeps
        else "growth steps below 1e-6 no longer relax"
    )
    raise JammingError(
        f"dense packing stopped at solid fraction {reached:.4f} of {target:.4f} requested "
        f"(growing spheres at {best[1]:.4f} of their size; {why}; {stats['sweeps']} sweeps); "
        f"no radii were changed"
    )


def pack_dense(
    radii: NDArray,
    box_edge: float,
    *,
    boundary: str = "walls",
    seed: int = 0,
    resolution: float | None = None,
    start: Packing | None = None,
    max_sweeps: int = 20_000,
    keep_best: bool = False,
    progress: Callable | None = None,
    threads: int | None = None,
) -> Packing:
    """Dense packing of exactly these spheres (see the module docstring).

    ``start``: a packing of some of them by the paper's placement (``auto`` mode); its
    spheres keep their size from the start and the others grow into the gaps.
    """
    from .engine import pack_spheres

    r = np.asarray(radii, dtype=float).ravel()
    L = float(box_edge)
    periodic = boundary == "periodic"
    n = r.size
    order = np.argsort(-r, kind="stable")
    rad = r[order]
    target = float(np.sum(4 / 3 * np.pi * rad**3) / L**3)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    if start is None:
        # a random placement of the shrunk spheres at a solid fraction it reaches easily
        s0 = min(1.0, (0.25 / target) ** (1 / 3))
        first = pack_spheres(
            rad * s0, L, boundary=boundary, seed=seed, on_jam="stop", threads=threads
        )
        while first.jammed:
            s0 *= 0.85
            first = pack_spheres(
                rad * s0, L, boundary=boundary, seed=seed, on_jam="stop", threads=threads
            )
        pos = np.empty((n, 3))
        pos[first.index] = first.positions
        grow = np.ones(n, dtype=bool)
        rsa_n = 0
    else:
        # the start packing holds the largest spheres (largest first): keep them, drop the
        # rest shrunk at random positions; relaxation pushes them out of the big ones
        rsa_n = start.n
        pos = np.empty((n, 3))
        pos[:rsa_n] = start.positions
        lo = rad[rsa_n:, None] * 0.05 if not periodic else 0.0
        hi = L - lo if not periodic else L
        pos[rsa_n:] = lo + rng.random((n - rsa_n, 3)) * (hi - lo)
        grow = np.zeros(n, dtype=bool)
        grow[rsa_n:] = True
        s0 = 0.05
    pos, st = grow_and_relax(
        pos,
        rad,
        grow,
        s0,
        L,
        periodic,
        max_sweeps=max_sweeps,
        progress=progress,
        keep_best=keep_best,
    )
    if resolution is not None:
        st["note"] = (
            "dense packing positions are continuous (the lattice applies to the "
            "random placement only)"
        )
    if periodic:
        pos = np.mod(pos, L)
    stats = {
        "algorithm": "dense" if start is None else "auto",
        "placed_by_random_placement": int(rsa_n),
        "placed_by_dense": int(n - rsa_n),
        "initial_scale": s0,
        "wall_time_s": time.perf_counter() - t0,
        **{k: v for k, v in st.items() if k != "seconds"},
    }
    if start is not None:
        stats["random_placement"] = start.stats
    complete = st.get("complete", False)
    jam = None
    if not complete:
        jam = {
            "criterion": "dense_stalled",
            "packing_fraction_reached": st["fraction_reached"],
            "requested_packing_fraction": target,
            "n_placed": n,
            "n_requested": n,
            "message": "dense packing stopped below the target; growing spheres kept at "
            f"{st['scale_reached']:.4f} of their size (keep_best)",
        }
    out_r = rad if complete else np.where(grow, rad * st["scale_reached"], rad)
    return Packing(
        positions=pos,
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
