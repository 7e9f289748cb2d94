r"""Profiles against the distance from a surface: the walls of the box (a planar face,
:func:`wall_profiles`) or the aggregate grains the paste was packed around
(:func:`inclusion_profiles`): the packing's interfacial transition zone, ITZ (docs/spacing.md,
"Wall profiles" and "Profiles around an aggregate").

In slabs (shells) of ``bin_um`` by the distance :math:`t` from the nearest surface, for
walls :math:`t = \min_c \min(x_c, L - x_c)`, for inclusions of centres :math:`C_i` and radii
:math:`R_i` :math:`t = \min_i (|x - C_i| - R_i)`:

- the **solid fraction** :math:`\phi(t)` and the **PC volume fraction** :math:`\phi_{PC}(t)`,
  from uniform random points (a point is solid when it lies in a grain): unbiased, with a
  binomial error; the **PC share of the solids** :math:`\phi_{PC}/\phi`;
- the **number density of PC centres** (and of all grains' centres) per um3: centres in the
  slab over its volume (walls: :math:`(L - 2a)^3 - (L - 2b)^3`; one inclusion whose shells
  lie inside the box: :math:`\tfrac{4}{3}\pi((R+b)^3 - (R+a)^3)`, summed over inclusions
  whose shells do not meet; otherwise estimated from the random points), with a Poisson
  error. The first slab's value is the **first-layer density**.

Around inclusions in a box with walls, points and centres nearer a wall than ``guard_um``
are left out (slabs and bulk), so that the wall's own zone does not mix into the profile.

The **bulk** is everything farther than ``depth_um`` from the walls. The **ITZ width** of a
profile is the smallest distance beyond which every slab lies within 5 % of the bulk value,
NaN where the last slab before the bulk is still off (no return within ``depth_um``). In the
paper's box (twice the largest diameter) a few coarse grains fill the bulk, whose solid
fraction then varies by several per cent from seed to seed; a larger box, or seeds, are
needed before a width means anything.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ...errors import CempackError
from .gaps import contact_distances

__all__ = [
    "SurfaceProfiles",
    "wall_profiles",
    "inclusion_profiles",
    "inclusion_distance",
    "itz_width",
    "ITZ_TOLERANCE",
]

#: A slab is back to the bulk when it lies within this relative distance of the bulk value.
ITZ_TOLERANCE = 0.05
#: The profiles whose ITZ width is reported (:attr:`SurfaceProfiles.itz_width_um`).
WIDTH_KEYS = ("solid_fraction", "pc_share", "pc_number_density", "number_density")


def wall_distance(points: ArrayLike, box_edge: float) -> NDArray[np.float64]:
    """Distance of each point to the nearest face of the box (um).

    Parameters
    ----------
    points : array_like (N, 3)
        Points inside the box.
    box_edge : float
        Edge of the box (um).
    """
    y = np.asarray(points, dtype=float).reshape(-1, 3)
    return np.minimum(y, box_edge - y).min(axis=1)


def inclusion_distance(
    points: ArrayLike, inclusions: ArrayLike, box_edge: float, periodic: bool = False
) -> NDArray[np.float64]:
    """Distance of each point to the nearest inclusion surface, min_i (|y - C_i| - R_i) (um;
    negative inside an inclusion).

    Parameters
    ----------
    points : array_like (N, 3)
        Points in the box.
    inclusions : array_like (M, 4)
        Rows (x, y, z, r) in um.
    box_edge : float
        Edge of the box (um).
    periodic : bool
        Minimum-image distances.
    """
    y = np.asarray(points, dtype=float).reshape(-1, 3)
    inc = np.asarray(inclusions, dtype=float).reshape(-1, 4)
    out = np.full(y.shape[0], np.inf)
    for c in inc:
        d = y - c[:3]
        if periodic:
            d -= box_edge * np.round(d / box_edge)
        out = np.minimum(out, np.sqrt(np.einsum("ij,ij->i", d, d)) - c[3])
    return out


def itz_width(t: ArrayLike, profile: ArrayLike, bulk: float, tol: float = ITZ_TOLERANCE) -> float:
    """The smallest slab start beyond which every slab of ``profile`` is within ``tol`` of
    ``bulk`` (0 when all are; NaN when the bulk is not a number or 0).

    Parameters
    ----------
    t : array_like
        Slab starts (um).
    profile : array_like
        The profile in the slabs.
    bulk : float
        The bulk value.
    tol : float
        Relative tolerance.
    """
    t = np.asarray(t, dtype=float)
    p = np.asarray(profile, dtype=float)
    if not (math.isfinite(bulk) and bulk != 0):
        return math.nan
    off = ~(np.abs(p / bulk - 1.0) <= tol)
    if not off.any():
        return 0.0
    last = int(np.flatnonzero(off).max())
    return float(t[last + 1]) if last + 1 < t.size else math.nan


@dataclass(frozen=True)
class SurfaceProfiles:
    """Profiles against the distance from the nearest surface (walls or inclusions).

    Attributes
    ----------
    surface : str
        ``walls`` or ``inclusions``.
    bin_um, depth_um : float
        Slab thickness; where the bulk starts (um).
    t_um : list of float
        Slab starts (um); the slabs are ``bin_um`` thick.
    solid_fraction, pc_volume_fraction, pc_share, pc_number_density, number_density : list
        Per slab; errors in the ``*_err`` lists (one standard error).
    bulk : dict
        The same quantities farther than ``depth_um`` from the surface.
    itz_width_um : dict
        Per quantity, :func:`itz_width` against its bulk.
    first_layer : dict
        The grains whose surface lies within ``bin_um`` of the surface (gap
        :math:`t_c - r < ` ``bin_um``): their number per 1000 um2 of surface
        (``grains_per_1000um2``, ``pc_per_1000um2``) and their PC share by number against
        that of the bulk's centres (``pc_number_share``, ``pc_number_share_bulk``; the PC
        deficit at the surface is their ratio), and the first slab's solid fraction over the
        bulk's (``solid_fraction_ratio``).
    """

    bin_um: float
    depth_um: float
    t_um: list[float]
    solid_fraction: list[float]
    solid_fraction_err: list[float]
    pc_volume_fraction: list[float]
    pc_share: list[float]
    pc_number_density: list[float]
    pc_number_density_err: list[float]
    bulk: dict[str, float]
    itz_width_um: dict[str, float]
    n_points: int
    notes: list[str] = field(default_factory=list)
    surface: str = "walls"
    number_density: list[float] = field(default_factory=list)
    first_layer: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return asdict(self)

    def table(self) -> tuple[list[str], list[list[Any]]]:
        """Column names and one row per slab, then the bulk."""
        cols = ["t [um]", "solid fraction", "PC share of solids", "PC centres per 1000 um3"]
        rows = [
            [f"{t:g}-{t + self.bin_um:g}", f"{s:.3f} +- {e:.3f}", f"{p:.3f}", f"{1e3 * n:.3g}"]
            for t, s, e, p, n in zip(self.t_um, self.solid_fraction, self.solid_fraction_err,
                                     self.pc_share, self.pc_number_density, strict=True)
        ]  # fmt: skip
        b = self.bulk
        rows.append(
            [f"bulk (> {self.depth_um:g})", f"{b['solid_fraction']:.3f}", f"{b['pc_share']:.3f}",
             f"{1e3 * b['pc_number_density']:.3g}"]
        )  # fmt: skip
        return cols, rows

    def plot(self, ax: Any = None) -> Any:
        """The solid fraction and the PC share against t, each over its bulk value, with the
        5 % band of the ITZ width.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure's).

        Returns
        -------
        matplotlib Axes
        """
        ax = relative_axes(ax, "aggregate surface" if self.surface == "inclusions" else "wall")
        t = np.asarray(self.t_um) + self.bin_um / 2
        b = self.bulk
        for key, label in PLOTTED:
            if b[key] and math.isfinite(b[key]):
                ax.plot(t, np.asarray(getattr(self, key)) / b[key], marker=".", label=label)
        ax.legend(fontsize=8)
        return ax


#: The profiles a plot draws over their bulk values, with their labels.
PLOTTED = (
    ("solid_fraction", "solid fraction"),
    ("pc_share", "PC share of solids"),
    ("number_density", "grain centres per um3"),
)


def relative_axes(ax: Any, where: str) -> Any:
    """Axes for profiles over their bulk values against the distance from ``where``, with
    the 5 % band of the ITZ width (a new figure's when ``ax`` is None).

    Parameters
    ----------
    ax : matplotlib Axes or None
        Where to draw.
    where : str
        The surface, for the x label.

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        from matplotlib.figure import Figure

        ax = Figure(figsize=(6, 3.6)).subplots()
    ax.axhspan(1 - ITZ_TOLERANCE, 1 + ITZ_TOLERANCE, color="0.9", zorder=0)
    ax.set_xlabel(f"distance from the {where} (um)")
    ax.set_ylabel("over the bulk value")
    return ax


def _check_bins(bin_um: float, depth: float, room: float, what: str) -> NDArray:
    """Slab edges from 0 to ``depth`` by ``bin_um``, refused where they do not fit ``room``."""
    if not (bin_um > 0 and 0 < depth < room and depth >= bin_um):
        raise CempackError(
            f"slabs of {bin_um:g} um up to a bulk from {depth:g} um do not fit {what}"
        )
    edges = np.arange(0.0, depth + 1e-9, bin_um)
    return edges if edges[-1] >= depth else np.append(edges, depth)


def _first_layer(t, r, pc, area, bin_um, depth) -> dict[str, float]:
    """:attr:`SurfaceProfiles.first_layer` from the centres' distances ``t``, radii ``r``,
    labels ``pc`` and the surface's ``area`` (um2)."""
    first, bulk = (t - r) < bin_um, t >= depth
    n_first, n_bulk = int(first.sum()), int(bulk.sum())
    return {
        "grains_per_1000um2": 1e3 * n_first / area,
        "pc_per_1000um2": 1e3 * int((first & pc).sum()) / area,
        "pc_number_share": (first & pc).sum() / n_first if n_first else math.nan,
        "pc_number_share_bulk": (bulk & pc).sum() / n_bulk if n_bulk else math.nan,
        "n_first_layer": n_first,
    }


def _profiles(ty, y_solid, tc, vol, edges, meta) -> SurfaceProfiles:
    """The profiles from the points' slab distances ``ty`` and phases ``y_solid = (solid,
    in_pc)``, the centres' distances ``tc = (t of PC centres, t of all centres)`` and the
    slab volumes ``vol`` (bulk last); ``meta = (surface, n_points, notes, first_layer)``."""
    surface, n_points, notes, first_layer = meta
    solid, in_pc = y_solid
    n_s = len(edges) - 1
    slab = np.digitize(ty, edges) - 1  # t >= 0 always; n_s: the bulk
    count = np.bincount(slab, minlength=n_s + 1).astype(float)
    phi = np.bincount(slab, weights=solid, minlength=n_s + 1) / np.maximum(count, 1)
    phi_pc = np.bincount(slab, weights=in_pc, minlength=n_s + 1) / np.maximum(count, 1)
    err = np.sqrt(phi * (1 - phi) / np.maximum(count, 1))
    tc = [t[t >= 0] for t in tc]  # centres in the box (a packing's all are)
    n_c = np.bincount(np.digitize(tc[0], edges) - 1, minlength=n_s + 1).astype(float)
    n_all = np.bincount(np.digitize(tc[1], edges) - 1, minlength=n_s + 1).astype(float)
    dens, dens_err, dens_all = n_c / vol, np.sqrt(n_c) / vol, n_all / vol
    share = np.divide(phi_pc, phi, out=np.full_like(phi, np.nan), where=phi > 0)
    values = {"solid_fraction": phi, "pc_volume_fraction": phi_pc, "pc_share": share,
              "pc_number_density": dens, "number_density": dens_all}  # fmt: skip
    bulk = {k: float(v[-1]) for k, v in values.items()}
    t = edges[:-1]
    widths = {k: itz_width(t, values[k][:-1], bulk[k]) for k in WIDTH_KEYS}
    first = {k: float(v) for k, v in first_layer.items()}
    first["solid_fraction_ratio"] = float(phi[0] / phi[-1]) if phi[-1] else math.nan
    if count[-1] < 1000:
        notes.append(f"only {int(count[-1])} points fall in the bulk; give more points")
    return SurfaceProfiles(
        bin_um=float(edges[1] - edges[0]),
        depth_um=float(edges[-1]),
        t_um=t.tolist(),
        solid_fraction=phi[:-1].tolist(),
        solid_fraction_err=err[:-1].tolist(),
        pc_volume_fraction=phi_pc[:-1].tolist(),
        pc_share=share[:-1].tolist(),
        pc_number_density=dens[:-1].tolist(),
        pc_number_density_err=dens_err[:-1].tolist(),
        bulk=bulk,
        itz_width_um=widths,
        n_points=int(n_points),
        notes=notes,
        surface=surface,
        number_density=dens_all[:-1].tolist(),
        first_layer=first,
    )


def _phases(x, r, pc, y, box_edge, periodic):
    """Whether each point lies in a grain, and in a PC grain."""
    kw = {"box_edge": box_edge, "periodic": periodic}
    solid = contact_distances(x, r, y, **kw) < 0
    in_pc = contact_distances(x, r, y, pc, **kw) < 0 if pc.any() else np.zeros(len(y), bool)
    return solid, in_pc


def wall_profiles(
    positions: ArrayLike,
    radii: ArrayLike,
    is_pc: ArrayLike,
    box_edge: float,
    *,
    bin_um: float = 2.0,
    depth_um: float | None = None,
    n_points: int = 200_000,
    seed: int = 0,
) -> SurfaceProfiles:
    """The profiles of the module text against the distance from the walls.

    Parameters
    ----------
    positions, radii : array_like
        The grains (um).
    is_pc : array_like of bool
        The PC labels.
    box_edge : float
        Edge of the box with walls (um).
    bin_um : float
        Slab thickness (um).
    depth_um : float, optional
        Where the bulk starts (default: a quarter of the box).
    n_points : int
        Random points for the volume fractions.
    seed : int
        Seed of the points.

    Returns
    -------
    SurfaceProfiles
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    pc = np.asarray(is_pc, dtype=bool).reshape(-1)
    L = float(box_edge)
    depth = L / 4 if depth_um is None else float(depth_um)
    edges = _check_bins(bin_um, depth, L / 2, f"a {L:g} um box")
    y = np.random.default_rng(seed).random((int(n_points), 3)) * L
    tc = wall_distance(x, L)
    vol = (L - 2 * edges[:-1]) ** 3 - (L - 2 * edges[1:]) ** 3
    vol = np.append(vol, (L - 2 * edges[-1]) ** 3)
    return _profiles(
        wall_distance(y, L), _phases(x, r, pc, y, L, False), (tc[pc], tc), vol, edges,
        ("walls", n_points, [], _first_layer(tc, r, pc, 6 * L**2, bin_um, depth)),
    )  # fmt: skip


def inclusion_profiles(
    positions: ArrayLike,
    radii: ArrayLike,
    is_pc: ArrayLike,
    inclusions: ArrayLike,
    box_edge: float,
    *,
    periodic: bool = False,
    bin_um: float = 2.0,
    depth_um: float | None = None,
    guard_um: float | None = None,
    n_points: int = 200_000,
    seed: int = 0,
) -> SurfaceProfiles:
    """The profiles of the module text against the distance from the nearest inclusion.

    Parameters
    ----------
    positions, radii : array_like
        The grains (um).
    is_pc : array_like of bool
        The PC labels.
    inclusions : array_like (M, 4)
        The aggregate grains, rows (x, y, z, r) in um (they need not be in the packing: a
        phantom inclusion in a packing without one gives the profiles' null, flat within
        their noise).
    box_edge : float
        Edge of the box (um).
    periodic : bool
        Periodic box (no walls, no guard).
    bin_um : float
        Shell thickness (um).
    depth_um : float, optional
        Where the bulk starts (default: half the smallest inclusion radius, at most L/8).
    guard_um : float, optional
        With walls, points and centres nearer a wall than this are left out (default:
        ``depth_um``).
    n_points : int
        Random points for the volume fractions: three quarters in the shells, a quarter in
        the box for the bulk (those inside an inclusion or the guard zone are dropped).
    seed : int
        Seed of the points.

    Returns
    -------
    SurfaceProfiles
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 3)
    r = np.asarray(radii, dtype=float).reshape(-1)
    pc = np.asarray(is_pc, dtype=bool).reshape(-1)
    inc = np.asarray(inclusions, dtype=float).reshape(-1, 4)
    L = float(box_edge)
    if inc.shape[0] == 0:
        raise CempackError("profiles around inclusions need at least one inclusion")
    depth = min(inc[:, 3].min() / 2, L / 8) if depth_um is None else float(depth_um)
    guard = 0.0 if periodic else (depth if guard_um is None else float(guard_um))
    edges = _check_bins(bin_um, depth, L / 2 - guard, f"a {L:g} um box with a {guard:g} um guard")
    y = _shell_points(inc, edges[-1], L, periodic, int(n_points), seed)
    ty, tc = inclusion_distance(y, inc, L, periodic), inclusion_distance(x, inc, L, periodic)
    keep_y, keep_c = ty >= 0, np.ones(len(x), bool)
    if guard > 0:
        keep_y &= wall_distance(y, L) >= guard
        keep_c &= wall_distance(x, L) >= guard
    y, ty = y[keep_y], ty[keep_y]
    vol, notes = _shell_volumes(inc, edges, L, guard, periodic)
    area = float(np.sum(4 * np.pi * inc[:, 3] ** 2))
    first = _first_layer(tc[keep_c], r[keep_c], pc[keep_c], area, bin_um, depth)
    return _profiles(
        ty, _phases(x, r, pc, y, L, periodic), (tc[keep_c & pc], tc[keep_c]), vol, edges,
        ("inclusions", n_points, notes, first),
    )  # fmt: skip


