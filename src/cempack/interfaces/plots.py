"""Every figure of cempack: matplotlib is imported when a plot is made, and the library never
chooses a backend (the command line does, for files).

Each function draws into ``ax`` when given one (a new figure otherwise) and returns the axes;
result objects have a ``plot(ax=None)`` method that calls the function here (freud style):
:meth:`cempack.psd.PSD.plot`, :meth:`cempack.simulation.spacing.SpacingResult.plot`,
:meth:`cempack.strength.LinearFit.plot`, :meth:`cempack.mix.compaction.CompactionFit.plot`,
:meth:`cempack.mix.optimize.CombinationGrid.plot`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._docs import shared
from ..errors import CempackError

__all__ = [
    "plot_grading",
    "plot_density",
    "plot_histograms",
    "plot_mean_std",
    "plot_cross_section",
    "plot_fit",
    "plot_compaction",
    "plot_grid",
    "plot_target",
    "save_figure",
]


def _label_points(ax: Any, x: NDArray, y: NDArray, labels: list[str]) -> None:
    """Label points so that labels do not collide: each label takes the first of eight
    offsets around its point whose box (in axes fractions, estimated from the text length)
    overlaps no label placed before."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    u = (x - x0) / (x1 - x0 or 1)
    v = (y - y0) / (y1 - y0 or 1)
    placed: list[tuple[float, float, float, float]] = []
    offsets = [(4, 4), (4, -10), (-4, 4), (-4, -10), (4, 12), (-4, 12), (4, -18), (-4, -18)]
    for i in np.argsort(u):
        w, h = 0.02 * len(labels[i]), 0.05
        for dx, dy in offsets:
            bx = u[i] + dx / 400 - (w if dx < 0 else 0)
            by = v[i] + dy / 300
            box = (bx, by, bx + w, by + h)
            if all(
                box[2] < b[0] or box[0] > b[2] or box[3] < b[1] or box[1] > b[3] for b in placed
            ):
                break
        placed.append(box)
        ax.annotate(
            labels[i],
            (x[i], y[i]),
            fontsize=7,
            xytext=(dx, dy),
            textcoords="offset points",
            ha="right" if dx < 0 else "left",
        )


