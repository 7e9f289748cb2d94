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
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree
from scipy.special import gammaln

from .errors import CempackError

__all__ = [
    "SpacingResult",
    "knn_spacing",
    "knn_cross_spacing",
    "poisson_mean_knn_distance",
    "plot_histograms",
    "plot_mean_std",
    "plot_cross_section",
]

#: Histogram bins from 0 to the box diagonal (about 0.09 um wide in a 1000 um box).
N_BINS = 20_000


def poisson_mean_knn_distance(number_density: float, k: int = 100) -> float:
    r"""Mean distance to the first *k* neighbours of Poisson points of density ``n`` (um^-3).

    :math:`\Gamma(k + 4/3) / (\tfrac43 k \Gamma(k)) \, (3/(4\pi n))^{1/3}`; for k = 100 this is
    2.1643 n^(-1/3).

    Examples
    --------
    >>> round(poisson_mean_knn_distance(1.0, 100), 4)
    2.1643
    """
    if not number_density > 0:
        raise CempackError(f"number density must be > 0, got {number_density!r}")
    if k < 1:
        raise CempackError(f"k must be >= 1, got {k!r}")
    c = math.exp(gammaln(k + 4.0 / 3.0) - gammaln(k)) / (4.0 / 3.0 * k)
    return c * (3.0 / (4.0 * math.pi * number_density)) ** (1.0 / 3.0)


def _pooled(mean_i: NDArray, var_i: NDArray) -> tuple[float, float]:
    """Mean and std of all values pooled, from per-particle means and variances (equal k)."""
    if mean_i.size == 0:
        return math.nan, math.nan
    m = float(mean_i.mean())
    v = float(np.mean(var_i + mean_i**2) - m * m)
    return m, math.sqrt(max(v, 0.0))


def _stats(mean_i: NDArray, var_i: NDArray, hist: NDArray, edges: NDArray) -> dict[str, Any]:
    m, s = _pooled(mean_i, var_i)
    cum = np.cumsum(hist)
    pct = {}
    for q in (5, 25, 50, 75, 95):
        if cum.size and cum[-1] > 0:
            kq = int(np.searchsorted(cum, q / 100 * cum[-1]))
            pct[f"p{q}"] = float(0.5 * (edges[kq] + edges[kq + 1]))
        else:
            pct[f"p{q}"] = math.nan
    return {
        "n_particles": int(mean_i.size),
        "mean": m,
        "std": s,
        "spread": float(mean_i.std()) if mean_i.size else math.nan,
        "percentiles": pct,
    }


