"""Relaxation at fixed density: hard-sphere Monte Carlo sweeps (docs/dense.md, "Relaxation").

The dense algorithm stops at a reachable target as soon as no overlap is left, so its spheres
sit just apart: far more near-contacts than in an equilibrium hard-sphere system at the same
density, and spacing statistics based on surface gaps biased towards zero. Monte Carlo sweeps
of single-sphere moves (each sphere displaced uniformly within a small cube, the move kept if
it overlaps nothing and stays inside) sample the equilibrium hard-sphere distribution at the
density of the packing, so that a few hundred sweeps bring its local structure to that of
hard spheres (the near-contact fraction of Torquato, Lu and Rubinstein 1990, for instance).

Radii are never changed and the result is overlap-free (each accepted move is tested exactly;
:func:`cempack.simulation.packing.verify_packing` confirms it at the end). Same seed, same result.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ...errors import CempackError
from . import _relax_kernels as RK
from ._locality import insert
from .core import Packing, linked_grid, seed_state
from .verify import contact_network, verify_packing

__all__ = ["relax_sweeps", "NEAR_CONTACT_GAP"]

#: Relative gap of a "near contact" in the reported statistics: d < (r_i + r_j)(1 + 0.01).
NEAR_CONTACT_GAP = 0.01
#: Acceptance the step size is tuned to during the first half of the sweeps.
ACCEPTANCE = 0.4


def relax_sweeps(packing: Packing, sweeps: int = 500, seed: int = 0) -> Packing:
    """Relax a packing at fixed density by hard-sphere Monte Carlo sweeps.

    Each sweep makes N trial moves of a uniformly drawn sphere i by a displacement uniform in
    the cube :math:`[-\\delta_i, \\delta_i]^3`, :math:`\\delta_i = a\\, r_i`, kept if the
    sphere overlaps no other (:math:`d_{ij} \\ge r_i + r_j`) and stays inside the box. The
    proposal is symmetric, so the moves sample the uniform distribution over overlap-free
    configurations (equilibrium hard spheres) at the packing's density. The step factor
    :math:`a` is tuned to an acceptance of 0.4 during the first half of the sweeps and then
    kept fixed.

    Parameters
    ----------
    packing : Packing
        An overlap-free packing (any algorithm; lattice positions leave the lattice).
    sweeps : int
        Sweeps (N trial moves each). 300 bring 2000 equal spheres at 0.30 and 0.45 from the
        dense algorithm's 53 % and 88 % near-contacts to 17-18 % and 40 %, the hard-sphere
        values (0.4 s); the default leaves a margin.
    seed : int
        Seed of the moves; same seed, same result.

    Returns
    -------
    Packing
        Same radii and order; ``stats['relaxation']`` gives the sweeps, the acceptance, the
        step factor and the near-contact fractions (neighbour within 1 % of contact) before
        and after.

    Examples
    --------
    >>> import numpy as np
    >>> from cempack.simulation.packing import pack_spheres
    >>> r = np.full(300, 0.5)
    >>> L = (300 * np.pi / 6 / 0.35) ** (1 / 3)
    >>> p = pack_spheres(r, L, boundary="periodic", algorithm="dense", seed=1)
    >>> q = relax_sweeps(p, sweeps=50, seed=1)
    >>> q.stats["relaxation"]["near_contact_after"] < q.stats["relaxation"]["near_contact_before"]
    True
    """
    if isinstance(sweeps, bool) or not isinstance(sweeps, (int, np.integer)) or sweeps < 0:
        raise CempackError(f"sweeps must be a whole number >= 0, got {sweeps!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise CempackError(f"seed must be a whole number >= 0, got {seed!r}")
    if packing.inclusions is not None:
        raise CempackError(
            "relax_sweeps does not move grains around inclusions; set relax_sweeps = 0"
        )
    L, periodic = packing.box_edge, packing.boundary == "periodic"
    pos = np.ascontiguousarray(packing.positions, dtype=np.float64).copy()
    rad = np.ascontiguousarray(packing.radii, dtype=np.float64)
    n = rad.size
    if not verify_packing(pos, rad, L, packing.boundary).ok:
        raise CempackError("relax_sweeps needs an overlap-free packing inside its box")
    gap = NEAR_CONTACT_GAP
    before = contact_network(pos, rad, L, packing.boundary, gap=gap).near_contact_fraction
    t0 = time.perf_counter()
    state = seed_state(seed)
    if periodic:
        pos = np.mod(pos, L)
    grid = linked_grid(float(rad.max()), float(rad.min()), L, n)
    for j in range(n):
        insert(j, pos, rad, grid)
    a = 0.05
    counts = np.zeros(2, dtype=np.int64)
    for sweep in range(int(sweeps)):
        c0 = counts.copy()
        step = np.minimum(a * rad, 0.5 * L)
        RK.mc_moves(pos, rad, grid, step, L, periodic, n, state, counts)
        acc = (counts[1] - c0[1]) / max(counts[0] - c0[0], 1)
        if sweep < sweeps // 2:  # tune the step, then keep it (detailed balance)
            a = float(np.clip(a * (1.0 + (acc - ACCEPTANCE)), 1e-4, 1.0))
    if not verify_packing(pos, rad, L, packing.boundary).ok:  # cannot happen: a kernel bug
        raise CempackError("relaxation produced an overlap; please report this as a bug")
    after = contact_network(pos, rad, L, packing.boundary, gap=gap).near_contact_fraction
    stats = dict(packing.stats)
    stats["relaxation"] = {
        "method": "hard-sphere Monte Carlo, single-sphere moves",
        "sweeps": int(sweeps),
        "seed": int(seed),
        "acceptance": float(counts[1] / max(counts[0], 1)),
        "step_over_radius": a,
        "near_contact_gap": gap,
        "near_contact_before": before,
        "near_contact_after": after,
        "seconds": time.perf_counter() - t0,
    }
    stats["near_contact_fraction"] = after
    return replace(packing, positions=pos, resolution=None, stats=stats)