def _shell_points(inc, depth, L, periodic, n, seed):
    """``n`` random points: three quarters uniform in the shells up to ``depth`` around the
    inclusions (an inclusion drawn by its shell volume, a radius by the r^2 law, a direction
    uniform; a point nearer another inclusion is dropped, so that the union is covered
    uniformly), one quarter uniform in the box, for the bulk. Each slab's and the bulk's
    points are uniform in them, which is all the volume fractions need."""
    rng = np.random.default_rng(seed)
    n_shell = 3 * n // 4
    R = inc[:, 3]
    w = (R + depth) ** 3 - R**3
    which = rng.choice(len(inc), size=n_shell, p=w / w.sum())
    rho = np.cbrt(R[which] ** 3 + rng.random(n_shell) * w[which])
    u = rng.normal(size=(n_shell, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    y = inc[which, :3] + rho[:, None] * u
    if len(inc) > 1:
        own = rho - R[which]
        y = y[inclusion_distance(y, inc, L, periodic) >= own - 1e-9]
    y = np.mod(y, L) if periodic else y[np.all((y >= 0) & (y <= L), axis=1)]
    bulk = rng.random((n - n_shell, 3)) * L
    return np.vstack([y, bulk[inclusion_distance(bulk, inc, L, periodic) >= depth]])


def _shell_volumes(inc, edges, L, guard, periodic):
    """Volumes of the shells around the inclusions and of the bulk beyond them (um3), in
    closed form where every shell lies inside the guarded box and no two inclusions' shells
    meet; else the bulk too is the guarded box less the shells, the shells still in closed
    form but the note says so. Returns (volumes, notes)."""
    R = inc[:, 3:4]
    shells = 4 / 3 * np.pi * ((R + edges[1:]) ** 3 - (R + edges[:-1]) ** 3)  # (M, n_s)
    reach = inc[:, 3] + edges[-1]
    notes = []
    inside = periodic or bool(np.all((inc[:, :3] - reach[:, None] >= guard)
                                     & (inc[:, :3] + reach[:, None] <= L - guard)))  # fmt: skip
    apart = True
    for i in range(len(inc)):
        d = inc[i + 1 :, :3] - inc[i, :3]
        if periodic:
            d -= L * np.round(d / L)
        apart &= bool(np.all(np.sqrt((d**2).sum(axis=1)) >= reach[i] + reach[i + 1 :]))
    if not (inside and apart):
        notes.append("shells reach the guard zone or each other: their volumes are approximate")
    guarded = (L - 2 * guard) ** 3
    bulk = guarded - float(shells.sum()) - float(np.sum(4 / 3 * np.pi * inc[:, 3] ** 3))
    return np.append(shells.sum(axis=0), bulk), notes