@dataclass(frozen=True, eq=False)
class SpacingResult:
    """k-nearest-neighbour spacing of a set of particles (see the module docstring).

    Attributes
    ----------
    k : int
        Neighbours per particle.
    mean, std : float
        The paper's figures: mean and standard deviation of all N x k distances pooled (um).
    spread : float
        Standard deviation of the per-particle mean distances (um).
    per_particle_mean, per_particle_std, kth_distance : ndarray (N,)
        Per particle: mean and std of its k distances, distance to its k-th neighbour.
    histogram, bin_edges : ndarray
        Histogram of all pooled distances.
    percentiles : dict
        p5..p95 of the pooled distances (from the histogram, to about one bin, 0.09 um in a
        1000 um box).
    guarded : dict or None
        The same statistics over the particles whose k-neighbourhood lies inside the walls.
    n_guarded : int or None
        Particles the guard-zone estimator kept.
    baseline : float
        Poisson mean of the first k neighbour distances at the same number density.
    ratio_to_baseline : float
        ``mean / baseline``.
    per_class : list of dict
        Statistics per size class (when classes were given).
    kind : str
        ``'centre'`` (centre-to-centre) or ``'surface'`` (gaps d - r_i - r_j).
    """

    k: int
    n: int
    mean: float
    std: float
    spread: float
    per_particle_mean: NDArray[np.float64]
    per_particle_std: NDArray[np.float64]
    kth_distance: NDArray[np.float64]
    histogram: NDArray[np.int64]
    bin_edges: NDArray[np.float64]
    percentiles: dict[str, float]
    number_density: float
    baseline: float
    boundary: str
    kind: str
    guarded: dict[str, Any] | None = None
    n_guarded: int | None = None
    per_class: list[dict[str, Any]] = field(default_factory=list)

    @property
    def ratio_to_baseline(self) -> float:
        """Simulated mean over the Poisson baseline at the same number density."""
        return self.mean / self.baseline

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (no per-particle arrays)."""
        return {
            "k": self.k,
            "n_particles": self.n,
            "kind": self.kind,
            "boundary": self.boundary,
            "mean_um": self.mean,
            "std_um": self.std,
            "spread_um": self.spread,
            "percentiles_um": self.percentiles,
            "number_density_per_um3": self.number_density,
            "poisson_baseline_um": self.baseline,
            "ratio_to_baseline": self.ratio_to_baseline,
            "guarded": self.guarded,
            "n_guarded": self.n_guarded,
            "per_class": self.per_class,
            "definitions": {
                "mean_um, std_um": "all N x k neighbour distances pooled (the paper's figures)",
                "spread_um": "standard deviation of the per-particle mean distances",
                "guarded": "only particles farther from every wall than their k-th neighbour",
            },
        }

    def plot(self, ax: Any = None, label: str | None = None) -> Any:
        """Histogram of the pooled distances; returns the axes."""
        return plot_histograms([self], [label or f"k = {self.k}"], ax=ax)


def _query_chunks(tree, pts, k, chunk, workers):
    for s in range(0, pts.shape[0], chunk):
        d, idx = tree.query(pts[s : s + chunk], k=k, workers=workers)
        yield s, np.atleast_2d(d), np.atleast_2d(idx)


def knn_spacing(
    positions: ArrayLike,
    k: int = 100,
    *,
    box_edge: float | None = None,
    periodic: bool = False,
    radii: ArrayLike | None = None,
    surface: bool = False,
    classes: ArrayLike | None = None,
    class_labels: list[str] | None = None,
    chunk: int = 20_000,
    workers: int | None = None,
) -> SpacingResult:
    """Distances from each particle to its ``k`` nearest neighbours among the same particles.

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
        Radii, needed for ``surface``.
    surface : bool
        Report surface-to-surface gaps d_ij - r_i - r_j of the k nearest (by centre).
    classes : array_like (N,), optional
        Size class of each particle, for per-class statistics.
    chunk : int
        Particles per query, bounding memory (chunk x (k + 1) distances at a time).
    workers : int, optional
        Threads for the tree queries (default: all cores).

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
    if periodic and box_edge is None:
        raise CempackError("a periodic spacing needs box_edge")
    if surface and radii is None:
        raise CempackError("surface gaps need the radii")
    r = None if radii is None else np.asarray(radii, dtype=float).ravel()
    L = None if box_edge is None else float(box_edge)
    workers = workers if workers is not None else (os.cpu_count() or 1)
    pts = np.mod(x, L) if periodic else x
    tree = cKDTree(pts, boxsize=L if periodic else None)

    mean_i = np.empty(n)
    var_i = np.empty(n)
    kth = np.empty(n)
    dens = n / L**3 if L is not None else n / float(np.prod(np.ptp(x, axis=0)))
    # fine uniform bins up to the box diagonal: no distance can fall outside
    diag = math.sqrt(3.0) * (L if L is not None else float(np.ptp(x, axis=0).max()))
    lo = -0.01 * diag if surface else 0.0
    edges = np.linspace(lo, diag, N_BINS + 1)
    hist = np.zeros(N_BINS, dtype=np.int64)
    guard_keep = np.zeros(n, dtype=bool)
    hist_g = np.zeros(N_BINS, dtype=np.int64)
    use_guard = L is not None and not periodic
    for s, d, idx in _query_chunks(tree, pts, k + 1, chunk, workers):
        d, idx = d[:, 1:], idx[:, 1:]  # drop the particle itself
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

    stats = _stats(mean_i, var_i, hist, edges)
    guarded = None
    n_guarded = None
    if use_guard:
        n_guarded = int(guard_keep.sum())
        guarded = _stats(mean_i[guard_keep], var_i[guard_keep], hist_g, edges)
    per_class = []
    if classes is not None:
        cls = np.asarray(classes).ravel()
        for c in np.unique(cls):
            sel = cls == c
            m, sd = _pooled(mean_i[sel], var_i[sel])
            row = {
                "class": c.item() if hasattr(c, "item") else c,
                "n_particles": int(sel.sum()),
                "mean": m,
                "std": sd,
                "spread": float(mean_i[sel].std()),
            }
            if class_labels is not None:
                row["label"] = class_labels[int(c)]
            if use_guard:
                g = sel & guard_keep
                row["guarded_mean"], row["guarded_std"] = _pooled(mean_i[g], var_i[g])
                row["n_guarded"] = int(g.sum())
            per_class.append(row)
    return SpacingResult(
        k=k,
        n=n,
        mean=stats["mean"],
        std=stats["std"],
        spread=stats["spread"],
        per_particle_mean=mean_i,
        per_particle_std=np.sqrt(var_i),
        kth_distance=kth,
        histogram=hist,
        bin_edges=edges,
        percentiles=stats["percentiles"],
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
    k: int = 100,
    *,
    box_edge: float | None = None,
    periodic: bool = False,
    workers: int | None = None,
) -> dict[str, float]:
    """Mean and std of the distances from each source (e.g. PC) to its k nearest targets
    (e.g. filler particles), pooled over all sources."""
    s = np.asarray(sources, dtype=float).reshape(-1, 3)
    t = np.asarray(targets, dtype=float).reshape(-1, 3)
    if t.shape[0] < k:
        raise CempackError(f"k = {k} cross neighbours need at least {k} targets, got {t.shape[0]}")
    L = None if box_edge is None else float(box_edge)
    if periodic and L is None:
        raise CempackError("a periodic spacing needs box_edge")
    tree = cKDTree(np.mod(t, L) if periodic else t, boxsize=L if periodic else None)
    total, total2, cnt = 0.0, 0.0, 0
    for _, d, _ in _query_chunks(
        tree, np.mod(s, L) if periodic else s, k, 20_000, workers or os.cpu_count() or 1
    ):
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


