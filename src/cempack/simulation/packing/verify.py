"""Independent checks of a packing: no overlaps, inside the container.

Written with scipy's cKDTree, sharing no code with the placement kernels, so that it can
vouch for them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..._docs import shared

__all__ = [
    "PackingCheck",
    "verify_packing",
    "ContactNetwork",
    "contact_network",
    "free_voronoi_vertices",
]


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


@shared
def verify_packing(
    positions: ArrayLike,
    radii: ArrayLike,
    box_edge: float,
    boundary: str = "walls",
    tol: float = 1e-9,
    inclusions: ArrayLike | None = None,
) -> PackingCheck:
    """Count overlapping pairs (centre distance < r_i + r_j - tol) and spheres outside.

    ``walls``: a sphere is outside if any centre coordinate is below r or above L - r;
    ``periodic``: if a coordinate is outside [0, L) (distances use the minimum image).

    Parameters
    ----------
    %(positions_radii)s
    %(box_edge)s
    %(boundary)s
    tol : float
        Overlap (um) tolerated, for rounding.
    inclusions : array_like (M, 4), optional
        Fixed spheres (x, y, z, r in um): pairs of a grain and an inclusion, or of two
        inclusions, count as the others do, and so does an inclusion outside the box.
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).ravel()
    n, vol = int(r.size), float(np.sum(4 / 3 * np.pi * r**3))
    L = float(box_edge)
    v_paste = L**3
    if inclusions is not None and np.size(inclusions):
        inc = np.asarray(inclusions, dtype=float).reshape(-1, 4)
        x, r = np.vstack([x, inc[:, :3]]), np.concatenate([r, inc[:, 3]])
        v_paste -= float(np.sum(4 / 3 * np.pi * inc[:, 3] ** 3))
    periodic = boundary == "periodic"
    if periodic:
        outside = np.any((x < 0) | (x >= L), axis=1)
    else:
        outside = np.any((x < r[:, None] - tol) | (x > L - r[:, None] + tol), axis=1)
    n_pairs, worst = 0, 0.0
    for i, j, d in _near_pairs(x, r, L, periodic, 0.0):
        over = r[i] + r[j] - d
        bad = over > tol
        n_pairs += int(np.count_nonzero(bad))
        if bad.any():
            worst = max(worst, float(over[bad].max()))
    return PackingCheck(
        n=n,
        n_overlapping_pairs=n_pairs,
        max_overlap_um=worst,
        n_outside=int(np.count_nonzero(outside)),
        packing_fraction=vol / v_paste,
    )


def _near_pairs(x, r, L, periodic, gap, pad=0.0):
    """Pairs (i < j) with centre distance below (r_i + r_j)(1 + gap) + pad, as arrays (i, j, d),
    searched band by band (radii within a factor 2), so that the search radius fits the sizes
    involved instead of twice the largest radius for every pair."""
    from scipy.spatial import cKDTree  # here: importing scipy.spatial costs 0.1-0.2 s

    xs = np.mod(x, L) if periodic else x
    band = np.floor(np.log2(r.max() / r)).astype(np.int64) if r.size else r
    trees, members, r_band = [], [], []
    for b in np.unique(band):
        idx = np.flatnonzero(band == b)
        members.append(idx)
        r_band.append(r[idx].max())
        trees.append(cKDTree(xs[idx], boxsize=L if periodic else None))
    for a in range(len(trees)):
        for b in range(a, len(trees)):
            m = trees[a].sparse_distance_matrix(
                trees[b], (r_band[a] + r_band[b]) * (1 + gap) + pad, output_type="ndarray"
            )
            if m.size == 0:
                continue
            i, j = members[a][m["i"]], members[b][m["j"]]
            keep = (i < j) if a == b else np.ones(i.size, dtype=bool)
            i, j, d = i[keep], j[keep], m["v"][keep]
            close = d < (r[i] + r[j]) * (1 + gap) + pad
            yield i[close], j[close], d[close]


@dataclass(frozen=True)
class ContactNetwork:
    """Contacts of a packing (:func:`contact_network`).

    Attributes
    ----------
    n : int
        Spheres.
    gap : float
        Relative gap below which two spheres count as touching: d < (r_i + r_j)(1 + gap).
    contacts : ndarray (N,)
        Contacts of each sphere (walls count with walls).
    rattler : ndarray (N,) of bool
        Spheres left with fewer than 4 contacts after removing rattlers repeatedly (they can
        move without moving the others; a stable sphere in 3D needs d + 1 = 4).
    rattler_fraction : float
        Share of rattlers.
    contact_number : float
        Mean contacts per non-rattler, among non-rattlers (isostatic frictionless spheres:
        2d = 6).
    near_contact_fraction : float
        Share of spheres with at least one neighbour (or wall) within ``gap``.
    """

    n: int
    gap: float
    contacts: np.ndarray
    rattler: np.ndarray
    rattler_fraction: float
    contact_number: float
    near_contact_fraction: float

    def to_dict(self) -> dict:
        """JSON-friendly summary (without the per-sphere arrays)."""
        return {
            "n": self.n,
            "gap": self.gap,
            "rattler_fraction": self.rattler_fraction,
            "contact_number": self.contact_number,
            "near_contact_fraction": self.near_contact_fraction,
        }


