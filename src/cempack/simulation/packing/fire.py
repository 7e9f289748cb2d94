"""FIRE minimisation of the overlap energy (Bitzek et al. 2006; FIRE 2.0, Guenole et al.,
Comput. Mater. Sci. 175, 109584, 2020) on Verlet lists over size-banded search grids: the
engine of :func:`cempack.simulation.packing.dense.pack_dense` (docs/dense.md), with its
parameters and the measurements that set them.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numba as nb
import numpy as np
from numpy.typing import NDArray

from . import _fire_kernels as FK
from ._locality import CellGrid, cell_sort
from .core import (
    ThreadGovernor,
    band_table,
)

#: Verlet skin of a pair, in units of the smallest radius (half of it for each sphere).
SKIN = 0.5


#: A sphere's skin: this many times its move while the last list lasted, within
#: [SKIN / 2, SKIN_MAX * SKIN / 2] smallest radii. Measured on the 2e6-sphere paste (FIRE
#: phase, docs/dense.md): with full rebuilds only, (4, 32) was fastest (65 builds, 155 s);
#: with partial updates for the few fast movers (2, 8) is (90 s against 102 s for (4, 32)):
#: long skins now only lengthen the lists every force evaluation walks.
SKIN_GAIN, SKIN_MAX = 2.0, 8.0


#: Mean spheres per cell aimed at by the neighbour-search grids (fewer cells to visit in
#: sparse bands: by number a paste is mostly fine grains, by volume mostly coarse ones).
CELL_OCCUPANCY = 2.0


#: FIRE 2.0 parameters (Guénolé et al. 2020, table 1); time in units where the stiffness per
#: mass of a sphere is of order 10, so explicit steps are stable up to about 0.4. DT_MAX by
#: measurement (auto, M_C22_0.60 at d_min 3 um, 2e6 spheres: 891 steps with 1.0, 433 with
#: 0.5, 616 with 0.3): larger steps throw the deeply overlapping spheres of the start about.
DT0, DT_MAX, DT_MIN = 0.1, 0.5, 0.002


N_DELAY, F_INC, F_DEC, ALPHA0, F_ALPHA = 20, 1.1, 0.5, 0.25, 0.99


#: Partial list updates (only the spheres that moved past their skin are searched again)
#: until this share of the spheres (at least PARTIAL_MIN, at most a quarter) has been, then
#: a full build. Measured on the FIRE phase of the 2e6-sphere paste (docs/dense.md): 0.005
#: -> 25 full builds, 84-93 s; 0.015 -> 19, 71-74 s; 0.03 -> 17, 75 s (the partial updates
#: get dearer, and the pairs they add sit outside the main rows).
PARTIAL_SHARE, PARTIAL_MIN = 0.015, 1000


#: New forces only for the spheres that moved and the neighbours they may have touched
#: while at most this share of the spheres moves (late in a run most have settled).
ACTIVE_SHARE = 0.5


#: A state counts as jammed when overlaps are left and the rms acceleration is below this
#: share of the rms overlap (:meth:`_Fire.residual`), checked every CHECK_EVERY steps. 1e-3
#: against 1e-4: the same jamming fractions, contact numbers and rattlers (1000-2000 equal
#: spheres), in 2.5-3 times fewer steps (1000 spheres 15,000-19,000 steps, 3-4 s).
FORCE_TOL, CHECK_EVERY = 1e-3, 25


#: The jamming point is bracketed to this relative width in the radius scale (3 x in the
#: solid fraction); the first, rough search to BRACKET_ROUGH.
BRACKET, BRACKET_ROUGH = 1e-4, 3e-3


#: Solid fraction of the quench from the random start, over the jamming point found first.
#: Measured with 1000 equal spheres, 4 seeds per target: quenching at the target itself gave
#: 0.6402 for a target of 0.66 and 0.6453 for 0.80; with this set quench 0.6406, 0.6403 and
#: 0.6412 for 0.66, 0.70 and 0.80 (a deeper quench, 1.10, gives 0.644).
QUENCH = 1.03
#: Steps between copies of the best overlap-free state (a copy of every sphere each time).
SAVE_EVERY = 10


def _band_counts(rad: NDArray, band_R: NDArray) -> NDArray:
    """Spheres per size band (as :func:`cempack.simulation.packing._locality.band_of` assigns
    them, up to rounding at the band edges, which only affects the work estimates)."""
    b = np.floor(np.log2(band_R[0] / rad)).astype(np.int64).clip(0, band_R.size - 1)
    return np.bincount(b, minlength=band_R.size)


def _search_grid(rad: NDArray, L: float) -> tuple[NDArray, NDArray, NDArray, NDArray, int]:
    """The size bands of the placement (radii within a factor 2), each with a grid of cells
    no smaller than its largest diameter and holding about :data:`CELL_OCCUPANCY` spheres.

    The cell size only sets how much work the search does, never which pairs it finds.
    Returns (band_R, band_cs, band_n, band_off, total number of cells)."""
    band_R, _, band_n, _ = band_table(rad.max(), rad.min(), L)
    count = _band_counts(rad, band_R)
    by_count = np.floor(np.cbrt(np.maximum(count, 1) / CELL_OCCUPANCY)).astype(np.int64)
    band_n = np.clip(by_count, 1, band_n)
    band_off = np.concatenate([[0], np.cumsum(band_n**3)[:-1]]).astype(np.int64)
    return band_R, L / band_n, band_n, band_off, int(np.sum(band_n**3))


def _scan_plan(count: NDArray, grid: tuple[NDArray, ...], skin: float) -> NDArray:
    """Which side searches for the pairs of each two size bands: ``plan[a, b]`` if spheres
    of band a search band b's cells (:func:`cempack.simulation.packing._fire_kernels.verlet_pairs`).

    Searching band y from a sphere of band x visits about :math:`k^3` cells,
    :math:`k = \\min(n_y, 2 (R_x + R_y + s) / c_y + 1)` (cell size :math:`c_y`, cells per axis
    :math:`n_y`) and tests their :math:`k^3 N_y / n_y^3` spheres; of the two directions the
    plan takes the one with the smaller total over the :math:`N_x` spheres. A few coarse
    grains then search the fine band instead of millions of fine grains each visiting the
    sparse grids of every coarse band.
    """
    band_R, band_cs, band_n = grid[0], grid[1], grid[2]
    m = band_R.size
    occ = count / band_n.astype(float) ** 3

    def cost(x: int, y: int) -> float:
        k = min(float(band_n[y]), 2 * (band_R[x] + band_R[y] + skin) / band_cs[y] + 1)
        return float(count[x]) * k**3 * (1 + occ[y])

    plan = np.eye(m, dtype=np.bool_)
    for a in range(m):
        for b in range(a + 1, m):
            plan[a, b] = cost(a, b) <= cost(b, a)
            plan[b, a] = not plan[a, b]
    return plan


class _Fire:
    """FIRE minimisation of the overlap energy; arrays kept in Morton order (reordered at
    every full list build, :func:`cempack.simulation.packing._fire_kernels.morton_order`)."""

    def __init__(
        self, pos: NDArray, rad: NDArray, L: float, periodic: bool, skin: float | None = None
    ):
        self.L, self.periodic = L, periodic
        n = rad.size
        skin = SKIN if skin is None else skin
        self.s0 = 0.5 * skin * float(rad.min()) if n else 0.0
        self.s = np.full(n, self.s0)  # each sphere's share of the Verlet skin
        self.idx = np.arange(n)
        self.pos, self.rad, self.base, self.base0 = pos.copy(), rad.copy(), rad.copy(), rad
        self.scale = 1.0
        self.v = np.zeros_like(self.pos)
        self.F = np.zeros_like(self.pos)
        self.rel = np.zeros(n)
        self.smin = np.zeros(n)
        self.disp = np.zeros(n)
        self.guess = np.full(n, 8, dtype=np.int64)
        self.all = np.arange(n)
        self.moved = np.zeros(n, dtype=np.uint8)  # centre changed since the last forces
        self.jump = np.zeros(n)  # by at most this
        self.none = np.zeros(0)
        self.flag = np.zeros(n, dtype=np.uint8)
        self.busy = np.zeros(n, dtype=np.bool_)
        self.steps = 0
        self.rebuilds = 0
        self.partial_updates = 0
        self.partial_max = min(n // 4, max(PARTIAL_MIN, int(PARTIAL_SHARE * n)))
        self.seconds = {"neighbour_lists": 0.0, "forces": 0.0, "moves": 0.0}
        # threads re-chosen between steps from the CPUs other processes leave free
        # (pack_dense with threads=None); the result is the same for any count
        self.governor: ThreadGovernor | None = None
        self.trace: list[tuple[int, float, float]] = []  # (step, largest overlap, s*)
        self._rebuild()

    def _rebuild(self) -> None:
        """Full build of the Verlet list of the pairs with d < (r_i + s_i) + (r_j + s_j):
        valid while every sphere has moved less than its own skin s_i (:meth:`_update`
        mends it for the few that do). A sphere gets :data:`SKIN_GAIN` times what it moved
        while the last list lasted (at least the base skin, at most :data:`SKIN_MAX` times
        it): the spheres thrown far at the start get room, the still ones a thin skin."""
        t0 = time.perf_counter()
        self.s = self._skin(self.disp)
        perm = FK.morton_order(self.pos, self.L)
        for name in ("pos", "rad", "base", "v", "idx", "guess", "s"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[perm]))
        self.s2 = self.s**2
        self.mass = self.rad**2
        reach = self.rad + self.s
        band_R, band_cs, band_n, band_off, n_cells = _search_grid(reach, self.L)
        plan = _scan_plan(_band_counts(reach, band_R), (band_R, band_cs, band_n), 0.0)
        members, start, bnd = cell_sort(self.pos, reach, band_R, band_cs, band_n, band_off, n_cells)
        self.grid = CellGrid(band_R, band_cs, band_n, band_off, start, members)
        self.off, self.nbr, self.guess = FK.verlet_pairs(
            self.pos,
            reach,
            bnd,
            self.grid,
            plan,
            self.L,
            self.periodic,
            0.0,
            self.guess,
            min(nb.get_num_threads(), 8),
        )
        self.ref = self.pos.copy()
        self.disp[:] = 0.0
        self.redone = np.zeros(0, dtype=np.int64)  # spheres with a new reference since
        self.pairs = (self.nbr[:0], self.nbr[:0])  # their pairs (a, b), found since
        self.extra = (np.zeros(0, dtype=np.uint8), np.zeros(1, dtype=np.int64), self.nbr[:0])
        self.fresh = True  # forces of every sphere needed
        self.rebuilds += 1
        self.seconds["neighbour_lists"] += time.perf_counter() - t0

    def _skin(self, disp: NDArray) -> NDArray:
        """Skins for spheres that moved sqrt(disp) while the last list lasted."""
        return np.clip(SKIN_GAIN * np.sqrt(disp), self.s0, SKIN_MAX * self.s0)

    def _update(self, out: NDArray) -> None:
        """Partial update for the few spheres ``out`` that moved past their skin: they get a
        new reference position and skin, and only their pairs are searched again
        (:func:`cempack.simulation.packing._fire_kernels.new_pairs`); a full build once more than
        :data:`PARTIAL_SHARE` of the spheres have been updated since the last one."""
        redone = np.union1d(self.redone, out)
        if redone.size > self.partial_max:
            self._rebuild()
            return
        t0 = time.perf_counter()
        n = self.rad.size
        self.s[out] = self._skin(self.disp[out])
        self.s2[out] = self.s[out] ** 2
        self.ref[out] = self.pos[out]
        self.disp[out] = 0.0
        mark = self.extra[0] if self.redone.size else np.zeros(n, dtype=np.uint8)
        mark[out] = 1
        new = np.zeros(n, dtype=np.uint8)
        new[out] = 1
        keep = (new[self.pairs[0]] == 0) & (new[self.pairs[1]] == 0)
        a, b = FK.new_pairs(
            out, redone, self.ref, self.rad, self.s, mark, new, self.grid, self.L, self.periodic
        )
        self.pairs = (
            np.concatenate([self.pairs[0][keep], a]),
            np.concatenate([self.pairs[1][keep], b]),
        )
        xoff, xnbr = FK.pairs_both_ways(self.pairs[0], self.pairs[1], n)
        self.redone, self.extra, self.fresh = redone, (mark, xoff, xnbr), True
        self.partial_updates += 1
        self.seconds["neighbour_lists"] += time.perf_counter() - t0

    def restart(self, scale: float, state: tuple[NDArray, NDArray]) -> None:
        """Back to a saved state (positions, sphere index), at rest, radii x ``scale``."""
        self.pos, self.idx = state[0].copy(), state[1].copy()
        self.base = self.base0[self.idx]
        self.scale = scale
        self.rad = self.base * scale
        self.v[:] = 0.0
        self.disp[:] = 0.0  # base skins
        self._rebuild()

    def snapshot(self, into: tuple[NDArray, NDArray] | None = None) -> tuple[NDArray, NDArray]:
        """A copy of the state :meth:`restart` goes back to (positions, sphere index), into
        the arrays of an earlier snapshot ``into`` if given (a run's best state is copied
        every few steps: new memory for each copy cost 0.1 s for 2e6 spheres)."""
        if into is None:
            return self.pos.copy(), self.idx.copy()
        np.copyto(into[0], self.pos)
        np.copyto(into[1], self.idx)
        return into

    def evaluate(self) -> tuple[float, float]:
        """Forces; returns (largest relative overlap, overlap-free scale s*).

        Only the spheres that moved since the last call and their neighbours get new forces
        (the others' are unchanged to the bit) unless more than :data:`ACTIVE_SHARE` moved."""
        out = np.flatnonzero(self.disp > self.s2)  # unlisted pairs may have come into contact
        if out.size:
            self._update(out)
        t0 = time.perf_counter()
        args = ((self.pos, self.rad), (self.off, self.nbr, self.extra), (self.L, self.periodic))
        out_ = (self.F, self.rel, self.smin)
        moved = np.flatnonzero(self.moved)
        if self.fresh or moved.size > ACTIVE_SHARE * self.rad.size:
            FK.forces(self.all, *args, out_, self.none, self.flag)
        else:  # the moved spheres, then the neighbours they may have touched
            self.flag[:] = 0
            FK.forces(moved, *args, out_, self.jump, self.flag)
            FK.forces(np.flatnonzero(self.flag > self.moved), *args, out_, self.none, self.flag)
        self.fresh = False
        self.moved[:] = 0
        out = float(self.rel.max()), float(min(1.0, self.smin.min()))
        self.seconds["forces"] += time.perf_counter() - t0
        return out

    def residual(self) -> float:
        """Force balance of the current state: the rms acceleration |F_i| / m_i of the
        overlapping spheres over their rms overlap h_i (both lengths, so that a small sphere,
        whose contact forces are small, counts as much as a large one); 0 without overlaps.
        A component pushing a sphere into a wall it touches is held by the wall and does not
        count."""
        over = self.rel > 0.0
        if not over.any():
            return 0.0
        F = self.F[over].copy()
        r = self.rad[over]
        if not self.periodic:
            p = self.pos[over]
            rr = r[:, None] * (1 + 1e-12)
            F[(p <= rr) & (F < 0)] = 0.0
            F[(p >= self.L - rr) & (F > 0)] = 0.0
        acc = np.sum(F * F, axis=1) / self.mass[over] ** 2
        h = (self.rel[over] * 2 * r) ** 2
        return float(np.sqrt(np.mean(acc) / np.mean(h)))

    def run(
        self,
        tol: float,
        max_steps: int,  # in all, over the runs of this object
        progress: Callable[[float, float], None] | None,
        fraction: Callable[[float], float],
    ) -> dict:
        """Minimise until the largest overlap is below ``tol`` (``complete``), the state is
        jammed (overlaps left but every force balanced to :data:`FORCE_TOL`, checked every
        :data:`CHECK_EVERY` steps) or the step budget is spent."""
        dt, alpha, n_pos = DT0, ALPHA0, 0
        best_scale, best_pos, best_shrink = -1.0, None, 1.0
        best_worst, since = math.inf, 0
        worst = math.inf
        saved_at = -SAVE_EVERY
        criterion = "converged"
        t_report = time.perf_counter()
        while True:
            if self.governor is not None:
                self.governor.check()
            worst, free = self.evaluate()
            t0 = time.perf_counter()
            if self.steps % 10 == 0:
                self.trace.append((self.steps, worst, free * self.scale))
            better = free * self.scale > best_scale * (1 + 1e-4)
            if better and (self.steps >= saved_at + SAVE_EVERY or worst < tol):
                best_scale, best_pos = free * self.scale, self.snapshot(best_pos)
                best_shrink = free
                saved_at = self.steps
            if worst < tol:
                break
            if worst < 0.99 * best_worst:
                best_worst, since = worst, 0
            else:
                since += 1
            if (
                since >= CHECK_EVERY
                and self.steps % CHECK_EVERY == 0
                and (self.residual() < FORCE_TOL)
            ):
                criterion = "jammed"
            elif self.steps >= max_steps:
                criterion = f"the step budget ran out ({max_steps} steps)"
            if criterion != "converged":
                if better:
                    best_scale, best_pos = free * self.scale, self.snapshot(best_pos)
                    best_shrink = free
                break
            FK.in_motion(self.v, self.F, self.busy)
            rows = np.flatnonzero(self.busy)
            P, vnorm, anorm = FK.power(rows, self.F, self.v, self.mass)
            if P > 0:
                n_pos += 1
                if n_pos > N_DELAY:
                    dt, alpha = min(dt * F_INC, DT_MAX), alpha * F_ALPHA
            else:
                n_pos = 0
                if self.steps > N_DELAY:
                    dt, alpha = max(dt * F_DEC, DT_MIN), ALPHA0
                FK.retreat(
                    rows,
                    self.pos,
                    self.v,
                    self.rad,
                    dt,
                    self.L,
                    self.periodic,
                    self.moved,
                    self.jump,
                )
            FK.md_step(
                rows,
                (self.pos, self.v, self.F, self.mass, self.rad),
                (dt, alpha, vnorm, anorm),
                self.ref,
                (self.L, self.periodic),
                (self.disp, self.moved, self.jump),
            )
            self.steps += 1
            self.seconds["moves"] += time.perf_counter() - t0
            if progress is not None and time.perf_counter() - t_report > 0.5:
                progress(fraction(best_scale), worst)
                t_report = time.perf_counter()
        if progress is not None:
            progress(fraction(best_scale), worst)
        return {
            "complete": worst < tol,
            "criterion": criterion,
            "final_max_overlap": worst,
            "best_scale": best_scale,  # radii x this: overlap-free
            "best": best_pos,
            # the radii of that state were shrunk by this to remove its overlaps
            "best_shrink": best_shrink,
        }

    def densest(
        self,
        tol: float,
        max_steps: int,
        progress: Callable[[float, float], None] | None,
        fraction: Callable[[float], float],
    ) -> dict:
        """Minimise at full size; if the spheres jam there, find the jamming point.

        The protocol of O'Hern et al. (Phys. Rev. E 68, 011306, 2003): quench the random
        start to a solid fraction :data:`QUENCH` times the jamming point, then bisect the
        radius scale between unjammed states (overlaps relax below ``tol``) and jammed ones
        (overlaps left, forces balanced), each step from the last jammed state, until the
        bracket is narrower than :data:`BRACKET`. A first, rough search from the full-size
        state finds where the jamming point is, so that the quench, and with it the result,
        does not depend on the target asked for. The result is the last jammed state with
        every radius scaled to its largest overlap-free size: a mechanically stable packing,
        not merely the densest state met. ``converged`` is False if the step budget ran out
        first (the jamming point then lies somewhere in ``bracket``)."""
        start = self.snapshot()
        res = self.run(tol, max_steps, progress, fraction)
        if res["complete"]:
            return res
        if res["criterion"] != "jammed":  # no jammed state to start from: not converged
            res.update(converged=False, bracket=(res["best_scale"], 1.0), bisections=0)
            return res
        lo, hi, state, n1 = self._bisect(
            res["best_scale"],
            1.0,
            self.snapshot(),
            tol,
            max_steps,
            progress,
            fraction,
            BRACKET_ROUGH,
        )
        n2 = 0
        if hi / lo - 1 <= BRACKET_ROUGH:  # the quench from the start, at a set depth
            q = hi * QUENCH ** (1 / 3)
            self.restart(q, start)
            r = self.run(tol, max_steps, progress, fraction)
            if r["criterion"] == "jammed":
                lo2, hi2, state2, n2 = self._bisect(
                    min(lo, r["best_scale"]),
                    q,
                    self.snapshot(),
                    tol,
                    max_steps,
                    progress,
                    fraction,
                    BRACKET,
                )
                if hi2 / lo2 - 1 <= BRACKET:
                    lo, hi, state = lo2, hi2, state2
                else:
                    lo, hi = lo2, hi2  # budget spent: not converged
        converged = hi / lo - 1 <= BRACKET
        self.restart(hi, state)
        free = self.evaluate()[1]
        res.update(
            best_scale=free * hi,
            best=state,
            best_shrink=free,
            bracket=(lo, hi),
            converged=converged,
            bisections=n1 + n2,
            residual=self.residual(),
            criterion="jammed" if converged else f"the step budget ran out ({max_steps} steps)",
        )
        return res

    def _bisect(self, lo, hi, state, tol, max_steps, progress, fraction, width):
        """Bisect the radius scale between ``lo`` (unjammed) and ``hi`` (jammed, ``state``)
        until ``hi / lo - 1 <= width`` or the budget is spent; returns (lo, hi, the jammed
        state at hi, bisections)."""
        n = 0
        while hi / lo - 1 > width and self.steps < max_steps:
            mid = math.sqrt(lo * hi)
            self.restart(mid, state)
            r = self.run(tol, max_steps, progress, fraction)
            n += 1
            if r["complete"]:
                lo = mid
            elif r["criterion"] == "jammed":
                hi, state = mid, self.snapshot()
            else:
                break
        return lo, hi, state, n
