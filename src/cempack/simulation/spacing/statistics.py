r"""PC spacing: distances from each cement particle to its k nearest cement neighbours.

The paper (section 7) computes, "for each PC particle, the distances to its 100 nearest PC
neighbours" and reports "the mean value and the standard deviation" of these distances. With
:math:`d_{ij}` the centre-to-centre distance from PC particle *i* to its *j*-th nearest PC
neighbour (:math:`j = 1..k`):

* ``mean``, ``std`` (**the paper's figures**): mean and standard deviation of all
  :math:`N k` values :math:`d_{ij}` pooled;
* ``per_particle_mean``: :math:`\bar d_i = \frac1k \sum_j d_{ij}`, and ``spread``, the standard
  deviation of :math:`\bar d_i` over the particles (how different the neighbourhoods are);
* percentiles, a histogram, and the same statistics per PC size class.

**Walls.** A particle near a wall has no neighbours beyond it, so its distances come out
too large. The guard-zone (minus-sampling) estimator keeps only particles whose distance to
every wall is at least their k-th neighbour distance, so that their whole k-neighbourhood
lies inside the box; ``guarded`` holds those statistics and ``n_guarded`` how many particles
it kept. Periodic packings need no correction.

**Baseline.** For points of a Poisson process with number density :math:`n`, the distance
to the *m*-th neighbour has mean :math:`\Gamma(m + 1/3)/\Gamma(m)\,(3/(4\pi n))^{1/3}`, so
the mean over the first *k* neighbours is

.. math::

    \bar d_{Poisson}(k) = \frac{\Gamma(k + 4/3)}{\tfrac43\, k\, \Gamma(k)}
        \left(\frac{3}{4 \pi n}\right)^{1/3},

which for *k* = 100 is :math:`2.1643\, n^{-1/3}`. The mean spacing is therefore set mostly
by the PC number density; hard spheres come out about 1 % above it, and the ratio
simulated/baseline is reported with every mean.

Definitions and why: docs/spacing.md. **Adding a statistic** is one entry in
:data:`STATISTICS` (a name with its unit, a description and a function of the per-particle
neighbourhoods) plus its test: every consumer (CLI, summary.json, sweep rows, paper.json, the
report, the optimiser) writes :meth:`SpacingResult.to_dict` or :meth:`SpacingResult.row`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..._defaults import K_NEIGHBOURS  # neighbours per PC particle (paper, section 7)
from ...errors import CempackError
from .neighbours import NeighbourQuery

__all__ = [
    "SpacingResult",
    "Neighbourhoods",
    "Statistic",
    "STATISTICS",
    "knn_spacing",
    "knn_cross_spacing",
    "poisson_mean_knn_distance",
    "K_NEIGHBOURS",
]

#: Histogram bins from 0 to the box diagonal (about 0.09 um wide in a 1000 um box).
N_BINS = 20_000


def poisson_mean_knn_distance(number_density: float, k: int = K_NEIGHBOURS) -> float:
    r"""Mean distance to the first *k* neighbours of Poisson points of density ``n``.

    :math:`\Gamma(k + 4/3) / (\tfrac43 k \Gamma(k)) \, (3/(4\pi n))^{1/3}`
    (docs/spacing.md, "Baseline"); for k = 100 this is 2.1643 n^(-1/3).

    Parameters
    ----------
    number_density : float
        Points per um3.
    k : int
        Neighbours averaged over.

    Returns
    -------
    float
        Distance (um).

    Examples
    --------
    >>> round(poisson_mean_knn_distance(1.0, 100), 4)
    2.1643
    """
    if not number_density > 0:
        raise CempackError(f"number density must be > 0, got {number_density!r}")
    if k < 1:
        raise CempackError(f"k must be >= 1, got {k!r}")
    c = math.exp(math.lgamma(k + 4.0 / 3.0) - math.lgamma(k)) / (4.0 / 3.0 * k)
    return c * (3.0 / (4.0 * math.pi * number_density)) ** (1.0 / 3.0)


@dataclass(frozen=True)
class Neighbourhoods:
    """What every statistic is computed from, for one set of particles.

    Attributes
    ----------
    mean_i, var_i : ndarray (N,)
        Mean and variance of each particle's k distances (um, um2).
    histogram : ndarray
        Counts of all N x k distances pooled, in the bins ``bin_edges`` (um).
    bin_edges : ndarray
    """

    mean_i: NDArray[np.float64]
    var_i: NDArray[np.float64]
    histogram: NDArray[np.int64]
    bin_edges: NDArray[np.float64]


def _pooled(mean_i: NDArray, var_i: NDArray) -> tuple[float, float]:
    """Mean and std of all values pooled, from per-particle means and variances (equal k)."""
    if mean_i.size == 0:
        return math.nan, math.nan
    m = float(mean_i.mean())
    v = float(np.mean(var_i + mean_i**2) - m * m)
    return m, math.sqrt(max(v, 0.0))


def _percentiles(nb: Neighbourhoods) -> dict[str, float]:
    cum = np.cumsum(nb.histogram)
    edges = nb.bin_edges
    pct = {}
    for q in (5, 25, 50, 75, 95):
        if cum.size and cum[-1] > 0:
            kq = int(np.searchsorted(cum, q / 100 * cum[-1]))
            pct[f"p{q}"] = float(0.5 * (edges[kq] + edges[kq + 1]))
        else:
            pct[f"p{q}"] = math.nan
    return pct


@dataclass(frozen=True)
class Statistic:
    """One spacing statistic: its key in :meth:`SpacingResult.to_dict` (unit included), what
    it means, and how it is computed from the :class:`Neighbourhoods`."""

    name: str
    description: str
    compute: Callable[[Neighbourhoods], Any]


#: The spacing statistics, computed for all particles, for the guard zone and per size class.
STATISTICS: tuple[Statistic, ...] = (
    Statistic(
        "mean_um",
        "mean of all N x k neighbour distances pooled (the paper's figure)",
        lambda nb: _pooled(nb.mean_i, nb.var_i)[0],
    ),
    Statistic(
        "std_um",
        "standard deviation of all N x k neighbour distances pooled (the paper's figure)",
        lambda nb: _pooled(nb.mean_i, nb.var_i)[1],
    ),
    Statistic(
        "spread_um",
        "standard deviation of the per-particle mean distances",
        lambda nb: float(nb.mean_i.std()) if nb.mean_i.size else math.nan,
    ),
    Statistic(
        "percentiles_um",
        "p5, p25, p50, p75, p95 of the pooled distances (to one histogram bin)",
        _percentiles,
    ),
)


def _statistics(nb: Neighbourhoods) -> dict[str, Any]:
    return {"n_particles": int(nb.mean_i.size), **{s.name: s.compute(nb) for s in STATISTICS}}


@dataclass(frozen=True, eq=False)
class SpacingResult:
    """k-nearest-neighbour spacing of a set of particles (see the module docstring).

    Attributes
    ----------
    k : int
        Neighbours per particle.
    n : int
        Particles.
    statistics : dict
        :data:`STATISTICS` over all particles (``mean_um``, ``std_um``, ...).
    per_particle_mean, per_particle_std, kth_distance : ndarray (N,)
        Per particle: mean and std of its k distances, distance to its k-th neighbour (um).
    histogram, bin_edges : ndarray
        Histogram of all pooled distances (bins in um).
    number_density : float
        Particles per um3 of the box (or of their bounding box without one).
    baseline : float
        Poisson mean of the first k neighbour distances at the same number density (um).
    boundary : str
        ``walls``, ``periodic`` or ``none`` (no box given).
    kind : str
        ``'centre'`` (centre-to-centre) or ``'surface'`` (gaps d - r_i - r_j).
    guarded : dict or None
        :data:`STATISTICS` over the particles whose k-neighbourhood lies inside the walls.
    n_guarded : int or None
        Particles the guard-zone estimator kept.
    per_class : list of dict
        Statistics per size class (when classes were given).
    """

    k: int
    n: int
    statistics: dict[str, Any]
    per_particle_mean: NDArray[np.float64]
    per_particle_std: NDArray[np.float64]
    kth_distance: NDArray[np.float64]
    histogram: NDArray[np.int64]
    bin_edges: NDArray[np.float64]
    number_density: float
    baseline: float
    boundary: str
    kind: str
    guarded: dict[str, Any] | None = None
    n_guarded: int | None = None
    per_class: list[dict[str, Any]] = field(default_factory=list)

    @property
    def mean(self) -> float:
        """The paper's mean: all N x k distances pooled (um)."""
        return self.statistics["mean_um"]

    @property
    def std(self) -> float:
        """The paper's standard deviation of all N x k distances pooled (um)."""
        return self.statistics["std_um"]

    @property
    def spread(self) -> float:
        """Standard deviation of the per-particle mean distances (um)."""
        return self.statistics["spread_um"]

    @property
    def percentiles(self) -> dict[str, float]:
        """p5..p95 of the pooled distances (um)."""
        return self.statistics["percentiles_um"]

    @property
    def ratio_to_baseline(self) -> float:
        """Simulated mean over the Poisson baseline at the same number density."""
        return self.mean / self.baseline

    def to_dict(self) -> dict[str, Any]:
        """The one JSON-friendly record of the result (no per-particle arrays), written by
        every consumer: the CLI, summary.json, paper.json, the report, the optimiser."""
        return {
            "k": self.k,
            "n_particles": self.n,
            "kind": self.kind,
            "boundary": self.boundary,
            **self.statistics,
            "number_density_per_um3": self.number_density,
            "poisson_baseline_um": self.baseline,
            "ratio_to_baseline": self.ratio_to_baseline,
            "guarded": self.guarded,
            "n_guarded": self.n_guarded,
            "per_class": self.per_class,
            "definitions": {
                **{s.name: s.description for s in STATISTICS},
                "guarded": "the same over the particles farther from every wall than their "
                "k-th neighbour",
                "poisson_baseline_um": "mean of the first k neighbour distances of Poisson "
                "points at the same number density",
            },
        }

    def row(self, prefix: str = "spacing_") -> dict[str, Any]:
        """:meth:`to_dict` flattened to one table row (sweeps' results.parquet): scalars as
        ``prefix + key``, nested dicts joined with ``_`` (``spacing_guarded_mean_um``,
        ``spacing_percentiles_um_p50``); per-class rows and definitions left out.

        Parameters
        ----------
        prefix : str
            Prefix of every column name.

        Returns
        -------
        dict
        """
        out: dict[str, Any] = {}

        def walk(d: dict[str, Any], pre: str) -> None:
            for key, v in d.items():
                if key in ("per_class", "definitions"):
                    continue
                if isinstance(v, dict):
                    walk(v, f"{pre}{key}_")
                else:
                    out[f"{pre}{key}"] = v

        walk(self.to_dict(), prefix)
        return out

    def coarse_histogram(self, bins: int = 80) -> dict[str, list[float]]:
        """:attr:`histogram` merged into at most about ``bins`` bins over the distances that
        occur (the fine bins summed in equal groups, so nothing is re-counted or lost).

        Parameters
        ----------
        bins : int
            Bins wanted over the occupied range (from the first to the last non-empty bin).

        Returns
        -------
        dict
            ``bin_edges_um`` (a subset of :attr:`bin_edges`) and ``counts``, which sum to
            the same ``n x k`` distances as :attr:`histogram`.
        """
        if bins < 1:
            raise ValueError(f"bins must be >= 1, got {bins}")
        nz = np.flatnonzero(self.histogram)
        if nz.size == 0:
            return {"bin_edges_um": self.bin_edges[:2].tolist(), "counts": [0]}
        lo, hi = int(nz[0]), int(nz[-1]) + 1
        group = max(1, -(-(hi - lo) // bins))
        hi = min(lo + group * (-(-(hi - lo) // group)), self.histogram.size)
        counts = np.add.reduceat(self.histogram[lo:hi], np.arange(0, hi - lo, group))
        edges = np.append(self.bin_edges[lo:hi:group], self.bin_edges[hi])
        return {"bin_edges_um": edges.tolist(), "counts": counts.tolist()}

    def plot(self, ax: Any = None, label: str | None = None) -> Any:
        """Histogram of the pooled distances (:func:`cempack.interfaces.plots.plot_histograms`).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw; a new figure if None.
        label : str, optional
            Legend label.

        Returns
        -------
        matplotlib Axes
        """
        from ...interfaces.plots import plot_histograms

        return plot_histograms([self], [label or f"k = {self.k}"], ax=ax)


def _cell_stats(
    x: NDArray,
    r: NDArray | None,
    k: int,
    L: float | None,
    surface: bool,
    guard: bool,
    edges: NDArray,
    workers: int | None,
) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
    """:func:`cempack.simulation.spacing._knn_kernels.knn_stats` on a cell grid of about one point
    per cell over the box (or the points' bounding cube), on ``workers`` threads (default: the
    CPUs this process may run on), results in the points' order."""
    from concurrent.futures import ThreadPoolExecutor

    from ._knn_kernels import KnnCells, KnnOut, KnnQuery, build_cells, knn_stats

    n = x.shape[0]
    lo = 0.0 if L is not None else float(x.min())
    extent = L if L is not None else max(float(x.max()) - lo, 1e-12)
    spacing = extent / n ** (1.0 / 3.0)
    nc = max(1, min(int(extent / spacing), 1024))
    c = extent / nc
    kth_guess = spacing * (k / (4.0 / 3.0 * math.pi)) ** (1.0 / 3.0)
    h0 = max(1, math.ceil(kth_guess / c))
    order, start = build_cells(x, lo, c, nc)
    xs = np.ascontiguousarray(x[order])
    rs = np.ascontiguousarray(r[order]) if r is not None else np.zeros(n)
    from ...limits import available_cpus

    threads = max(1, int(workers) if workers is not None else available_cpus())
    mean, var, kth = np.empty(n), np.empty(n), np.empty(n)
    keep = np.zeros(n, dtype=bool)
    # a few ranges per thread, so that a thread with costly points (near the walls) does
    # not hold the others up; each range has its own histograms
    bounds = np.linspace(0, n, 4 * threads + 1).astype(np.int64)
    nb = edges.size - 1
    hists = np.zeros((bounds.size - 1, 2, nb), dtype=np.int64)
    cells = KnnCells(xs, rs, start, lo, c, nc)
    query = KnnQuery(k, h0, surface, L if L is not None else 0.0, guard, edges)

    def one(i: int) -> None:
        out = KnnOut(mean, var, kth, keep, hists[i, 0], hists[i, 1])
        knn_stats(cells, query, bounds[i], bounds[i + 1], out)

    if threads == 1:
        for i in range(bounds.size - 1):
            one(i)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(one, range(bounds.size - 1)))
    out = []
    for a in (mean, var, kth, keep):
        b = np.empty_like(a)
        b[order] = a
        out.append(b)
    hist = hists[:, 0].sum(axis=0)
    hist_g = hists[:, 1].sum(axis=0)
    return out[0], out[1], out[2], out[3], hist, hist_g


def _checked(x, n, box_edge, radii, surface):
    """The radii and box edge of :func:`knn_spacing`, checked (one sentence per fault)."""
    if surface and radii is None:
        raise CempackError("surface gaps need the radii")
    r = None if radii is None else np.asarray(radii, dtype=float).ravel()
    L = None if box_edge is None else float(box_edge)
    if not np.all(np.isfinite(x)):
        raise CempackError("positions hold values that are not finite (NaN or inf)")
    if L is not None:
        if not (math.isfinite(L) and L > 0):
            raise CempackError(f"box_edge must be a positive size in um, got {box_edge!r}")
        if np.any(x < 0) or np.any(x > L):
            raise CempackError(f"positions lie outside the box [0, {L:g}] um")
    if r is not None:
        if r.size != n:
            raise CempackError(f"{r.size} radii for {n} positions")
        if not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise CempackError("radii must be positive and finite")
    return r, L


def _tree_stats(x, r, k, L, periodic, surface, use_guard, edges, chunk, workers):
    """Per-particle statistics and histograms of :func:`knn_spacing` from k-d tree queries
    in chunks (any boundary); the same outputs as :func:`_cell_stats`."""
    n = x.shape[0]
    mean_i, var_i, kth = np.empty(n), np.empty(n), np.empty(n)
    hist = np.zeros(N_BINS, dtype=np.int64)
    guard_keep = np.zeros(n, dtype=bool)
    hist_g = np.zeros(N_BINS, dtype=np.int64)
    query = NeighbourQuery(x, L, periodic, workers)
    for s, d, idx in query.chunks(k, chunk=chunk, exclude_self=True):
        rows = slice(s, s + d.shape[0])
        dk_centre = d[:, -1].copy()
        if surface:
            d = d - r[rows, None] - r[idx]
        mean_i[rows] = d.mean(axis=1)
        var_i[rows] = d.var(axis=1)
        kth[rows] = d[:, -1]
        hist += np.histogram(d.ravel(), bins=edges)[0]
        if use_guard:
            c = x[rows]
            wall = np.minimum(c.min(axis=1), (L - c).min(axis=1))
            keep = wall >= dk_centre
            guard_keep[rows] = keep
            if keep.any():
                hist_g += np.histogram(d[keep].ravel(), bins=edges)[0]
    return mean_i, var_i, kth, guard_keep, hist, hist_g


def _per_class(classes, class_labels, mean_i, var_i, guard_keep, edges):
    """The statistics of :func:`knn_spacing` per size class (and within the guard zone when
    ``guard_keep`` is given)."""
    cls = np.asarray(classes).ravel()
    no_hist = np.zeros(0, dtype=np.int64)
    per_class = []
    for c in np.unique(cls):
        sel = cls == c
        row = {"class": c.item() if hasattr(c, "item") else c}
        if class_labels is not None:
            row["label"] = class_labels[int(c)]
        st = _statistics(Neighbourhoods(mean_i[sel], var_i[sel], no_hist, edges))
        row.update({key: v for key, v in st.items() if key != "percentiles_um"})
        if guard_keep is not None:
            g = sel & guard_keep
            gst = _statistics(Neighbourhoods(mean_i[g], var_i[g], no_hist, edges))
            row["guarded"] = {key: v for key, v in gst.items() if key != "percentiles_um"}
        per_class.append(row)
    return per_class


def knn_spacing(
    positions: ArrayLike,
    k: int = K_NEIGHBOURS,
    *,
    box_edge: float | None = None,
    periodic: bool = False,
    radii: ArrayLike | None = None,
    surface: bool = False,
    classes: ArrayLike | None = None,
    class_labels: list[str] | None = None,
    chunk: int = 20_000,
    workers: int | None = None,
    method: str = "auto",
) -> SpacingResult:
    """Distances from each particle to its ``k`` nearest neighbours among the same particles
    (paper, section 7; docs/spacing.md).

    Parameters
    ----------
    positions : array_like (N, 3)
        Centres (um) of the particles of one type (e.g. the PC particles).
    k : int
        Neighbours per particle (the paper: 100).
    box_edge : float, optional
        Edge of the cubic container (um); needed for ``periodic`` and the guard zone.
    periodic : bool
        Minimum-image distances in a periodic box of edge ``box_edge``.
    radii : array_like (N,), optional
        Radii (um), needed for ``surface``.
    surface : bool
        Report surface-to-surface gaps d_ij - r_i - r_j of the k nearest (by centre).
    classes : array_like (N,), optional
        Size class of each particle, for per-class statistics.
    class_labels : list of str, optional
        A label per class index, written into the per-class rows.
    chunk : int
        Particles per query, bounding memory (chunk x (k + 1) distances at a time).
    workers : int, optional
        Threads (default: the CPUs this process may run on, :func:`available_cpus`).
    method : {'auto', 'cells', 'tree'}
        ``cells``: the cell-list kernel (:mod:`cempack.simulation.spacing._knn_kernels`), statistics
        in the same pass; ``tree``: scipy's k-d tree, ``chunk`` points at a time; ``auto``:
        cells for walls or no box, the tree for a periodic box.

    Returns
    -------
    SpacingResult

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> s = knn_spacing(rng.random((2000, 3)) * 100.0, k=10, box_edge=100.0, periodic=True)
    >>> 0.95 < s.ratio_to_baseline < 1.05
    True
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    n = x.shape[0]
    k = int(k)
    if k < 1:
        raise CempackError(f"k must be >= 1, got {k}")
    if n < k + 1:
        raise CempackError(f"k = {k} neighbours need at least {k + 1} particles, got {n}")
    r, L = _checked(x, n, box_edge, radii, surface)
    # the box, or without one the points' bounding box
    extent = np.full(3, L) if L is not None else np.ptp(x, axis=0)
    volume = float(np.prod(extent))
    if not volume > 0.0:
        raise CempackError(
            "the positions span no volume (all on one plane, line or point); give box_edge"
        )
    dens = n / volume
    # fine uniform bins up to the box diagonal: no distance can fall outside
    diag = math.sqrt(3.0) * float(extent.max())
    lo = -0.01 * diag if surface else 0.0
    edges = np.linspace(lo, diag, N_BINS + 1)
    use_guard = L is not None and not periodic
    if method not in ("auto", "cells", "tree"):
        raise CempackError(f"method must be 'auto', 'cells' or 'tree', got {method!r}")
    if method == "cells" and periodic:
        raise CempackError("the cell-list kernel has walls, not a periodic box: method='tree'")
    cells = method == "cells" or (method == "auto" and not periodic)
    if cells:  # the cell-list kernel, statistics in the same pass
        mean_i, var_i, kth, guard_keep, hist, hist_g = _cell_stats(
            x, r, k, L, surface, use_guard, edges, workers
        )
    else:  # the k-d tree, in chunks
        mean_i, var_i, kth, guard_keep, hist, hist_g = _tree_stats(
            x, r, k, L, periodic, surface, use_guard, edges, chunk, workers
        )

    stats = _statistics(Neighbourhoods(mean_i, var_i, hist, edges))
    guarded = None
    n_guarded = None
    if use_guard:
        n_guarded = int(guard_keep.sum())
        guarded = _statistics(Neighbourhoods(mean_i[guard_keep], var_i[guard_keep], hist_g, edges))
    per_class = (
        []
        if classes is None
        else _per_class(
            classes, class_labels, mean_i, var_i, guard_keep if use_guard else None, edges
        )
    )
    return SpacingResult(
        k=k,
        n=n,
        statistics={key: v for key, v in stats.items() if key != "n_particles"},
        per_particle_mean=mean_i,
        per_particle_std=np.sqrt(var_i),
        kth_distance=kth,
        histogram=hist,
        bin_edges=edges,
        number_density=float(dens),
        baseline=poisson_mean_knn_distance(dens, k),
        boundary="periodic" if periodic else ("walls" if L is not None else "none"),
        kind="surface" if surface else "centre",
        guarded=guarded,
        n_guarded=n_guarded,
        per_class=per_class,
    )


def knn_cross_spacing(
    sources: ArrayLike,
    targets: ArrayLike,
    k: int = K_NEIGHBOURS,
    *,
    box_edge: float | None = None,
    periodic: bool = False,
    workers: int | None = None,
) -> dict[str, float]:
    """Mean and std of the distances from each source (e.g. PC) to its k nearest targets
    (e.g. filler particles), pooled over all sources.

    Parameters
    ----------
    sources, targets : array_like (N, 3), (M, 3)
        Centres (um).
    k : int
        Target neighbours per source.
    box_edge : float, optional
        Edge of the cube (um), needed for ``periodic``.
    periodic : bool
        Minimum-image distances.
    workers : int, optional
        Threads of the queries (default: all cores).

    Returns
    -------
    dict
        ``k``, ``n_sources``, ``mean_um``, ``std_um``.
    """
    s = np.asarray(sources, dtype=float).reshape(-1, 3)
    t = np.asarray(targets, dtype=float).reshape(-1, 3)
    if t.shape[0] < k:
        raise CempackError(f"k = {k} cross neighbours need at least {k} targets, got {t.shape[0]}")
    query = NeighbourQuery(t, box_edge, periodic, workers)
    total, total2, cnt = 0.0, 0.0, 0
    for _, d, _ in query.chunks(k, queries=s):
        total += float(d.sum())
        total2 += float(np.sum(d * d))
        cnt += d.size
    m = total / cnt
    return {
        "k": k,
        "n_sources": int(s.shape[0]),
        "mean_um": m,
        "std_um": math.sqrt(max(total2 / cnt - m * m, 0.0)),
    }
