r"""The pair correlation of PC centres at short range and PC clusters at a surface gap
(docs/spacing.md, "Pair correlation and clusters").

**Pair correlation.** For centres of number density :math:`n` the pair correlation in the
shell :math:`[r_a, r_b)` is

.. math::

    g(r) = \frac{\langle \#\{j : r_a \le |x_i - x_j| < r_b\} \rangle_i}
                {n\, \tfrac{4\pi}{3}(r_b^3 - r_a^3)},

averaged over the centres *i* at least :math:`r_{max}` from every wall (minus sampling: their
shells lie inside the box), with :math:`n` the number density of the set in the box. Poisson
points give :math:`g = 1`; hard spheres give 0 below contact and a peak at it. With
``targets`` the pairs are from one set (e.g. PC) to another (all grains).

**Clusters at a gap.** Two PC grains are linked when their surfaces are at most :math:`g`
apart, :math:`|x_i - x_j| - r_i - r_j \le g`; a cluster is a connected set of links. The
largest cluster's share of the PC grains as :math:`g` grows shows when the PC network
percolates (spans the box from one face to the opposite one, :func:`pc_clusters` says so).
The slow twins are ``naive_pair_correlation`` and ``naive_clusters`` in ``tests/naive.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import CempackError

__all__ = ["pair_correlation", "pc_clusters", "ClusterResult", "near_contacts"]


def pair_correlation(
    positions: ArrayLike,
    edges: ArrayLike,
    *,
    box_edge: float,
    periodic: bool = False,
    targets: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """:math:`g(r)` in the shells between ``edges`` (um), module equation.

    Parameters
    ----------
    positions : array_like (N, 3)
        The centres whose pairs are counted (um).
    edges : array_like
        Shell bounds (um), increasing, from >= 0.
    box_edge : float
        Edge of the cubic box (um).
    periodic : bool
        Minimum-image distances (then every centre counts).
    targets : array_like (M, 3), optional
        Count pairs to these centres instead (a cross correlation); default the same set.

    Returns
    -------
    ndarray
        One value per shell (NaN where no centre lies far enough from the walls).
    """
    from scipy.spatial import cKDTree

    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    e = np.asarray(edges, dtype=float)
    if e.ndim != 1 or e.size < 2 or np.any(np.diff(e) <= 0) or e[0] < 0:
        raise CempackError("shell edges must increase from >= 0 um")
    t = x if targets is None else np.asarray(targets, dtype=float).reshape(-1, 3)
    if periodic and e[-1] > box_edge / 2:
        raise CempackError(f"shells up to {e[-1]:g} um need a box of at least twice that")
    box = box_edge if periodic else None
    tree = cKDTree(np.mod(t, box_edge) if periodic else t, boxsize=box)
    if periodic:
        keep = np.ones(len(x), bool)
    else:
        keep = np.all((x >= e[-1]) & (x <= box_edge - e[-1]), axis=1)
    src = np.mod(x[keep], box_edge) if periodic else x[keep]
    if src.shape[0] == 0:
        return np.full(e.size - 1, np.nan)
    counts = np.array([tree.query_ball_point(src, r, return_length=True).sum() for r in e],
                      dtype=float)  # fmt: skip
    shells = np.diff(counts)  # r_a < d <= r_b: a centre (d = 0) is in both counts, not here
    n = t.shape[0] / box_edge**3
    return shells / src.shape[0] / (n * 4.0 * math.pi / 3.0 * np.diff(e**3))


class ClusterResult:
    """PC clusters at one surface gap.

    Attributes
    ----------
    gap_um : float
        The gap that links two grains.
    labels : ndarray of int
        Cluster of each grain.
    sizes : ndarray of int
        Grains per cluster, largest first.
    largest_share : float
        The largest cluster's share of the grains.
    spans : bool
        Whether one cluster reaches from a face of the box to the opposite one (walls only;
        a grain reaches a face when its surface is within the gap of it).
    """

    def __init__(self, gap_um: float, labels: NDArray, spans: bool) -> None:
        self.gap_um = float(gap_um)
        self.labels = labels
        self.sizes = np.sort(np.bincount(labels))[::-1] if labels.size else np.zeros(0, int)
        self.largest_share = float(self.sizes[0] / labels.size) if labels.size else math.nan
        self.spans = bool(spans)

    def to_dict(self) -> dict:
        """JSON-friendly summary."""
        return {
            "gap_um": self.gap_um,
            "n_clusters": int(self.sizes.size),
            "largest": int(self.sizes[0]) if self.sizes.size else 0,
            "largest_share": self.largest_share,
            "spans": self.spans,
        }


def _pairs_within(x, r, gap, box_edge, periodic):
    """Pairs (i < j) whose surface gap |x_i - x_j| - r_i - r_j may be at most ``gap`` (all
    pairs with centres closer than 2 r_max + gap), and their gaps."""
    from scipy.spatial import cKDTree

    pts = np.mod(x, box_edge) if periodic else x
    tree = cKDTree(pts, boxsize=box_edge if periodic else None)
    pairs = tree.query_pairs(2 * float(r.max()) + gap, output_type="ndarray")
    if not pairs.size:
        return pairs.reshape(0, 2), np.zeros(0)
    d = pts[pairs[:, 0]] - pts[pairs[:, 1]]
    if periodic:
        d -= box_edge * np.round(d / box_edge)
    return pairs, np.sqrt(np.einsum("ij,ij->i", d, d)) - r[pairs[:, 0]] - r[pairs[:, 1]]


def near_contacts(
    positions: ArrayLike,
    radii: ArrayLike,
    gap: float,
    *,
    box_edge: float,
    periodic: bool = False,
) -> NDArray[np.int64]:
    """For each grain, the other grains whose surfaces lie within ``gap`` of its own
    (surface gap in [0, gap], um): the short-range pair correlation integrated over the
    contact shell.

    Parameters
    ----------
    positions, radii : array_like
        The grains (e.g. the PC grains of a packing), um.
    gap : float
        Width of the contact shell (um, > 0).
    box_edge : float
        Edge of the box (um).
    periodic : bool
        Minimum-image distances.

    Returns
    -------
    ndarray of int
        One count per grain.
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    if not (isinstance(gap, (int, float)) and math.isfinite(gap) and gap > 0):
        raise CempackError(f"the contact shell must be > 0 um wide, got {gap!r}")
    out = np.zeros(x.shape[0], dtype=np.int64)
    if x.shape[0] < 2:
        return out
    pairs, g = _pairs_within(x, r, gap, box_edge, periodic)
    near = pairs[(g >= 0) & (g <= gap)]
    np.add.at(out, near[:, 0], 1)
    np.add.at(out, near[:, 1], 1)
    return out