@shared
def contact_network(
    positions: ArrayLike,
    radii: ArrayLike,
    box_edge: float,
    boundary: str = "walls",
    gap: float = 1e-3,
) -> ContactNetwork:
    """Contacts, rattlers and the contact number of a packing (scipy's cKDTree, no code of
    the packing algorithms).

    Two spheres touch if :math:`d_{ij} < (r_i + r_j)(1 + \\mathrm{gap})`; with walls a sphere
    touches a face if its centre is closer than :math:`r_i (1 + 2\\,\\mathrm{gap})`. Rattlers
    are removed repeatedly (spheres with fewer than 4 contacts among the rest); the contact
    number is the mean over the others. A jammed packing of frictionless spheres is isostatic:
    contact number 6 (O'Hern et al., Phys. Rev. E 68, 011306, 2003).

    Parameters
    ----------
    %(positions_radii)s
    %(box_edge)s
    %(boundary)s
    gap : float
        Relative gap counted as contact (the precision the packing was jammed to).

    Returns
    -------
    ContactNetwork

    Examples
    --------
    >>> import numpy as np
    >>> c = contact_network([[1, 1, 1], [3, 1, 1]], [1.0, 1.0], 10.0, "periodic")
    >>> c.contacts.tolist(), c.rattler.tolist()
    ([1, 1], [True, True])
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).ravel()
    L = float(box_edge)
    periodic = boundary == "periodic"
    n = r.size
    parts = list(_near_pairs(x, r, L, periodic, gap)) if n else []
    i = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, dtype=np.int64)
    j = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0, dtype=np.int64)
    wall = np.zeros(n, dtype=np.int64)
    if not periodic and n:
        lim = r[:, None] * (1 + 2 * gap)
        wall = np.sum((x < lim) | (x > L - lim), axis=1)
    contacts = np.bincount(i, minlength=n) + np.bincount(j, minlength=n) + wall
    alive = np.ones(n, dtype=bool)
    while True:
        keep = alive[i] & alive[j]
        c = np.bincount(i[keep], minlength=n) + np.bincount(j[keep], minlength=n) + wall
        out = alive & (c < 4)
        if not out.any():
            break
        alive &= ~out
    m = int(alive.sum())
    keep = alive[i] & alive[j]
    z = float((2 * keep.sum() + wall[alive].sum()) / m) if m else 0.0
    return ContactNetwork(
        n=int(n),
        gap=float(gap),
        contacts=contacts,
        rattler=~alive,
        rattler_fraction=float(1 - m / n) if n else 0.0,
        contact_number=z,
        near_contact_fraction=float((contacts > 0).mean()) if n else 0.0,
    )


def free_voronoi_vertices(positions: ArrayLike, radius: float, box_edge: float) -> np.ndarray:
    """Voronoi vertices of equal spheres in a periodic box where one more sphere still fits.

    The point of space farthest from every centre is a Voronoi vertex, so an empty answer
    proves saturation (scipy's Qhull and a cKDTree, nothing of the placement's).

    Parameters
    ----------
    positions : array_like (N, 3)
        Centres (um), in [0, box_edge).
    radius : float
        The spheres' radius (um).
    box_edge : float
        Edge of the periodic cube (um).

    Returns
    -------
    ndarray (M, 3)
        The vertices at least 2 x radius from every centre.
    """
    import itertools

    from scipy.spatial import Voronoi, cKDTree

    pos, L = np.asarray(positions, float), float(box_edge)
    shifts = np.array(list(itertools.product((-1, 0, 1), repeat=3)), float) * L
    pts = (pos[None] + shifts[:, None]).reshape(-1, 3)
    pts = pts[np.all((pts > -0.3 * L) & (pts < 1.3 * L), axis=1)]
    v = Voronoi(pts).vertices
    v = v[np.all((v >= 0) & (v < L), axis=1)]
    d, _ = cKDTree(pos, boxsize=L).query(np.mod(v, L))
    return v[d >= 2 * radius]
