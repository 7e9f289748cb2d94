"""Independent checks of a packing: no overlaps, inside the container.

Written with scipy's cKDTree, sharing no code with the placement kernels, so that it can
vouch for them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

__all__ = ["PackingCheck", "verify_packing"]


@dataclass(frozen=True)
class PackingCheck:
    """Result of :func:`verify_packing`."""

    n: int
    n_overlapping_pairs: int
    max_overlap_um: float
    n_outside: int
    packing_fraction: float

    @property
    def ok(self) -> bool:
        """True if no pair overlaps and every sphere is inside the container."""
        return self.n_overlapping_pairs == 0 and self.n_outside == 0


def verify_packing(
    positions: ArrayLike,
    radii: ArrayLike,
    box_edge: float,
    boundary: str = "walls",
    tol: float = 1e-9,
) -> PackingCheck:
    """Count overlapping pairs (centre distance < r_i + r_j - tol) and spheres outside.

    ``walls``: a sphere is outside if any centre coordinate is below r or above L - r;
    ``periodic``: if a coordinate is outside [0, L) (distances use the minimum image).
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).ravel()
    L = float(box_edge)
    periodic = boundary == "periodic"
    if periodic:
        outside = np.any((x < 0) | (x >= L), axis=1)
        tree = cKDTree(np.mod(x, L), boxsize=L)
    else:
        outside = np.any((x < r[:, None] - tol) | (x > L - r[:, None] + tol), axis=1)
        tree = cKDTree(x)
    n_pairs, worst = 0, 0.0
    if r.size > 1:
        pairs = tree.query_pairs(2 * r.max(), output_type="ndarray")
        if pairs.size:
            d = x[pairs[:, 0]] - x[pairs[:, 1]]
            if periodic:
                d -= L * np.round(d / L)
            dist = np.sqrt(np.sum(d * d, axis=1))
            over = r[pairs[:, 0]] + r[pairs[:, 1]] - dist
            bad = over > tol
            n_pairs = int(np.count_nonzero(bad))
            worst = float(over[bad].max()) if n_pairs else 0.0
    return PackingCheck(
        n=int(r.size),
        n_overlapping_pairs=n_pairs,
        max_overlap_um=worst,
        n_outside=int(np.count_nonzero(outside)),
        packing_fraction=float(np.sum(4 / 3 * np.pi * r**3) / L**3),
    )