def pc_clusters(
    positions: ArrayLike,
    radii: ArrayLike,
    gap: float,
    *,
    box_edge: float,
    periodic: bool = False,
) -> ClusterResult:
    """Clusters of grains linked by surface gaps of at most ``gap`` (um), module text.

    Parameters
    ----------
    positions, radii : array_like
        The grains (e.g. the PC grains of a packing), um.
    gap : float
        The largest surface gap of a link (um, >= 0).
    box_edge : float
        Edge of the box (um).
    periodic : bool
        Minimum-image distances (then ``spans`` is False: a periodic box has no faces).

    Returns
    -------
    ClusterResult
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    if not (isinstance(gap, (int, float)) and math.isfinite(gap) and gap >= 0):
        raise CempackError(f"the linking gap must be >= 0 um, got {gap!r}")
    if x.shape[0] == 0:
        return ClusterResult(gap, np.zeros(0, int), False)
    pairs, g = _pairs_within(x, r, gap, box_edge, periodic)
    pairs = pairs[g <= gap]
    n = x.shape[0]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    spans = False
    if not periodic:
        for axis in range(3):
            low = set(labels[x[:, axis] - r <= gap])
            high = set(labels[x[:, axis] + r >= box_edge - gap])
            spans = spans or bool(low & high)
    return ClusterResult(gap, labels, spans)
