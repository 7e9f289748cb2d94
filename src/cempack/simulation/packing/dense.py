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

import math
import time
from collections.abc import Callable
from typing import Literal

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import CempackError, JammingError
from . import _fire_kernels as FK
from .core import (
    Boundary,
    Packing,
    ThreadGovernor,
    band_table,
    check_choice,
    check_spheres,
    linked_grid,
    numba_threads,
    thread_count,
)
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
    """Spheres per size band (as :func:`cempack.simulation.packing._primitives.band_of` assigns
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
        members, start, bnd = FK.cell_sort(
            self.pos, reach, band_R, band_cs, band_n, band_off, n_cells
        )
        self.grid = FK.CellGrid(band_R, band_cs, band_n, band_off, start, members)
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
        args = (self.pos, self.rad, self.off, self.nbr, self.extra, self.L, self.periodic)
        out_ = (self.F, self.rel, self.smin)
        moved = np.flatnonzero(self.moved)
        if self.fresh or moved.size > ACTIVE_SHARE * self.rad.size:
            FK.forces(self.all, *args, *out_, self.none, self.flag)
        else:  # the moved spheres, then the neighbours they may have touched
            self.flag[:] = 0
            FK.forces(moved, *args, *out_, self.jump, self.flag)
            FK.forces(np.flatnonzero(self.flag > self.moved), *args, *out_, self.none, self.flag)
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
        best_scale, best_pos = -1.0, None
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
                self.pos,
                self.v,
                self.F,
                self.mass,
                self.rad,
                dt,
                alpha,
                vnorm,
                anorm,
                self.ref,
                self.L,
                self.periodic,
                self.disp,
                self.moved,
                self.jump,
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
    radii : array_like
        Sphere radii (um).
    box_edge : float
        Edge of the cube (um).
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
    stats = {
        "algorithm": "dense" if start is None else "auto",
        "method": "FIRE minimisation of the overlap energy",
        "placed_by_random_placement": int(rsa_n),
        "placed_by_dense": int(n - rsa_n),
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
    if start is not None:
        stats["random_placement"] = start.stats
    if complete:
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
                f"the spheres jam at solid fraction {reached:.4f} (bracket "
                f"{bracket[0]:.4f}-{bracket[1]:.4f}), below the {target:.4f} requested"
            )
        else:
            what = (
                f"not converged: the step budget ({int(max_steps):,} FIRE steps) ran out before "
                f"the jamming point was found (it lies above {bracket[0]:.4f}); the densest "
                f"overlap-free state met has solid fraction {reached:.4f}, which is not a "
                "jammed packing (raise max_steps)"
            )
        if not keep_best:
            raise JammingError(
                f"dense packing cannot reach {target:.4f}: {what}; no radii were changed"
            )
        best_pos, best_idx = res["best"]
        p = np.empty((n, 3))
        p[best_idx] = best_pos
        scale = (1 + EPS) * res["best_scale"] * (1 - 1e-9)
        out_r = rad * scale
        stats.update(scale_reached=scale, fraction_reached=reached)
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
    jam = None
    if not complete:
        net = contact_network(p, out_r, L, boundary, gap=CONTACT_GAP)
        stats["contacts"] = net.to_dict()
        jam = {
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
            f"{100 * net.rattler_fraction:.1f} % rattlers (contacts within {CONTACT_GAP:g} of "
            "the contact distance)",
        }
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
