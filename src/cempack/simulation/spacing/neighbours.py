"""The neighbour query the spacing statistics are computed on (one tree, reused).

:class:`NeighbourQuery` holds the k-d tree of one set of points (the PC particles of a
packing), in a periodic box or not, and hands out their k nearest neighbours chunk by chunk
so that memory stays bounded (``chunk x k`` distances at a time). Every spacing statistic
(:mod:`cempack.simulation.spacing.statistics`) reads its distances from here.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import CempackError

__all__ = ["NeighbourQuery"]


class NeighbourQuery:
    """k-nearest-neighbour queries against a fixed set of points.

    Parameters
    ----------
    points : array_like (N, 3)
        The points (um) the neighbours are taken from.
    box_edge : float, optional
        Edge of the cubic box (um); needed when ``periodic``.
    periodic : bool
        Minimum-image distances in the periodic box.
    workers : int, optional
        Threads of each query (default: all cores).

    Examples
    --------
    >>> q = NeighbourQuery([[0, 0, 0], [1, 0, 0], [3, 0, 0]])
    >>> [(s, d.tolist()) for s, d, _ in q.chunks(k=1, exclude_self=True)]
    [(0, [[1.0], [1.0], [2.0]])]
    """

    def __init__(
        self,
        points: ArrayLike,
        box_edge: float | None = None,
        periodic: bool = False,
        workers: int | None = None,
    ) -> None:
        x = np.asarray(points, dtype=float).reshape(-1, 3)
        if periodic and box_edge is None:
            raise CempackError("a periodic spacing needs box_edge")
        self.box_edge = None if box_edge is None else float(box_edge)
        self.periodic = bool(periodic)
        self.points = np.mod(x, self.box_edge) if periodic else x
        self.workers = workers if workers is not None else (os.cpu_count() or 1)
        from scipy.spatial import cKDTree  # imported when a tree is built (periodic boxes)

        self.tree = cKDTree(self.points, boxsize=self.box_edge if periodic else None)

    @property
    def n(self) -> int:
        """Number of points."""
        return int(self.points.shape[0])

    def chunks(
        self, k: int, queries: ArrayLike | None = None, chunk: int = 20_000, exclude_self=False
    ) -> Iterator[tuple[int, NDArray[np.float64], NDArray[np.int64]]]:
        """The ``k`` nearest points of each query point, ``chunk`` query points at a time.

        Parameters
        ----------
        k : int
            Neighbours per query point.
        queries : array_like (M, 3), optional
            Query points (um); default: the points themselves.
        chunk : int
            Query points per tree query.
        exclude_self : bool
            Drop the nearest hit (the point itself, when the queries are the points).

        Yields
        ------
        start : int
            Index of the chunk's first query point.
        distances : ndarray (m, k)
            Distances (um), nearest first.
        indices : ndarray (m, k)
            Indices of the neighbours among the points.
        """
        q = self.points if queries is None else np.asarray(queries, dtype=float).reshape(-1, 3)
        if queries is not None and self.periodic:
            q = np.mod(q, self.box_edge)
        kk = k + 1 if exclude_self else k
        for s in range(0, q.shape[0], chunk):
            d, idx = self.tree.query(q[s : s + chunk], k=kk, workers=self.workers)
            d, idx = np.atleast_2d(d), np.atleast_2d(idx)
            if d.shape[1] != kk:  # k = 1 gives 1-d results per point
                d, idx = d.T, idx.T
            if exclude_self:
                d, idx = d[:, 1:], idx[:, 1:]
            yield s, d, idx