def _axes(ax: Any, size: tuple[float, float] = (6, 4)) -> Any:
    """``ax``, or the axes of a new figure of ``size`` inches."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=size)
    return ax


def plot_density(
    psds: Sequence[Any], ax: Any = None, *, labels: Sequence[str] | None = None
) -> Any:
    """q3 densities per log of size, :math:`dQ_3 / d\\log_{10} d` (%), of PSDs, from their
    cumulative curves (differences on 80 sizes evenly spaced in log d).

    Parameters
    ----------
    psds : sequence of PSD
        Curves to draw.
    ax : matplotlib Axes, optional
        Where to draw; a new figure if None.
    labels : sequence of str, optional
        Legend labels (default: the PSD names).

    Returns
    -------
    matplotlib Axes
    """
    ax = _axes(ax, (7, 4.5))
    for k, p in enumerate(psds):
        # on an even log grid: a blend's tabulated sizes are the union of its materials',
        # unevenly spaced, and differences between them would zigzag
        x = np.geomspace(p.sizes[0], p.sizes[-1], 80)
        q = np.diff(100 * p.passing_at(x)) / np.diff(np.log10(x))
        mid = np.sqrt(x[:-1] * x[1:])
        ax.semilogx(mid, q, label=labels[k] if labels else p.name)
    ax.set_xlabel("particle size [\u00b5m]")
    ax.set_ylabel("q3 density dQ3/dlog d [%]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return ax


def plot_histograms(results: list[Any], labels: list[str], ax: Any = None) -> Any:
    """Distance histograms (probability density) of several spacing results.

    Parameters
    ----------
    results : list of SpacingResult
        Spacing results.
    labels : list of str
        A legend label each.
    ax : matplotlib Axes, optional
        Where to draw; a new figure if None.
    """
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
        ax.plot(0.5 * (ee[:-1] + ee[1:]), dens, label=f"{lab} (mean {res.mean:.2f} \u00b5m)")
    ax.set_xlabel(f"distance to the k = {results[0].k} nearest PC neighbours [\u00b5m]")
    ax.set_ylabel("probability density [1/\u00b5m]")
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
    """Mean +- std of the k-NN PC distance per mix, as the paper's Figure 6.

    Parameters
    ----------
    names : list of str
        Mix names.
    means, stds : array_like
        Mean and std of the k-NN PC distance per mix (um).
    ax : matplotlib Axes, optional
        Where to draw; a new figure if None.
    reference : array_like, optional
        Reference means (um), e.g. the paper's.
    reference_label : str
        Legend label of the reference.
    """
    ax = _axes(ax, (7, 4))
    xs = np.arange(len(names))
    m, sd = np.asarray(means, float), np.asarray(stds, float)
    ax.errorbar(xs, m, yerr=sd, fmt="o", color="0.3", capsize=4, label="simulated mean +- std")
    lo, hi = float(np.min(m - sd)), float(np.max(m + sd))
    if reference is not None:
        ref = np.asarray(reference, float)
        ax.plot(xs, ref, "r_", ms=20, mew=2, label=reference_label)
        lo, hi = min(lo, float(ref.min())), max(hi, float(ref.max()))
    pad = 0.08 * (hi - lo or 1.0)
    ax.set_ylim(lo - pad, hi + pad)  # the range of the data, not from zero: differences show
    ax.set_xticks(xs, names, rotation=30, ha="right", fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_ylabel("100-NN PC distance [\u00b5m]")
    ax.legend(fontsize=8)
    return ax


@shared
def plot_cross_section(
    positions: ArrayLike,
    radii: ArrayLike,
    material: ArrayLike,
    box_edge: float,
    z: float | None = None,
    ax: Any = None,
    names: list[str] | None = None,
    inclusions: ArrayLike | None = None,
) -> Any:
    """2D cross-section of a packing at height ``z``: circles coloured by material.

    Parameters
    ----------
    %(positions_radii)s
    material : array_like (N,)
        Material index of each particle.
    box_edge : float
        Edge of the cube (um).
    z : float, optional
        Height of the section (um); default the middle.
    ax : matplotlib Axes, optional
        Where to draw; a new figure if None.
    names : list of str, optional
        Material names for the legend.
    inclusions : array_like (M, 4), optional
        Aggregate grains (x, y, z, r in um), drawn grey where the section cuts them.
    """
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
        ax.add_collection(PatchCollection(patches, facecolor=cmap(k % 10), edgecolor="none"))
        ax.plot([], [], "o", color=cmap(k % 10), label=label)
    if inclusions is not None:
        inc = np.asarray(inclusions, dtype=float).reshape(-1, 4)
        dz = inc[:, 2] - z
        cut = np.abs(dz) < inc[:, 3]
        discs = [Circle((a, b), np.sqrt(c**2 - e**2)) for a, b, c, e in
                 zip(inc[cut, 0], inc[cut, 1], inc[cut, 3], dz[cut], strict=True)]  # fmt: skip
        if discs:
            ax.add_collection(PatchCollection(discs, facecolor="0.6", edgecolor="0.3"))
            ax.plot([], [], "o", color="0.6", label="aggregate")
    ax.set_xlim(0, box_edge)
    ax.set_ylim(0, box_edge)
    ax.set_aspect("equal")
    ax.set_xlabel("x [\u00b5m]")
    ax.set_ylabel("y [\u00b5m]")
    ax.set_title(f"cross-section at z = {z:g} um")
    ax.legend(fontsize=7, loc="upper right")
    return ax


def plot_grading(
    psds: Sequence[Any],
    ax: Any = None,
    *,
    d_min: float | None = None,
    labels: Sequence[str] | None = None,
    styles: Sequence[dict] | None = None,
) -> Any:
    """Grading curves: cumulative passing (%) against size on a log um axis.

    Parameters
    ----------
    psds : sequence of PSD
        Curves to draw (materials and blends).
    ax : matplotlib Axes, optional
        Axes to draw into; a new figure is made when omitted.
    d_min : float, optional
        Marks the lower cut of the packing simulation (paper: 6 \u00b5m) with a vertical line.
    labels : sequence of str, optional
        Legend labels (default: the PSD names).
    styles : sequence of dict, optional
        Matplotlib line styles, one per curve.

    Returns
    -------
    matplotlib Axes
    """
    ax = _axes(ax, (7, 4.5))
    for k, p in enumerate(psds):
        style = dict(styles[k]) if styles else {}
        label = labels[k] if labels else p.name
        ax.semilogx(p.sizes, 100 * p.passing, label=label, **style)
    if d_min is not None:
        ax.axvline(d_min, color="0.3", ls=":", lw=1)
        ax.annotate(
            f"d_min = {d_min:g} \u00b5m",
            (d_min, 50),
            rotation=90,
            va="center",
            ha="right",
            fontsize=8,
        )
    ax.set_xlabel("particle size [\u00b5m]")
    ax.set_ylabel("cumulative passing by volume [%]")
    ax.set_ylim(0, 100)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_eco_front(result: Any, ax: Any = None) -> Any:
    """CO2 per m3 against predicted strength: every candidate of an eco-design search
    (:class:`cempack.strength.eco.EcoResult`), its Pareto front, the target and the best.

    Parameters
    ----------
    result : EcoResult
        The search.
    ax : matplotlib Axes, optional
        Axes to draw into; a new figure is made when omitted.

    Returns
    -------
    matplotlib Axes
    """
    ax = _axes(ax, (7, 4.5))
    rows = [r for r in result.candidates if np.isfinite(r["fc_mpa"])]
    ok = [r for r in rows if r["feasible"]]
    other = [r for r in rows if not r["feasible"]]
    ax.scatter([r["fc_mpa"] for r in other], [r["co2_kg"] for r in other], s=6, c="0.75",
               label="fails a requirement")  # fmt: skip
    ax.scatter([r["fc_mpa"] for r in ok], [r["co2_kg"] for r in ok], s=8, c="C0",
               label="feasible")  # fmt: skip
    front = result.front
    ax.plot([r["fc_mpa"] for r in front], [r["co2_kg"] for r in front], "-o", c="C1", ms=3,
            label="Pareto front")  # fmt: skip
    ax.axvline(result.target_mpa, color="0.3", ls=":", lw=1, label="target")
    if result.best is not None:
        b = result.best
        ax.plot([b["fc_mpa"]], [b["co2_kg"]], "*", c="C3", ms=14, label="least " + result.objective)
    ax.set_xlabel(f"predicted strength [MPa] ({result.model})")
    ax.set_ylabel("CO2 [kg CO2-eq per m3]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return ax


@shared
def plot_fit(fit: Any, x: ArrayLike, y: ArrayLike, ax: Any = None, labels: Any = None) -> Any:
    """Scatter of the data with a :class:`cempack.strength.LinearFit`'s line and R2.

    Parameters
    ----------
    fit : LinearFit
        The fit.
    %(fit_data)s

    Returns
    -------
    matplotlib Axes
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ax = _axes(ax, (5, 3.8))
    ax.plot(x, y, "o")
    if labels is not None:
        _label_points(ax, np.asarray(x, float), np.asarray(y, float), [str(v) for v in labels])
    xs = np.linspace(x.min(), x.max(), 50)
    ax.plot(
        xs,
        fit.predict(xs),
        "-",
        label=f"y = {fit.intercept:.4g} + {fit.slope:.4g} x,  R² = {fit.r2:.3f}",
    )
    ax.set_xlabel(fit.x_name)
    ax.set_ylabel(fit.y_name)
    ax.legend(fontsize=8)
    return ax


