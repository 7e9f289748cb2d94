"""Combinations and optimisation of blends by CPM packing density (paper, section 3).

* :func:`simplex_grid` enumerates every blend of ``n`` materials on a simplex grid (fractions
  multiples of ``step``), with per-material bounds and fixed fractions.
* :func:`combination_grid` evaluates the CPM on every blend, "the real packing density for every
  useful combination" (paper, section 3), vectorised and compiled
  (:class:`cempack.mix.cpm.BlendEvaluator`), and sorts by packing density.
* :func:`maximize_packing` maximises the packing density with scipy (SLSQP), for example at a
  fixed PC fraction.
* :func:`blend_for_target` finds the filler blend that keeps the packing density at a target
  while the PC fraction is reduced, the design idea of the paper's series 2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._docs import shared
from ..errors import CempackError
from .cpm import DEFAULT_K
from .materials import CLASSES_PER_DECADE, Material, Mix

__all__ = [
    "simplex_grid",
    "combination_grid",
    "GridResult",
    "maximize_packing",
    "blend_for_target",
    "BlendResult",
    "BlendSearch",
    "blend_search",
    "MAX_GRID_ROWS",
]

#: Largest grid :func:`simplex_grid` builds (rows); beyond it the step must be coarser.
MAX_GRID_ROWS = 20_000_000


def _bounds(n: int, lower: ArrayLike | None, upper: ArrayLike | None) -> tuple[NDArray, NDArray]:
    lo = np.zeros(n) if lower is None else np.asarray(lower, dtype=float)
    hi = np.ones(n) if upper is None else np.asarray(upper, dtype=float)
    if lo.shape != (n,) or hi.shape != (n,):
        raise CempackError(f"bounds need one value per material ({n})")
    for k in range(n):
        if not (0 <= lo[k] <= hi[k] <= 1):
            raise CempackError(
                f"bounds of material {k}: need 0 <= min <= max <= 1, got min={lo[k]:g}, "
                f"max={hi[k]:g}"
            )
    if lo.sum() > 1 + 1e-9 or hi.sum() < 1 - 1e-9:
        raise CempackError(
            f"bounds admit no blend: minima sum to {lo.sum():g}, maxima to {hi.sum():g}"
        )
    return lo, hi


def simplex_grid(
    n: int,
    step: float,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    fixed: dict[int, float] | None = None,
) -> NDArray[np.float64]:
    """All blends of ``n`` materials whose fractions are multiples of ``step`` and sum to 1.

    Parameters
    ----------
    n : int
        Number of materials.
    step : float
        Grid step as a fraction (0.02 for 2 %); ``1/step`` must be an integer.
    lower, upper : array_like, optional
        Per-material bounds on the fraction (inclusive).
    fixed : dict, optional
        ``{material index: fraction}`` held fixed (need not lie on the grid); the other
        fractions are multiples of ``step`` summing to the remainder, which must itself be a
        multiple of ``step``.

    Returns
    -------
    ndarray of shape (n_blends, n)

    Examples
    --------
    >>> simplex_grid(3, 0.5).tolist()  # doctest: +NORMALIZE_WHITESPACE
    [[0.0, 0.0, 1.0], [0.0, 0.5, 0.5], [0.0, 1.0, 0.0],
     [0.5, 0.0, 0.5], [0.5, 0.5, 0.0], [1.0, 0.0, 0.0]]
    """
    if n < 1:
        raise CempackError(f"need at least one material, got {n}")
    if not (0 < step <= 1) or abs(round(1 / step) * step - 1) > 1e-9:
        raise CempackError(f"step must divide 1 into whole parts (e.g. 0.02), got {step!r}")
    units = round(1 / step)
    lo, hi = _bounds(n, lower, upper)
    fixed = dict(fixed or {})
    free = [k for k in range(n) if k not in fixed]
    for k, v in fixed.items():
        if not 0 <= k < n:
            raise CempackError(f"fixed material index {k} is out of range 0..{n - 1}")
        if not lo[k] - 1e-12 <= v <= hi[k] + 1e-12:
            raise CempackError(f"fixed fraction {v:g} of material {k} is outside its bounds")
    remainder = 1.0 - sum(fixed.values())
    if remainder < -1e-12:
        raise CempackError(f"fixed fractions sum to {1 - remainder:g}, more than 1")
    if not free:
        if abs(remainder) > 1e-9:
            raise CempackError(f"all fractions fixed but they sum to {1 - remainder:g}, not 1")
        return np.array([[fixed[k] for k in range(n)]])
    total = remainder * units
    if abs(total - round(total)) > 1e-6:
        raise CempackError(
            f"fixed fractions leave {remainder:g} for the other materials, not a multiple of "
            f"step {step:g}"
        )
    total = round(total)
    lo_u = np.ceil(lo[free] * units - 1e-9).astype(np.int64)
    hi_u = np.floor(hi[free] * units + 1e-9).astype(np.int64)
    m = len(free)
    count = math.comb(total + m - 1, m - 1)
    if count > MAX_GRID_ROWS:
        raise CempackError(
            f"the grid would hold {count:,} blends (more than {MAX_GRID_ROWS:,}); use a "
            "coarser step or bounds"
        )
    rows = np.zeros((1, 0), dtype=np.int64)
    rem = np.array([total], dtype=np.int64)
    for k in range(m - 1):
        rest_lo, rest_hi = lo_u[k + 1 :].sum(), hi_u[k + 1 :].sum()
        vmin = np.maximum(lo_u[k], rem - rest_hi)
        vmax = np.minimum(hi_u[k], rem - rest_lo)
        cnt = np.maximum(vmax - vmin + 1, 0)
        idx = np.repeat(np.arange(rem.size), cnt)
        start = np.repeat(np.cumsum(cnt) - cnt, cnt)
        v = vmin[idx] + (np.arange(idx.size) - start)
        rows = np.column_stack([rows[idx], v])
        rem = rem[idx] - v
    ok = (rem >= lo_u[-1]) & (rem <= hi_u[-1])
    rows = np.column_stack([rows[ok], rem[ok]])
    out = np.zeros((rows.shape[0], n))
    out[:, free] = rows / units
    for k, v in fixed.items():
        out[:, k] = v
    return out


@dataclass(frozen=True, eq=False)
class GridResult:
    """CPM packing density of every blend of a grid, sorted by ``phi`` (largest first).

    Attributes
    ----------
    names : list of str
        Material names (columns of ``fractions``).
    fractions : ndarray (n_blends, n_materials)
        Solid volume fractions of each blend.
    gamma, phi : ndarray
        Virtual and actual packing density of each blend.
    K : float
        Compaction index used.
    """

    names: list[str]
    fractions: NDArray[np.float64]
    gamma: NDArray[np.float64]
    phi: NDArray[np.float64]
    K: float

    def table(self, top: int = 10) -> list[dict[str, Any]]:
        """The ``top`` densest blends as rows of dicts.

        Parameters
        ----------
        top : int
            Rows, densest first.
        """
        rows = []
        for r in range(min(top, self.phi.size)):
            row = {name: float(self.fractions[r, k]) for k, name in enumerate(self.names)}
            row.update(gamma=float(self.gamma[r]), phi=float(self.phi[r]))
            rows.append(row)
        return rows

    @shared
    def plot(self, ax: Any = None, free: Sequence[int] | None = None) -> Any:
        """Packing density over the grid: a line for one free material, a ternary map for
        three (:func:`cempack.interfaces.plots.plot_grid`).

        Parameters
        ----------
        %(grid_free)s

        Returns
        -------
        matplotlib Axes
        """
        from ..interfaces.plots import plot_grid

        return plot_grid(self, ax=ax, free=free)


def _mix(materials: Sequence[Material], classes_per_decade: int) -> Mix:
    n = len(materials)
    return Mix(materials, [1.0 / n] * n, name="grid", classes_per_decade=classes_per_decade)


def combination_grid(
    materials: Sequence[Material],
    step: float = 0.02,
    K: float = DEFAULT_K,
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    fixed: dict[int, float] | None = None,
    classes_per_decade: int = CLASSES_PER_DECADE,
) -> GridResult:
    """CPM packing density of every blend on a simplex grid, densest first.

    Parameters
    ----------
    materials : sequence of Material
    step : float
        Grid step as a fraction of the solids (0.02 = 2 %).
    K : float
        Compaction index (paper: 9).
    lower, upper, fixed
        Bounds and fixed fractions, as for :func:`simplex_grid`.
    classes_per_decade : int
        CPM size classes per decade.

    Returns
    -------
    GridResult
    """
    grid = simplex_grid(len(materials), step, lower, upper, fixed)
    ev = _mix(materials, classes_per_decade).evaluator()
    gamma, phi = ev.evaluate(grid, K)
    order = np.argsort(-phi, kind="stable")
    return GridResult(
        names=[m.name for m in materials],
        fractions=grid[order],
        gamma=gamma[order],
        phi=phi[order],
        K=float(K),
    )


@dataclass(frozen=True, eq=False)
class BlendResult:
    """An optimised blend."""

    names: list[str]
    fractions: NDArray[np.float64]
    phi: float
    gamma: float
    success: bool
    message: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return {
            "fractions": dict(zip(self.names, (float(v) for v in self.fractions), strict=True)),
            "phi": self.phi,
            "gamma": self.gamma,
            "success": self.success,
            "message": self.message,
        }


def _slsqp(
    materials: Sequence[Material],
    K: float,
    objective,
    extra_constraints,
    lower: ArrayLike | None,
    upper: ArrayLike | None,
    fixed: dict[int, float] | None,
    start: NDArray,
    classes_per_decade: int,
) -> tuple[NDArray, Any]:
    from scipy.optimize import minimize

    n = len(materials)
    lo, hi = _bounds(n, lower, upper)
    fixed = dict(fixed or {})
    free = [k for k in range(n) if k not in fixed]
    remainder = 1.0 - sum(fixed.values())
    ev = _mix(materials, classes_per_decade).evaluator()

    def full(x: NDArray) -> NDArray:
        f = np.zeros(n)
        f[free] = np.where(x > 1e-12, x, 0.0)  # SLSQP may step a hair below 0
        for k, v in fixed.items():
            f[k] = v
        return f / f.sum()

    def phi_of(x: NDArray) -> float:
        return float(ev.evaluate(full(x)[None, :], K)[1][0])

    cons = [{"type": "eq", "fun": lambda x: np.sum(x) - remainder}]
    cons += [dict(c, fun=(lambda x, g=c["fun"]: g(phi_of(x)))) for c in extra_constraints]
    res = minimize(
        lambda x: objective(x, phi_of(x)),
        start[free],
        method="SLSQP",
        bounds=list(zip(lo[free], hi[free], strict=True)),
        constraints=cons,
        options={"ftol": 1e-12, "maxiter": 500},
    )
    f = full(res.x)
    return f, res


def maximize_packing(
    materials: Sequence[Material],
    K: float = DEFAULT_K,
    *,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    fixed: dict[int, float] | None = None,
    start_step: float = 0.05,
    classes_per_decade: int = CLASSES_PER_DECADE,
) -> BlendResult:
    """The blend of maximum CPM packing density (SLSQP from the best grid point).

    ``fixed`` holds e.g. the PC fraction: ``{0: 0.28}``. A coarse grid of the free fractions
    (multiples of ``start_step`` of what the fixed ones leave) gives the starting point, so
    the result is never worse than that grid's best blend.

    Parameters
    ----------
    materials : list of Material
        The materials.
    K : float
        Compaction index.
    lower, upper : sequence of float, optional
        Bounds of each fraction.
    fixed : dict, optional
        {material index: fixed fraction}.
    start_step : float
        Step of the grid that gives the starting blend.
    classes_per_decade : int
        CPM size classes per decade.
    """
    n = len(materials)
    lo, hi = _bounds(n, lower, upper)
    fixed = dict(fixed or {})
    free = [k for k in range(n) if k not in fixed]
    remainder = 1.0 - sum(fixed.values())
    # starting grid: the free fractions as multiples of start_step of the remainder
    sub = simplex_grid(
        len(free),
        start_step,
        np.minimum(lo[free] / remainder, 1.0),
        np.minimum(hi[free] / remainder, 1.0),
    )
    starts = np.zeros((sub.shape[0], n))
    starts[:, free] = sub * remainder
    for k, v in fixed.items():
        starts[:, k] = v
    ev = _mix(materials, classes_per_decade).evaluator()
    g0, p0 = ev.evaluate(starts, K)
    best = int(np.argmax(p0))
    f, res = _slsqp(
        materials,
        K,
        lambda x, phi: -phi,
        [],
        lower,
        upper,
        fixed,
        starts[best],
        classes_per_decade,
    )
    gamma, phi = ev.evaluate(f[None, :], K)
    if phi[0] < p0[best]:
        f, gamma, phi = starts[best], g0[best : best + 1], p0[best : best + 1]
    return BlendResult(
        [m.name for m in materials],
        f,
        float(phi[0]),
        float(gamma[0]),
        bool(res.success),
        str(res.message),
    )


def blend_for_target(
    materials: Sequence[Material],
    target_phi: float,
    K: float = DEFAULT_K,
    *,
    fixed: dict[int, float],
    reference: ArrayLike | None = None,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    classes_per_decade: int = CLASSES_PER_DECADE,
) -> BlendResult:
    """The blend closest to ``reference`` whose packing density equals ``target_phi``.

    For the paper's series 2: hold the PC fraction (``fixed={pc_index: 0.22}``) and find the
    filler blend that keeps the CPM packing density at the target, changing the fillers as
    little as possible from ``reference`` (default: the densest blend at that PC fraction).

    Parameters
    ----------
    materials : list of Material
        The materials.
    target_phi : float
        Packing density to keep.
    K : float
        Compaction index.
    fixed : dict, optional
        {material index: fixed fraction} (e.g. the PC share).
    reference : array_like, optional
        A blend to stay close to.
    lower, upper : sequence of float, optional
        Bounds of each fraction.
    classes_per_decade : int
        CPM size classes per decade.

    Raises
    ------
    CempackError
        If even the densest blend at that PC fraction stays below the target; the message
        gives the largest reachable packing density.
    """
    if not 0 < target_phi < 1:
        raise CempackError(f"target packing density must be in (0, 1), got {target_phi!r}")
    best = maximize_packing(
        materials, K, lower=lower, upper=upper, fixed=fixed, classes_per_decade=classes_per_decade
    )
    if best.phi < target_phi - 1e-9:
        raise CempackError(
            f"target packing density {target_phi:.4f} is not reachable with these fixed "
            f"fractions; the densest blend reaches {best.phi:.4f}"
        )
    ref = best.fractions if reference is None else np.asarray(reference, dtype=float)
    n = len(materials)
    free = [k for k in range(n) if k not in fixed]

    def objective(x: NDArray, phi: float) -> float:
        return float(np.sum((x - ref[free]) ** 2))

    f, res = _slsqp(
        materials,
        K,
        objective,
        [{"type": "eq", "fun": lambda phi: phi - target_phi}],
        lower,
        upper,
        fixed,
        best.fractions,
        classes_per_decade,
    )
    ev = _mix(materials, classes_per_decade).evaluator()
    gamma, phi = ev.evaluate(f[None, :], K)
    ok = bool(res.success) and abs(phi[0] - target_phi) < 1e-6
    return BlendResult(
        [m.name for m in materials], f, float(phi[0]), float(gamma[0]), ok, str(res.message)
    )


@dataclass(frozen=True, eq=False)
class BlendSearch:
    """What :func:`blend_search` found: the grid, densest first, and optionally the refined
    optimum and the blend closest to a target grading.

    Attributes
    ----------
    grid : GridResult
        Every blend of the grid by CPM packing density, densest first.
    refined : BlendResult or None
        The SLSQP optimum from the best grid point, when asked for.
    fit : TargetFit or None
        The grid blend closest to the target grading, when one was given.
    fit_phi : float or None
        The CPM packing density of that blend.
    densest_deviation : float or None
        RMS deviation of the CPM-densest blend from the target (fraction).
    """

    grid: GridResult
    refined: BlendResult | None = None
    fit: Any = None
    fit_phi: float | None = None
    densest_deviation: float | None = None

    @property
    def chosen(self) -> NDArray[np.float64]:
        """The blend to use: the target-closest when a target was given, else the densest."""
        return self.fit.fractions if self.fit is not None else self.grid.fractions[0]


def blend_search(
    materials: Sequence[Material],
    step: float = 0.02,
    K: float = DEFAULT_K,
    *,
    refine: bool = False,
    target: str | None = None,
    q: float | None = None,
    target_d_min: float | None = None,
    target_d_max: float | None = None,
    **space: Any,
) -> BlendSearch:
    """The blend search of ``cempack optimize`` and the app's Blend page: the CPM grid
    (:func:`combination_grid`), optionally refined (:func:`maximize_packing`), and optionally
    the grid blend closest to a target grading (:func:`cempack.mix.grading.closest_blend`)
    with its packing density, beside the densest blend's deviation from the same target.

    Parameters
    ----------
    materials : sequence of Material
        The materials.
    step : float
        Grid step of the volume fractions.
    K : float
        Compaction index of the CPM.
    refine : bool
        Also the SLSQP optimum.
    target : str, optional
        ``fuller``, ``aa`` or ``modified-aa``.
    q : float, optional
        Distribution modulus of ``aa`` and ``modified-aa``.
    target_d_min, target_d_max : float, optional
        The target's size range (um; default: the materials').
    **space
        The search space, passed to :func:`combination_grid` and :func:`maximize_packing`
        alike: ``lower``, ``upper``, ``fixed`` and ``classes_per_decade`` (which the target
        blend's packing density uses too).

    Returns
    -------
    BlendSearch

    Examples
    --------
    >>> from cempack.workflows.paper import load_paper_materials
    >>> mats = load_paper_materials()[:3]
    >>> s = blend_search(mats, 0.1, fixed={0: 0.3}, target="fuller")
    >>> bool(s.grid.phi[0] >= s.fit_phi), float(s.fit.fractions[0])
    (True, 0.3)
    """
    from .grading import closest_blend

    grid = combination_grid(materials, step, K, **space)
    if grid.phi.size == 0:
        raise CempackError("no blend on the grid meets the bounds")
    refined = maximize_packing(materials, K, **space) if refine else None
    if target is None:
        return BlendSearch(grid, refined)
    rng = {"q": q, "d_min": target_d_min, "d_max": target_d_max}
    fit = closest_blend(materials, grid.fractions, target, **rng)
    densest = closest_blend(materials, grid.fractions[:1], target, **rng)
    cpd = space.get("classes_per_decade", CLASSES_PER_DECADE)
    mix = Mix(materials, list(fit.fractions), classes_per_decade=cpd)
    return BlendSearch(grid, refined, fit, mix.packing_density(K), densest.deviation)
