r"""Surface gaps between grains and the pore space around them (docs/spacing.md, "Surface
gaps and the contact distribution").

The centre-to-centre k-NN spacing is set mostly by the PC number density (docs/spacing.md,
"Baseline"); these measures look at surfaces, where the arrangement shows.

**Surface gap** of grain *i* to a set *S* of grains (its nearest surface):

.. math:: g_i = \min_{j \in S,\, j \ne i} \left(|x_i - x_j| - r_i - r_j\right)

(negative where grains overlap, never in a packing). **Contact distance** of a point
:math:`y` of the liquid (outside every grain) to *S*:

.. math:: e(y) = \min_{j \in S} \left(|y - x_j| - r_j\right);

its distribution over uniform random points of the liquid is the spherical contact
distribution (Torquato, *Random Heterogeneous Materials*, 2002, ch. 2), and its mean a
"paste film thickness".

**Poisson references.** For centres of a Poisson process of number density :math:`n` with
independent radii :math:`R` (overlapping spheres, the Boolean model), the other centres seen
from a grain are again Poisson (Slivnyak's theorem), so

.. math::

    P(g_i > g) = \exp\left(-n\, \mathrm{E}\left[\tfrac{4\pi}{3}
        \max(0, r_i + R + g)^3\right]\right),

    P(e > r \mid y \text{ in the liquid}) = \exp\left(-n\, \mathrm{E}\left[\tfrac{4\pi}{3}
        \left((R + r)^3 - R^3\right)\right]\right),

with the expectation over the radii of *S*. The excess of a packing's measure over these is
what the arrangement adds to the number density alone.

Both searches are exact: the nearest centre gives an upper bound :math:`U` of the gap, and
every grain that could beat it has its centre within :math:`U + r_i + r_{max}` (gaps) or
:math:`U + r_{max}` (contact), which a k-d tree ball query finds; the targets are split in
radius bands (factor 2), each queried only as far as its own largest radius reaches, so
that a few coarse filler grains do not widen every query. The slow twins are
``naive_surface_gaps`` and ``naive_contact_distances`` in ``tests/naive.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import CempackError

__all__ = [
    "surface_gaps",
    "contact_distances",
    "liquid_points",
    "shuffled_labels",
    "poisson_gap_survival",
    "poisson_contact_survival",
    "poisson_contact_mean",
]


def _tree(x: NDArray, box_edge: float | None, periodic: bool):  # noqa: ANN202 - a cKDTree
    from scipy.spatial import cKDTree

    if periodic and box_edge is None:
        raise CempackError("periodic gaps need box_edge")
    return cKDTree(np.mod(x, box_edge) if periodic else x, boxsize=box_edge if periodic else None)


def _checked(positions: ArrayLike, radii: ArrayLike) -> tuple[NDArray, NDArray]:
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    if r.shape[0] != x.shape[0]:
        raise CempackError(f"{x.shape[0]} positions but {r.shape[0]} radii")
    if not (np.isfinite(x).all() and np.isfinite(r).all()) or np.any(r < 0):
        raise CempackError("positions and radii must be finite, radii >= 0")
    return x, r


class _Targets:
    """The target grains: one tree of all centres (the upper bound from the nearest two) and
    one per radius band (factor 2), so that a ball query reaches only as far as the largest
    grain of its band can lie: ``U + r_y + r_max(band)``."""

    def __init__(self, x: NDArray, r: NDArray, box_edge: float | None, periodic: bool) -> None:
        self.tree = _tree(x, box_edge, periodic)  # refuses a periodic box without an edge
        self.x = np.mod(x, box_edge) if periodic else x
        self.r = r
        self.box = box_edge if periodic else None
        lo = max(float(r.min()), 1e-12)
        band = np.floor(np.log2(np.maximum(r, lo) / lo)).astype(int)
        self.bands = []
        for b in np.unique(band):
            idx = np.flatnonzero(band == b)
            self.bands.append((_tree(x[idx], box_edge, periodic), idx, float(r[idx].max())))

    def nearest(self, y: NDArray, r_y: NDArray, skip: NDArray) -> NDArray:
        """min_j |y - x_j| - r_j - r_y, skipping target ``skip[q]`` (-1: none)."""
        k = min(2, self.x.shape[0])
        d, j = self.tree.query(y, k=k)
        d, j = d.reshape(len(y), k), j.reshape(len(y), k)
        gap = d - self.r[j] - r_y[:, None]
        gap[j == skip[:, None]] = np.inf
        best = gap.min(axis=1)
        if not np.isfinite(best).all():
            raise CempackError("a grain has no other grain to measure a gap to")
        upper = best.copy()
        for tree, idx, r_max in self.bands:
            reach = np.maximum(upper + r_y + r_max, 0.0)
            cands = tree.query_ball_point(y, reach)
            lens = np.fromiter((len(c) for c in cands), dtype=np.int64, count=len(cands))
            if not lens.sum():
                continue
            c = idx[np.fromiter((j for cs in cands for j in cs), dtype=np.int64)]
            q = np.repeat(np.arange(len(y)), lens)
            diff = self.x[c] - y[q]
            if self.box is not None:
                diff -= self.box * np.round(diff / self.box)
            g = np.sqrt(np.einsum("ij,ij->i", diff, diff)) - self.r[c] - r_y[q]
            g[c == skip[q]] = np.inf
            np.minimum.at(best, q, g)
        return best


def surface_gaps(
    positions: ArrayLike,
    radii: ArrayLike,
    sources: ArrayLike | None = None,
    targets: ArrayLike | None = None,
    *,
    box_edge: float | None = None,
    periodic: bool = False,
    chunk: int = 20_000,
) -> NDArray[np.float64]:
    """The surface gap :math:`g_i` of each source grain to its nearest target grain (um).

    Parameters
    ----------
    positions : array_like (N, 3)
        Centres (um).
    radii : array_like (N,)
        Radii (um).
    sources, targets : array_like of bool (N,), optional
        Which grains are measured and which are measured to (default: all); a grain is never
        its own target.
    box_edge : float, optional
        Edge of the box (um); needed when ``periodic``.
    periodic : bool
        Minimum-image distances.
    chunk : int
        Sources per ball query.

    Returns
    -------
    ndarray
        One gap per source grain, in the order of the sources.
    """
    x, r = _checked(positions, radii)
    src = np.arange(x.shape[0]) if sources is None else np.flatnonzero(np.asarray(sources, bool))
    tgt = np.arange(x.shape[0]) if targets is None else np.flatnonzero(np.asarray(targets, bool))
    if tgt.size == 0 or (tgt.size == 1 and np.isin(tgt, src).all()):
        raise CempackError("surface gaps need at least one target grain besides the grain itself")
    targets_ = _Targets(x[tgt], r[tgt], box_edge, periodic)
    where = np.full(x.shape[0], -1)
    where[tgt] = np.arange(tgt.size)
    out = np.empty(src.size)
    for a in range(0, src.size, chunk):
        s = src[a : a + chunk]
        y = np.mod(x[s], box_edge) if periodic else x[s]
        out[a : a + chunk] = targets_.nearest(y, r[s], where[s])
    return out


def contact_distances(
    positions: ArrayLike,
    radii: ArrayLike,
    points: ArrayLike,
    targets: ArrayLike | None = None,
    *,
    box_edge: float | None = None,
    periodic: bool = False,
    chunk: int = 20_000,
) -> NDArray[np.float64]:
    """The contact distance :math:`e(y)` of each point to the nearest target surface (um;
    negative inside a target grain).

    Parameters
    ----------
    positions, radii : array_like
        Centres and radii of the grains (um).
    points : array_like (M, 3)
        The points.
    targets : array_like of bool (N,), optional
        The grains measured to (default: all).
    box_edge : float, optional
        Edge of the box (um); needed when ``periodic``.
    periodic : bool
        Minimum-image distances.
    chunk : int
        Points per ball query.

    Returns
    -------
    ndarray (M,)
    """
    x, r = _checked(positions, radii)
    tgt = np.arange(x.shape[0]) if targets is None else np.flatnonzero(np.asarray(targets, bool))
    if tgt.size == 0:
        raise CempackError("contact distances need at least one target grain")
    y_all = np.asarray(points, dtype=float).reshape(-1, 3)
    targets_ = _Targets(x[tgt], r[tgt], box_edge, periodic)
    out = np.empty(y_all.shape[0])
    for a in range(0, y_all.shape[0], chunk):
        y = y_all[a : a + chunk]
        y = np.mod(y, box_edge) if periodic else y
        out[a : a + chunk] = targets_.nearest(y, np.zeros(len(y)), np.full(len(y), -1))
    return out


def liquid_points(
    positions: ArrayLike,
    radii: ArrayLike,
    box_edge: float,
    n: int,
    *,
    seed: int = 0,
    guard: float = 0.0,
    periodic: bool = False,
) -> NDArray[np.float64]:
    """Uniform random points of the liquid (outside every grain) in the box, at least
    ``guard`` from every wall; about ``n`` of them (``n`` drawn, the ones in grains dropped).

    Parameters
    ----------
    positions, radii : array_like
        The grains.
    box_edge : float
        Edge of the box (um).
    n : int
        Points drawn.
    seed : int
        Seed of the points.
    guard : float
        Distance kept from the walls (um).
    periodic : bool
        Minimum-image distances.
    """
    if not 0 <= 2 * guard < box_edge:
        raise CempackError(f"a guard of {guard:g} um leaves nothing of a {box_edge:g} um box")
    rng = np.random.default_rng(seed)
    y = guard + rng.random((int(n), 3)) * (box_edge - 2 * guard)
    e = contact_distances(positions, radii, y, box_edge=box_edge, periodic=periodic)
    return y[e > 0]


def shuffled_labels(labels: ArrayLike, classes: ArrayLike, seed: int = 0) -> NDArray[np.bool_]:
    """The labels re-drawn at random within each size class (positions and class counts kept):
    the reference of a measure under which only the number of PC grains per class is fixed.

    Parameters
    ----------
    labels : array_like of bool
        PC or not, per grain.
    classes : array_like of int
        Size class of each grain.
    seed : int
        Seed of the permutation.
    """
    lab = np.asarray(labels, dtype=bool).copy()
    cls = np.asarray(classes)
    if cls.shape != lab.shape:
        raise CempackError("one size class per grain is needed")
    rng = np.random.default_rng(seed)
    for c in np.unique(cls):
        idx = np.flatnonzero(cls == c)
        lab[idx] = lab[rng.permutation(idx)]
    return lab


def _radius_expectation(radii: ArrayLike, f, xs: NDArray) -> NDArray:  # noqa: ANN001
    """E_R[f(R, x)] over the sample ``radii`` for each x of ``xs``: the distinct radii
    weighted by their counts (the same mean as over the sample, in one array operation)."""
    r = np.asarray(radii, dtype=float).reshape(-1)
    if r.size == 0 or np.any(r < 0):
        raise CempackError("the radius distribution needs radii >= 0")
    u, w = np.unique(r, return_counts=True)
    return f(u[None, :], xs[:, None]) @ (w / w.sum())


def poisson_gap_survival(
    g: ArrayLike, number_density: float, radii: ArrayLike, r_i: float
) -> NDArray[np.float64]:
    """:math:`P(g_i > g)` for a grain of radius ``r_i`` among Poisson centres of density
    ``number_density`` (per um3) with radii drawn from ``radii`` (the module's equation).

    Parameters
    ----------
    g : array_like
        Gaps (um).
    number_density : float
        Centres per um3 of the targets.
    radii : array_like
        A sample (or the classes, repeated by share) of the targets' radii.
    r_i : float
        The grain's radius.
    """
    gs = np.atleast_1d(np.asarray(g, dtype=float))
    vol = _radius_expectation(radii, lambda r, x: np.maximum(0.0, r_i + r + x) ** 3, gs)
    return np.exp(-number_density * 4.0 * math.pi / 3.0 * vol)


def poisson_contact_survival(
    r: ArrayLike, number_density: float, radii: ArrayLike
) -> NDArray[np.float64]:
    """:math:`P(e > r)` for points of the liquid among Poisson spheres (the Boolean model).

    Parameters
    ----------
    r : array_like
        Distances (um), >= 0.
    number_density : float
        Centres per um3.
    radii : array_like
        A sample of the radii.
    """
    rs = np.atleast_1d(np.asarray(r, dtype=float))
    vol = _radius_expectation(radii, lambda R, x: (R + x) ** 3 - R**3, rs)
    return np.exp(-number_density * 4.0 * math.pi / 3.0 * vol)


def poisson_contact_mean(number_density: float, radii: ArrayLike) -> float:
    """Mean contact distance of the liquid among Poisson spheres,
    :math:`\\int_0^\\infty P(e > r)\\,dr` (adaptive quadrature).

    Parameters
    ----------
    number_density : float
        Centres per um3.
    radii : array_like
        A sample of the radii.
    """
    from scipy.integrate import quad

    val, _ = quad(
        lambda x: float(poisson_contact_survival(x, number_density, radii)[0]), 0.0, np.inf
    )
    return float(val)