# ---------------------------------------------------------------------- figures
def _axes(ax, size=(6, 4)):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=size)
    return ax


def plot_histograms(results: list[SpacingResult], labels: list[str], ax: Any = None) -> Any:
    """Distance histograms (probability density) of several spacing results."""
    ax = _axes(ax)
    for res, lab in zip(results, labels, strict=True):
        h, e = res.histogram, res.bin_edges
        cum = np.cumsum(h) / max(h.sum(), 1)
        i0 = int(np.searchsorted(cum, 0.0005))
        i1 = int(np.searchsorted(cum, 0.9995)) + 1
        f = max(1, (i1 - i0) // 80)  # about 80 display bins over the populated range
        i1 = i0 + f * max(1, (i1 - i0 + f - 1) // f)
        hh = h[i0:i1].reshape(-1, f).sum(axis=1) if i1 <= h.size else h[i0:i1]
        ee = e[i0 : i1 + 1 : f] if i1 <= h.size else e[i0 : i1 + 1]
        dens = hh / max(h.sum(), 1) / np.diff(ee)
        ax.plot(0.5 * (ee[:-1] + ee[1:]), dens, label=f"{lab} (mean {res.mean:.2f} um)")
    ax.set_xlabel(f"distance to the k = {results[0].k} nearest PC neighbours [um]")
    ax.set_ylabel("probability density [1/um]")
    ax.legend(fontsize=7)
    return ax


def plot_mean_std(
    names: list[str],
    means: ArrayLike,
    stds: ArrayLike,
    ax: Any = None,
    reference: ArrayLike | None = None,
    reference_label: str = "paper",
) -> Any:
    """Mean +- std of the k-NN PC distance per mix, as the paper's Figure 6."""
    ax = _axes(ax, (7, 4))
    xs = np.arange(len(names))
    ax.bar(xs, means, yerr=stds, capsize=3, color="0.7", label="simulated mean +- std")
    if reference is not None:
        ax.plot(xs, reference, "r_", ms=20, mew=2, label=reference_label)
    ax.set_xticks(xs, names, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("100-NN PC distance [um]")
    ax.legend(fontsize=8)
    return ax


def plot_cross_section(
    positions: ArrayLike,
    radii: ArrayLike,
    material: ArrayLike,
    box_edge: float,
    z: float | None = None,
    ax: Any = None,
    names: list[str] | None = None,
) -> Any:
    """2D cross-section of a packing at height ``z``: circles coloured by material."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    ax = _axes(ax, (6, 6))
    x = np.asarray(positions, dtype=float)
    r = np.asarray(radii, dtype=float)
    mat = np.asarray(material)
    z = 0.5 * box_edge if z is None else z
    dz = x[:, 2] - z
    hit = np.abs(dz) < r
    rc = np.sqrt(r[hit] ** 2 - dz[hit] ** 2)
    cmap = plt.get_cmap("tab10")
    codes = np.unique(mat)
    for k, m in enumerate(codes):
        sel = mat[hit] == m
        patches = [Circle((a, b), c) for (a, b), c in zip(x[hit][sel, :2], rc[sel], strict=True)]
        label = (
            names[int(m)] if names is not None and np.issubdtype(type(m), np.integer) else str(m)
        )
        ax.add_collection(
            PatchCollection(patches, facecolor=cmap(k % 10), edgecolor="none", label=label)
        )
        ax.plot([], [], "o", color=cmap(k % 10), label=label)
    ax.set_xlim(0, box_edge)
    ax.set_ylim(0, box_edge)
    ax.set_aspect("equal")
    ax.set_xlabel("x [um]")
    ax.set_ylabel("y [um]")
    ax.set_title(f"cross-section at z = {z:g} um")
    ax.legend(fontsize=7, loc="upper right")
    return ax
