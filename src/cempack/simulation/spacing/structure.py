r"""Measures that see structure, each with what number density alone would give and what a
label shuffle gives (docs/spacing.md, "Structure measures").

A packing's PC spacing is set mostly by the PC number density; each measure of
:data:`MEASURES` is therefore reported with

- its **Poisson reference**: the same measure for centres of a Poisson process with the
  packing's number density and radii (the Boolean model of :mod:`.gaps`, closed forms), and
  the **excess** ``value - reference`` (in the measure's unit); the reference knows neither
  the hard-core exclusion nor the arrangement (its spheres overlap, so its mean gaps can be
  negative), so the excess is what both add;
- its **label shuffle**: the same measure with the positions kept and the PC labels re-drawn
  within each size class (:func:`.gaps.shuffled_labels`), over several shuffles; a measure
  that does not move under the shuffle (within 3 standard deviations of the shuffles) carries
  no information on where the PC grains sit among the others, only on how many there are.

Measures are taken away from the walls: PC grains whose centres lie at least ``guard_um``
from every wall (default: the largest PC diameter, at most a quarter of the box), points of
the liquid drawn at least that far in (a periodic box needs no guard). Size classes are
the distinct radii (the population's representative diameters), or bins of 10 per decade
where there are more than 64 of them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import CempackError
from .gaps import (
    contact_distances,
    liquid_points,
    poisson_contact_mean,
    poisson_gap_survival,
    shuffled_labels,
    surface_gaps,
)
from .pairs import near_contacts, pc_clusters

__all__ = ["Measure", "MEASURES", "StructureResult", "structure_measures", "size_classes"]

#: The gap that links two PC grains into a cluster for the cluster measure (um).
CLUSTER_GAP_UM = 1.0
#: The width of the contact shell of the near-contact measure (um).
CONTACT_UM = 1.0


@dataclass(frozen=True)
class _Context:
    x: NDArray[np.float64]
    r: NDArray[np.float64]
    box_edge: float
    periodic: bool
    inside: NDArray[np.bool_]  # centres at least the guard from every wall
    points: NDArray[np.float64]  # liquid points at least the guard from every wall
    # per-grain arrays already computed, by (what, labels): the gaps of the packing's own
    # labels serve both their measure and the table by size class
    memo: dict = field(default_factory=dict)

    def once(self, what: tuple, pc: NDArray, compute: Callable[[], NDArray]) -> NDArray:
        """``compute()`` for the labels ``pc``, computed at most once per context."""
        key = (what, np.packbits(pc).tobytes())
        if key not in self.memo:
            self.memo[key] = compute()
        return self.memo[key]


def _gaps(ctx: _Context, pc: NDArray, to_pc: bool) -> NDArray:
    """The surface gap of each PC grain away from the walls to the nearest PC surface (or
    to the nearest grain of any kind)."""
    src = pc & ctx.inside
    tgt = pc if to_pc else np.ones_like(pc)
    return ctx.once(("gaps", to_pc), pc, lambda: surface_gaps(
        ctx.x, ctx.r, src, tgt, box_edge=ctx.box_edge, periodic=ctx.periodic))  # fmt: skip


def _mean_gap(ctx: _Context, pc: NDArray, to_pc: bool) -> float:
    src = pc & ctx.inside
    if not src.any() or (to_pc and pc.sum() < 2):
        return math.nan
    return float(_gaps(ctx, pc, to_pc).mean())


def _contact_mean(ctx: _Context, pc: NDArray | None) -> float:
    if ctx.points.shape[0] == 0 or (pc is not None and not pc.any()):
        return math.nan
    e = contact_distances(
        ctx.x, ctx.r, ctx.points, pc, box_edge=ctx.box_edge, periodic=ctx.periodic
    )
    return float(e.mean())


def _contacts(ctx: _Context, pc: NDArray) -> float:
    """Mean number of PC grains within :data:`CONTACT_UM` of a PC grain's surface (the PC
    grains away from the walls)."""
    src = pc & ctx.inside
    if not src.any() or pc.sum() < 2:
        return math.nan
    n = near_contacts(ctx.x[pc], ctx.r[pc], CONTACT_UM, box_edge=ctx.box_edge,
                      periodic=ctx.periodic)  # fmt: skip
    return float(n[src[pc]].mean())


def _poisson_contacts(ctx: _Context, pc: NDArray) -> float:
    r"""The same count for Poisson PC centres of the packing's PC number density and radii:
    :math:`n 	frac{4\pi}{3} E_R[(r_i + R + \delta)^3 - (r_i + R)^3]`, averaged over the
    sources (the ideal-gas count in the contact shell; value over reference is the mean
    :math:`g_{PC}` there)."""
    src_r = ctx.r[pc & ctx.inside]
    if src_r.size == 0:
        return math.nan
    n = pc.sum() / ctx.box_edge**3
    u, w = np.unique(ctx.r[pc], return_counts=True)
    s, ws = np.unique(src_r, return_counts=True)
    a = s[:, None] + u[None, :]
    shell = (a + CONTACT_UM) ** 3 - a**3
    per_src = shell @ (w / w.sum())
    return float(n * 4 * math.pi / 3 * (per_src @ (ws / ws.sum())))


def _cluster_share(ctx: _Context, pc: NDArray) -> float:
    if not pc.any():
        return math.nan
    res = pc_clusters(ctx.x[pc], ctx.r[pc], CLUSTER_GAP_UM, box_edge=ctx.box_edge,
                      periodic=ctx.periodic)  # fmt: skip
    return res.largest_share


def _boolean_gaps(ctx: _Context, pc: NDArray, to_pc: bool) -> NDArray:
    """Per PC grain away from the walls, its mean gap among Poisson centres of the targets'
    density and radii: :math:`E[g] = g_0 + \\int_{g_0}^\\infty P(g > x) dx`,
    :math:`g_0 = -(r_i + R_{max})` (one quadrature per distinct radius, or per quantile)."""
    return ctx.once(("poisson gaps", to_pc), pc, lambda: _boolean_gaps_of(ctx, pc, to_pc))


def _boolean_gaps_of(ctx: _Context, pc: NDArray, to_pc: bool) -> NDArray:
    """:func:`_boolean_gaps`, computed."""
    from scipy.integrate import quad

    tgt_r = ctx.r[pc] if to_pc else ctx.r
    n = tgt_r.size / ctx.box_edge**3
    sample = _radius_sample(tgt_r)
    src_r = ctx.r[pc & ctx.inside]
    if src_r.size == 0:
        return np.zeros(0)
    means = {}
    for ri in np.unique(_radius_sample(src_r)):
        g0 = -(ri + float(sample.max()))
        val, _ = quad(lambda g, ri=ri: float(poisson_gap_survival(g, n, sample, ri)[0]), g0, np.inf)
        means[float(ri)] = g0 + val
    keys = np.array(sorted(means))
    nearest = keys[np.abs(keys[None, :] - src_r[:, None]).argmin(axis=1)]
    return np.array([means[float(k)] for k in nearest])


def _boolean_mean_gap(ctx: _Context, pc: NDArray, to_pc: bool) -> float:
    """The mean of :func:`_boolean_gaps` over the PC grains away from the walls."""
    g = _boolean_gaps(ctx, pc, to_pc)
    return float(g.mean()) if g.size else math.nan


def _gaps_by_class(ctx: _Context, pc: NDArray) -> list[dict[str, Any]]:
    """Per size class of the PC grains away from the walls (coarse to fine): their number,
    their mean gap to the nearest PC surface and to the nearest grain of any kind, and the
    Poisson reference of each."""
    src = pc & ctx.inside
    if not src.any() or pc.sum() < 2:
        return []
    to_pc, to_any = _gaps(ctx, pc, True), _gaps(ctx, pc, False)
    ref_pc, ref_any = _boolean_gaps(ctx, pc, True), _boolean_gaps(ctx, pc, False)
    r = ctx.r[src]
    cls = size_classes(ctx.r)[src]
    out = []
    for c in np.unique(cls)[::-1]:
        k = cls == c
        out.append({
            "diameter_um": [float(2 * r[k].min()), float(2 * r[k].max())],
            "n": int(k.sum()),
            "pc_gap_mean_um": float(to_pc[k].mean()),
            "pc_gap_poisson_um": float(ref_pc[k].mean()),
            "any_gap_mean_um": float(to_any[k].mean()),
            "any_gap_poisson_um": float(ref_any[k].mean()),
        })  # fmt: skip
    return out


def _radius_sample(r: NDArray) -> NDArray:
    """The radii, or 64 quantiles of them where there are more distinct values."""
    u = np.unique(r)
    return r if u.size <= 64 else np.quantile(r, np.linspace(0.005, 0.995, 64))


@dataclass(frozen=True)
class Measure:
    """One structure measure: its key (unit included), what it means, how it is computed
    from the packing with a set of PC labels, and its Poisson reference (None: none)."""

    name: str
    description: str
    compute: Callable[[_Context, NDArray], float]
    reference: Callable[[_Context, NDArray], float] | None


#: The structure measures (docs/spacing.md, "Structure measures").
MEASURES: tuple[Measure, ...] = (
    Measure(
        "pc_gap_mean_um",
        "mean surface gap of a PC grain to the nearest other PC surface",
        lambda c, pc: _mean_gap(c, pc, True),
        lambda c, pc: _boolean_mean_gap(c, pc, True),
    ),
    Measure(
        "pc_any_gap_mean_um",
        "mean surface gap of a PC grain to the nearest grain of any kind",
        lambda c, pc: _mean_gap(c, pc, False),
        lambda c, pc: _boolean_mean_gap(c, pc, False),
    ),
    Measure(
        "contact_mean_um",
        "mean distance of the liquid to the nearest grain surface (paste film thickness)",
        lambda c, pc: _contact_mean(c, None),
        lambda c, pc: poisson_contact_mean(c.r.size / c.box_edge**3, _radius_sample(c.r)),
    ),
    Measure(
        "contact_pc_mean_um",
        "mean distance of the liquid to the nearest PC surface",
        lambda c, pc: _contact_mean(c, pc),
        lambda c, pc: poisson_contact_mean(pc.sum() / c.box_edge**3, _radius_sample(c.r[pc])),
    ),
    Measure(
        "pc_contacts_per_grain",
        f"PC grains within {CONTACT_UM:g} um of a PC grain's surface (g_PC at contact)",
        _contacts,
        _poisson_contacts,
    ),
    Measure(
        "pc_cluster_share",
        f"share of the PC grains in the largest cluster linked at {CLUSTER_GAP_UM:g} um",
        lambda c, pc: _cluster_share(c, pc),
        None,
    ),
)


def size_classes(radii: ArrayLike) -> NDArray[np.int64]:
    """A size class per grain: one per distinct radius, or 10 per decade of radius where
    there are more than 64 distinct radii.

    Parameters
    ----------
    radii : array_like
        Radii (um).
    """
    r = np.asarray(radii, dtype=float)
    u, inv = np.unique(r, return_inverse=True)
    if u.size <= 64:
        return inv.astype(np.int64)
    return np.floor(10 * np.log10(r / r.min())).astype(np.int64)


@dataclass(frozen=True)
class StructureResult:
    """The structure measures of a packing.

    Attributes
    ----------
    rows : list of dict
        Per measure: ``name``, ``description``, ``value``, ``reference`` (Poisson, or None),
        ``excess`` (``value - reference``), ``shuffled_mean``, ``shuffled_std``,
        ``survives_shuffle`` (the value lies more than 3 shuffle standard deviations from
        their mean).
    guard_um : float
        The distance kept from the walls.
    n_pc, n_points : int
        PC grains measured and liquid points drawn.
    shuffles : int
        Label shuffles.
    gaps_by_class : list of dict
        Per size class of the PC grains (coarse to fine): ``diameter_um`` (range), ``n``,
        the mean gap to the nearest PC surface and to the nearest grain of any kind, and
        their Poisson references.
    """

    rows: list[dict[str, Any]]
    guard_um: float
    n_pc: int
    n_points: int
    shuffles: int
    seed: int
    notes: list[str] = field(default_factory=list)
    gaps_by_class: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return asdict(self)

    def table(self) -> tuple[list[str], list[list[Any]]]:
        """Column names and one row per measure, as printed."""
        cols = ["measure", "value", "Poisson", "excess", "shuffled", "survives shuffle"]
        rows = []
        for r in self.rows:
            sh = f"{r['shuffled_mean']:.4g} +- {r['shuffled_std']:.2g}"
            rows.append(
                [
                    r["name"],
                    r["value"],
                    "-" if r["reference"] is None else r["reference"],
                    "-" if r["excess"] is None else f"{r['excess']:+.4g}",
                    sh,
                    "yes" if r["survives_shuffle"] else "no",
                ]
            )
        return cols, rows


def structure_measures(
    positions: ArrayLike,
    radii: ArrayLike,
    is_pc: ArrayLike,
    box_edge: float,
    *,
    periodic: bool = False,
    guard_um: float | None = None,
    n_points: int = 20_000,
    shuffles: int = 5,
    seed: int = 0,
) -> StructureResult:
    """Every measure of :data:`MEASURES` with its Poisson reference and label shuffle.

    Parameters
    ----------
    positions, radii : array_like
        The grains (um).
    is_pc : array_like of bool
        The PC labels.
    box_edge : float
        Edge of the cubic box (um).
    periodic : bool
        Minimum-image distances (no guard needed).
    guard_um : float, optional
        Distance kept from the walls (default: the largest PC diameter, at most a quarter of
        the box; 0 when periodic).
    n_points : int
        Random points drawn for the contact measures (those in grains are dropped).
    shuffles : int
        Label shuffles (>= 2 for a spread).
    seed : int
        Seed of the points and the shuffles.

    Returns
    -------
    StructureResult
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    pc = np.asarray(is_pc, dtype=bool).reshape(-1)
    if not (x.shape[0] == r.size == pc.size):
        raise CempackError("positions, radii and PC labels need one entry per grain")
    if int(shuffles) < 2:
        raise CempackError(
            f"a label shuffle needs at least 2 shuffles for its spread, got {shuffles}"
        )
    if pc.sum() < 2:
        raise CempackError("structure measures need at least two PC grains")
    auto = min(2.0 * float(r[pc].max()), box_edge / 4)
    guard = (0.0 if periodic else auto) if guard_um is None else float(guard_um)
    if not 0 <= 2 * guard < box_edge:
        raise CempackError(f"a guard of {guard:g} um leaves nothing of a {box_edge:g} um box")
    inside = np.all((x >= guard) & (x <= box_edge - guard), axis=1)
    pts = liquid_points(x, r, box_edge, n_points, seed=seed, guard=guard, periodic=periodic)
    ctx = _Context(x, r, float(box_edge), bool(periodic), inside, pts)
    classes = size_classes(r)
    shuffled = [shuffled_labels(pc, classes, seed=seed + 1 + i) for i in range(int(shuffles))]
    rows = []
    for m in MEASURES:
        value = m.compute(ctx, pc)
        ref = None if m.reference is None else m.reference(ctx, pc)
        sh = np.array([m.compute(ctx, s) for s in shuffled])
        mean, std = float(np.nanmean(sh)), float(np.nanstd(sh, ddof=1))
        rows.append(
            {
                "name": m.name,
                "description": m.description,
                "value": value,
                "reference": ref,
                "excess": None if ref is None else value - ref,
                "shuffled_mean": mean,
                "shuffled_std": std,
                "survives_shuffle": bool(abs(value - mean) > 3 * std + 1e-12 * abs(mean)),
            }
        )
    notes = []
    if inside[pc].sum() < 100:
        notes.append(
            f"only {int(inside[pc].sum())} PC grains lie {guard:g} um or more from the walls; "
            "the measures are noisy"
        )
    return StructureResult(rows, guard, int(inside[pc].sum()), int(pts.shape[0]), int(shuffles),
                           int(seed), notes, _gaps_by_class(ctx, pc))  # fmt: skip
