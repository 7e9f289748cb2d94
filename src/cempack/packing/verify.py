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

    Parameters
    ----------
    positions : array_like (N, 3)
        Centres (um).
    radii : array_like (N,)
        Radii (um).
    box_edge : float
        Edge of the cube (um).
    boundary : {'walls', 'periodic'}
        The container's boundary.
    tol : float
        Overlap (um) tolerated, for rounding.
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).ravel()
    L = float(box_edge)
    periodic = boundary == "periodic"
    if periodic:
        outside = np.any((x < 0) | (x >= L), axis=1)
        xs = np.mod(x, L)
    else:
        outside = np.any((x < r[:, None] - tol) | (x > L - r[:, None] + tol), axis=1)
        xs = x
    # pairs are searched band by band (radii within a factor 2), so that the search radius
    # fits the sizes involved instead of twice the largest radius for every pair
    band = np.floor(np.log2(r.max() / r)).astype(np.int64) if r.size else r
    trees, members, r_band = [], [], []
    for b in np.unique(band):
        idx = np.flatnonzero(band == b)
        members.append(idx)
        r_band.append(r[idx].max())
        trees.append(cKDTree(xs[idx], boxsize=L if periodic else None))
    n_pairs, worst = 0, 0.0
    for a in range(len(trees)):
        for b in range(a, len(trees)):
            m = trees[a].sparse_distance_matrix(
                trees[b], r_band[a] + r_band[b], output_type="ndarray"
            )
            if m.size == 0:
                continue
            i, j = members[a][m["i"]], members[b][m["j"]]
            keep = i < j if a == b else np.ones(i.size, dtype=bool)
            over = (r[i] + r[j] - m["v"])[keep & (i != j)]
            bad = over > tol
            n_pairs += int(np.count_nonzero(bad))
            if bad.any():
                worst = max(worst, float(over[bad].max()))
    return PackingCheck(
        n=int(r.size),
        n_overlapping_pairs=n_pairs,
        max_overlap_um=worst,
        n_outside=int(np.count_nonzero(outside)),
        packing_fraction=float(np.sum(4 / 3 * np.pi * r**3) / L**3),
    )
