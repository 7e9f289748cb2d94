"""``auto``: the paper's placement while it can proceed, the dense algorithm for the rest.

Random placement (:mod:`cempack.simulation.packing.rsa`) places every sphere it can, size group by
size group, largest first; a group whose spheres use up :data:`AUTO_MAX_ATTEMPTS` blind draws is
left out (``on_jam="defer"``) and the smaller spheres go on. If anything was left out, the
dense algorithm (:mod:`cempack.simulation.packing.dense`) starts from that placement, puts each
left-out
sphere at the best of a few uniform candidates, and removes the overlaps by FIRE. Both parts
are recorded in ``stats`` (``placed_by_random_placement``, ``placed_by_dense``, and the
random placement's own record under ``random_placement``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Literal

from numpy.typing import ArrayLike

from ..._docs import shared
from .core import Boundary, Packing, check_choice
from .dense import COST, MAX_STEPS, pack_dense
from .dense import OPTIONS as DENSE_OPTIONS
from .rsa import MAX_ATTEMPTS, SWITCH_FAILS, pack_rsa
from .rsa import OPTIONS as RSA_OPTIONS

__all__ = ["pack_auto", "OPTIONS", "COST"]

#: Options :func:`pack_auto` takes beyond those of every algorithm. ``resolution`` applies
#: to the random-placement part only: the spheres FIRE moves end up at continuous positions
#: (said in ``stats['note']`` when it happens).
OPTIONS = (
    *(o for o in RSA_OPTIONS if o.name in ("resolution", "max_attempts", "tracking")),
    *DENSE_OPTIONS,
)
#: What it costs is the dense algorithm's :data:`~cempack.simulation.packing.dense.COST`
#: (imported above); the random placement before it needs less.

#: Candidates one sphere may use in the paper's placement before the rest of its size group
#: is left to the dense algorithm (random placement "can no longer proceed"): the blind
#: draws only, as the free-region sampling is what gets slow near saturation.
AUTO_MAX_ATTEMPTS = SWITCH_FAILS


@shared
def pack_auto(
    radii: ArrayLike,
    box_edge: float,
    *,
    boundary: Boundary = "walls",
    seed: int = 0,
    on_jam: Literal["raise", "stop"] = "raise",
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    resolution: float | None = None,
    max_attempts: int = MAX_ATTEMPTS,
    tracking: bool = True,
    max_steps: int = MAX_STEPS,
) -> Packing:
    """Random placement as far as it goes, then FIRE for the spheres it left out.

    Parameters
    ----------
    %(radii)s
    %(box_edge)s
    boundary : {'walls', 'periodic'}
        Hard walls or a periodic box.
    seed : int
        Seed of both parts; same seed, same packing.
    on_jam : {'raise', 'stop'}
        What the dense part does if it cannot reach the target (:func:`pack_dense`).
    threads : int, optional
        numba threads (the packing does not depend on it).
    progress : callable, optional
        ``progress(n_done, n_total)`` during the random placement, and its ``dense`` method
        during the dense part (:func:`pack_dense`).
    resolution : float, optional
        Lattice spacing (um) of the random placement's centres; spheres the dense part
        moves are at continuous positions.
    max_attempts : int
        Candidates for one sphere in the random placement, at most
        :data:`AUTO_MAX_ATTEMPTS`.
    tracking : bool
        Free-region sampling in the random placement (:func:`pack_rsa`).
    max_steps : int
        Budget of FIRE steps of the dense part.

    Returns
    -------
    Packing

    Examples
    --------
    >>> import numpy as np
    >>> radii = np.concatenate([np.full(20, 5.0), np.full(1500, 0.5)])
    >>> L = (np.sum(4 / 3 * np.pi * radii**3) / 0.45) ** (1 / 3)
    >>> p = pack_auto(radii, L, seed=4)
    >>> p.n, p.stats["placed_by_dense"] > 0, round(p.packing_fraction, 2)
    (1520, True, 0.45)
    """
    check_choice("on_jam", on_jam, ("raise", "stop"))  # the radii and box: pack_rsa checks them
    first = pack_rsa(
        radii,
        box_edge,
        boundary=boundary,
        seed=seed,
        resolution=resolution,
        max_attempts=min(int(max_attempts), AUTO_MAX_ATTEMPTS),
        on_jam="defer",
        tracking=tracking,
        progress=progress,
        threads=threads,
    )
    if not first.jammed:
        return replace(first, stats={**first.stats, "algorithm": "auto (rsa only)"})
    p = pack_dense(
        radii,
        box_edge,
        boundary=boundary,
        seed=seed,
        start=first,
        max_steps=max_steps,
        on_jam=on_jam,
        progress=progress,
        threads=threads,
    )
    if resolution is not None:
        note = "the spheres placed by the dense part are at continuous positions"
        p = replace(p, stats={**p.stats, "note": note})
    return p