def plot_compaction(fit: Any, ax: Any = None) -> Any:
    """Packing density against pressure of a compaction test with the fitted parabola
    (:class:`cempack.mix.compaction.CompactionFit`).

    Parameters
    ----------
    fit : CompactionFit
        The fit.
    ax : matplotlib Axes, optional
        Where to draw; a new figure if None.

    Returns
    -------
    matplotlib Axes
    """
    ax = _axes(ax, (5, 3.5))
    p = np.linspace(0, fit.pressure_mpa.max() * 1.05, 200)
    c0, c1, c2 = fit.coefficients
    ax.plot(fit.pressure_mpa, fit.packing_density, "o", label="measured")
    ax.plot(p, c0 + c1 * p + c2 * p**2, "-", label=f"quadratic, PD(0) = {c0:.3f}")
    ax.set_xlabel("pressure [MPa]")
    ax.set_ylabel("packing density [-]")
    ax.legend()
    return ax


def plot_target(fit: Any, ax: Any = None) -> Any:
    """A blend's cumulative passing against its target grading
    (:class:`cempack.mix.grading.TargetFit`), log size axis.

    Parameters
    ----------
    fit : TargetFit
        The blend closest to the target.
    ax : matplotlib Axes, optional
        Where to draw; a new figure if None.

    Returns
    -------
    matplotlib Axes
    """
    ax = _axes(ax)
    ax.semilogx(fit.sizes, 100 * fit.target, "k--", label=fit.target_name)
    label = ", ".join(f"{n} {f:.2f}" for n, f in zip(fit.names, fit.fractions, strict=True))
    ax.semilogx(fit.sizes, 100 * fit.passing, "C0-", label=f"blend: {label}")
    ax.set_xlabel("particle size [\u00b5m]")
    ax.set_ylabel("cumulative passing [%]")
    ax.set_ylim(0, 100)
    ax.set_title(f"RMS deviation {100 * fit.deviation:.2f} percentage points", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(True, which="both", alpha=0.3)
    return ax


@shared
def plot_grid(grid: Any, ax: Any = None, free: Sequence[int] | None = None) -> Any:
    """CPM packing density over a combination grid (:class:`cempack.mix.optimize.CombinationGrid`):
    a line for one free material, a ternary map for three (the others fixed).

    Parameters
    ----------
    grid : CombinationGrid
        The evaluated grid.
    %(grid_free)s

    Returns
    -------
    matplotlib Axes
    """
    import matplotlib.pyplot as plt

    var = np.flatnonzero(np.ptp(grid.fractions, axis=0) > 0) if free is None else free
    var = list(var)
    ax = _axes(ax, (6, 5))
    if len(var) == 2:
        x = grid.fractions[:, var[0]]
        order = np.argsort(x)
        ax.plot(x[order], grid.phi[order], "-o", ms=3)
        ax.set_xlabel(f"fraction of {grid.names[var[0]]} [-]")
        ax.set_ylabel(f"CPM packing density (K = {grid.K:g})")
        return ax
    if len(var) != 3:
        raise CempackError(f"a packing-density map needs 2 or 3 variable materials, got {len(var)}")
    f = grid.fractions[:, var]
    f = f / f.sum(axis=1, keepdims=True)
    x = f[:, 1] + 0.5 * f[:, 2]
    y = f[:, 2] * math.sqrt(3) / 2
    tc = ax.tricontourf(x, y, grid.phi, levels=20, cmap="viridis")
    plt.colorbar(tc, ax=ax, label=f"CPM packing density (K = {grid.K:g})", pad=0.12, shrink=0.8)
    best = int(np.argmax(grid.phi))
    ax.plot(x[best], y[best], "r*", ms=12, label=f"max {grid.phi[best]:.4f}")
    ax.plot([0, 1, 0.5, 0], [0, 0, math.sqrt(3) / 2, 0], "k-", lw=1)
    h = math.sqrt(3) / 2
    for t in (0.2, 0.4, 0.6, 0.8):  # ticks: share of each free material (of the free part)
        ax.plot([t, t - 0.015], [0, -0.026], "k-", lw=0.8)
        ax.annotate(f"{t:.1f}", (t, -0.03), ha="center", va="top", fontsize=6)
        px, py = 1 - 0.5 * t, h * t
        ax.plot([px, px + 0.022], [py, py + 0.0], "k-", lw=0.8)
        ax.annotate(f"{t:.1f}", (px + 0.025, py), ha="left", va="center", fontsize=6)
        px, py = 0.5 * (1 - t), h * (1 - t)
        ax.plot([px, px - 0.022], [py, py], "k-", lw=0.8)
        ax.annotate(f"{1 - t:.1f}", (px - 0.025, py), ha="right", va="center", fontsize=6)
    others = [k for k in range(len(grid.names)) if k not in var]
    fixed = ", ".join(f"{grid.names[k]} {float(np.mean(grid.fractions[:, k])):.2f}" for k in others)
    share = float(np.mean(grid.fractions[:, var].sum(axis=1)))
    ax.set_title(
        (f"fixed: {fixed}; " if fixed else "")
        + f"the three free materials share {share:.2f} of the solids",
        fontsize=8,
        pad=22,
    )
    for (px, py), k, off in zip(
        [(0, 0), (1, 0), (0.5, math.sqrt(3) / 2)],
        var,
        [(0, -22), (0, -22), (0, 8)],
        strict=True,
    ):
        ax.annotate(
            grid.names[k],
            (px, py),
            xytext=off,
            textcoords="offset points",
            ha="center",
            va="top" if py == 0 else "bottom",
            fontsize=8,
            fontweight="bold",
        )
    ax.set_aspect("equal")
    ax.axis("off")
    ax.legend(loc="upper right", fontsize=8)
    return ax


def save_figure(ax: Any, path: str | Path, dpi: int = 120) -> Path:
    """Save the figure of ``ax`` to ``path`` (rendered in memory, written to a temporary name,
    then renamed into place; on a full disk no temporary file is left and the file is named)
    and close it.

    Parameters
    ----------
    ax : matplotlib Axes or Figure
        What to save.
    path : str or Path
        The image file; its suffix gives the format (.png, .svg, .pdf).
    dpi : int
        Resolution of raster formats.

    Returns
    -------
    Path
    """
    import io

    import matplotlib.pyplot as plt

    from .._files import atomic_path, write_bytes

    fig = getattr(ax, "figure", ax)
    p = Path(path)
    atomic_path(p)  # refuses a folder
    fig.tight_layout()
    buf = io.BytesIO()  # rendered in memory: a full disk then fails in one place, named
    fig.savefig(buf, dpi=dpi, bbox_inches="tight", format=p.suffix[1:] or None)
    plt.close(fig)
    return write_bytes(p, buf.getvalue())
