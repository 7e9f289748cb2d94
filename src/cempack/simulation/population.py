r"""Population: from a mix and its packing density to the list of particles to place.

Paper, section 7: "the algorithm calculates the appropriate mixing ratio based on the stored
granulometry of the raw materials and the PD and thus calculates the number of particles of
each particle size", with the granulometry cut below :math:`d_{min}` (6 um in the paper).

For a container of volume :math:`V = L^3`, a paste packing density PD (the solid volume
fraction) and solid volume fractions :math:`f_m` of the materials, the volume of material
*m* placed in size class *k* (bounds :math:`[a_k, b_k]`, all at or above :math:`d_{min}`) is

.. math:: V_{mk} = PD \; V \; f_m \; [Q_m(b_k) - Q_m(a_k)],

so material *m* contributes :math:`PD\,V\,f_m\,(Q_m(d_{max}) - Q_m(d_{min}))` in all (the
shares cut below ``d_min`` and above ``d_max`` are reported). Counts are
rounded coarse to fine, each class carrying its rounding residual down to the next finer one,
so that each material's placed volume matches its target to within half a particle of its
finest class. The particle diameters are the class diameters (geometric mean of the bounds;
``diameters="representative"``, the paper) or drawn from the material's PSD inside the class
(``diameters="continuous"``).

The PC labels are assigned after placement exactly as the paper does
(:func:`assign_labels`): per size class, the number of particles of each material is known,
and which particles of that class get which material is chosen at random.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._defaults import D_MIN
from ..errors import CempackError
from ..mix.materials import Mix
from ..psd import PSD, geometric_edges

__all__ = [
    "Population",
    "build_population",
    "estimate_counts",
    "assign_labels",
    "DEFAULT_CLASSES_PER_DECADE",
    "D_MIN",
]

#: Particles a size class needs before its volume share counts as well sampled
#: (:meth:`Population.finite_size`).
MIN_CLASS_COUNT = 20
#: Size classes per decade for populations (ratio 10**(1/10) ~ 1.26 between class bounds).
DEFAULT_CLASSES_PER_DECADE = 10


@dataclass(frozen=True, eq=False)
class Population:
    """The particles to place, by size class and material.

    Attributes
    ----------
    radii : ndarray (N,)
        Particle radii in um, largest first.
    class_index : ndarray (N,)
        Size class of each particle (0 = coarsest).
    material_index : ndarray (N,)
        Material whose PSD the particle was drawn from (labels are re-drawn per class after
        placement, see :func:`assign_labels`).
    counts : ndarray (n_classes, n_materials)
        Number of particles per class and material.
    edges : ndarray (n_classes + 1,)
        Class bounds in um, coarse to fine.
    materials : list of str
        Material names; ``is_pc`` says which are Portland cement.
    box_edge, d_min, d_max, packing_density : float
        Container edge (um), PSD cut (um), largest class bound (um), requested PD.
    target_volume, realised_volume : ndarray (n_materials,)
        Volume (um3) of each material to place (PD x V x f_m x share >= d_min) and placed.
    excluded_volume : float
        Volume of the container (um3) taken by inclusions (aggregate grains placed before
        the paste): V is the container's volume less this.
    """

    radii: NDArray[np.float64]
    class_index: NDArray[np.int64]
    material_index: NDArray[np.int64]
    counts: NDArray[np.int64]
    edges: NDArray[np.float64]
    materials: list[str]
    is_pc: NDArray[np.bool_]
    box_edge: float
    d_min: float
    d_max: float
    packing_density: float
    fractions: NDArray[np.float64]
    target_volume: NDArray[np.float64]
    realised_volume: NDArray[np.float64]
    diameters: str
    seed: int
    meta: dict[str, Any] = field(default_factory=dict)
    excluded_volume: float = 0.0

    @property
    def n(self) -> int:
        """Number of particles."""
        return int(self.radii.size)

    @property
    def box_volume(self) -> float:
        """Volume the paste fills (um3): the container's less its inclusions'."""
        return self.box_edge**3 - self.excluded_volume

    @property
    def target_fraction(self) -> float:
        """Solid volume fraction to place: PD x sum f_m (1 - Q_m(d_min))."""
        return float(self.target_volume.sum() / self.box_volume)

    @property
    def realised_fraction(self) -> float:
        """Solid volume fraction of the particle list."""
        return float(self.realised_volume.sum() / self.box_volume)

    def finite_size(self, min_count: int = MIN_CLASS_COUNT, max_share: float = 0.05) -> dict | None:
        """The coarsest size classes that hold too few particles for their share to mean much.

        Walking from the coarsest class down, the classes with fewer than ``min_count``
        particles each: a class of a handful of particles carries its volume share only to
        within one particle (rounding), and a few coarse spheres in a box not much wider than
        they are form a skeleton unlike that of a large sample (20 equal spheres in a periodic
        box 2.5 diameters wide already fill 0.67 of it, beyond random close packing). Returns
        None if such classes hold at most ``max_share`` of the solid volume, else a dict with
        the numbers and a ``message``.

        Parameters
        ----------
        min_count : int
            Particles a class needs to count as well sampled.
        max_share : float
            Share of the solid volume the sparse coarse classes may hold without a warning.
        """
        n_cls = self.counts.sum(axis=1)
        d = np.sqrt(self.edges[:-1] * self.edges[1:])
        vol = n_cls * np.pi / 6 * d**3
        total = float(vol.sum())
        k = 0
        while k < n_cls.size and n_cls[k] < min_count:
            k += 1
        present = [i for i in range(k) if n_cls[i] > 0]
        if not present or total <= 0:
            return None
        share = float(vol[:k].sum() / total)
        if share <= max_share:
            return None
        n_few = int(n_cls[:k].sum())
        largest = float(np.pi / 6 * d[present[0]] ** 3 / total)  # one particle, coarsest class
        out = {
            "classes": len(present),
            "d_from_um": float(self.edges[present[-1] + 1]),
            "d_to_um": float(self.edges[present[0]]),
            "n_particles": n_few,
            "share_of_solids": share,
            "one_particle_share_max": largest,
            "box_fraction": float(vol[:k].sum() / self.box_volume),
            "box_edge_over_d_max": float(self.box_edge / self.d_max),
            "min_count": int(min_count),
        }
        out["message"] = (
            f"the {len(present)} coarsest size classes ({out['d_from_um']:.0f}-"
            f"{out['d_to_um']:.0f} um) hold only {n_few} particles (fewer than {min_count} per "
            f"class) yet {100 * share:.1f} % of the solid volume, one particle up to "
            f"{100 * largest:.1f} %: their share is only as good as the rounding to whole "
            f"particles, and so few coarse spheres in a box {out['box_edge_over_d_max']:.1f} "
            "x d_max wide do not pack like a large sample; enlarge the box (box_edge) or cut "
            "the PSDs lower (d_max) for a well-sampled coarse fraction"
        )
        return out

    def summary(self) -> dict[str, Any]:
        """Requested and realised counts and fractions per material."""
        per = []
        for k, name in enumerate(self.materials):
            per.append(
                {
                    "material": name,
                    "is_pc": bool(self.is_pc[k]),
                    "fraction_of_solids": float(self.fractions[k]),
                    "n": int(self.counts[:, k].sum()),
                    "psd_share_removed_below_d_min": self.meta["removed_below_d_min"][k],
                    "psd_share_removed_above_d_max": self.meta["removed_above_d_max"][k],
                    "requested_volume_fraction": float(self.target_volume[k] / self.box_volume),
                    "realised_volume_fraction": float(self.realised_volume[k] / self.box_volume),
                }
            )
        return {
            "n": self.n,
            "box_edge_um": self.box_edge,
            "d_min_um": self.d_min,
            "d_max_um": self.d_max,
            "packing_density": self.packing_density,
            "requested_solid_fraction": self.target_fraction,
            "realised_solid_fraction": self.realised_fraction,
            "diameters": self.diameters,
            "truncation": self.meta.get("truncation", "drop"),
            "materials": per,
            "finite_size": self.finite_size(),
        }


def _number_cdf_sampler(psd: PSD, lo: float, hi: float):
    """Sample diameters by number from the PSD restricted to [lo, hi].

    Inside each tabulated interval the volume is uniform in x = ln d, so the number density
    per unit x is proportional to s e^{-3x}; intervals are chosen by their number weight and
    x is drawn by inverting the exponential.
    """
    pts = np.concatenate([[lo], psd.sizes[(psd.sizes > lo) & (psd.sizes < hi)], [hi]])
    q = psd.passing_at(pts)
    x = np.log(pts)
    dx = np.diff(x)
    s = np.where(dx > 0, np.diff(q) / np.where(dx > 0, dx, 1), 0.0)
    e0, e1 = np.exp(-3 * x[:-1]), np.exp(-3 * x[1:])
    w = s * (e0 - e1) / 3.0
    if w.sum() <= 0:
        return None
    p = w / w.sum()
    # mean particle volume by number inside [lo, hi]: int v dN / int dN
    vol = np.pi / 6 * np.sum(s * dx) / w.sum()

    def draw(rng: np.random.Generator, n: int) -> NDArray:
        k = rng.choice(p.size, size=n, p=p)
        u = rng.random(n)
        xs = -np.log(e0[k] - u * (e0[k] - e1[k])) / 3.0
        return np.exp(xs)

    return draw, vol


def _container(
    mix: Mix,
    packing_density: float,
    box_edge: float | None,
    d_min: float,
    d_max: float | None,
    classes_per_decade: int,
) -> tuple[float, NDArray, float]:
    """Box edge, size-class edges (coarse to fine) and top size of a population, checked."""
    if not (math.isfinite(packing_density) and 0 < packing_density < 1):
        raise CempackError(f"packing_density must be in (0, 1), got {packing_density!r}")
    if not (math.isfinite(d_min) and d_min > 0):
        raise CempackError(f"d_min must be a positive size in um, got {d_min!r}")
    if d_min < 0.05:
        raise CempackError(
            f"d_min = {d_min:g} um is below any measured PSD range; sizes are "
            "in um (did you give mm?)"
        )
    top = max(m.psd.d_max for m in mix.materials)
    d_hi = top if d_max is None else float(d_max)
    if not d_hi > d_min:
        raise CempackError(f"d_max ({d_hi:g} um) must be larger than d_min ({d_min:g} um)")
    L = 2.0 * d_hi if box_edge is None else float(box_edge)
    if not (math.isfinite(L) and L > 0):
        raise CempackError(f"box_edge must be a positive number of um, got {box_edge!r}")
    if L < d_hi:
        raise CempackError(
            f"box_edge {L:g} um is smaller than the largest particle size {d_hi:g} um "
            "(enlarge the box or cut the PSDs with d_max)"
        )
    edges = geometric_edges(d_min, d_hi, classes_per_decade)[::-1].copy()  # coarse to fine
    return L, edges, d_hi


def _class_volumes(
    mix: Mix,
    packing_density: float,
    L: float,
    edges: NDArray,
    truncation: str,
    excluded_volume: float = 0.0,
) -> tuple[NDArray, NDArray]:
    """Solid volume (um3) per size class (rows, coarse to fine) and material (columns) of a
    population in a box of edge ``L`` less ``excluded_volume``, and each material's passing
    at the class edges."""
    if truncation not in ("drop", "renormalize"):
        raise CempackError(f"truncation must be 'drop' or 'renormalize', got {truncation!r}")
    ex = float(excluded_volume)
    if not (math.isfinite(ex) and 0 <= ex < L**3):
        raise CempackError(
            f"the inclusions' volume {ex:.4g} um3 must be below the box's {L**3:.4g} um3"
        )
    vol = np.zeros((edges.size - 1, len(mix.materials)))
    qs = np.zeros((len(mix.materials), edges.size))
    for m, (mat, f) in enumerate(zip(mix.materials, mix.fractions, strict=True)):
        q = mat.psd.passing_at(edges)
        vol_k = packing_density * (L**3 - ex) * f * (q[:-1] - q[1:])
        if truncation == "renormalize" and q[0] - q[-1] > 0:
            vol_k = vol_k / (q[0] - q[-1])
        vol[:, m], qs[m] = vol_k, q
    return vol, qs


def estimate_counts(
    mix: Mix,
    packing_density: float,
    *,
    box_edge: float | None = None,
    d_min: float = D_MIN,
    d_max: float | None = None,
    classes_per_decade: int = DEFAULT_CLASSES_PER_DECADE,
    truncation: str = "drop",
    excluded_volume: float = 0.0,
) -> NDArray:
    """Expected particles per material of :func:`build_population`, without building it.

    Each class's solid volume ``packing_density * V * f * (Q(d_hi) - Q(d_lo))`` divided by
    the volume of a sphere of the class diameter (the geometric mean of its bounds): exact for
    representative diameters up to rounding, an estimate for continuous ones. Used to refuse
    a box too large for the memory before any allocation.

    Parameters
    ----------
    mix : Mix
        Materials and their solid volume fractions.
    packing_density : float
        Solid volume fraction of the paste.
    box_edge, d_min, d_max, classes_per_decade, truncation, excluded_volume
        As for :func:`build_population`.

    Returns
    -------
    ndarray
        Expected count per material (float).

    Examples
    --------
    >>> from cempack.psd import from_rrsb
    >>> from cempack.mix.materials import Material, Mix
    >>> m = Material("quartz", 2.65, "inert", from_rrsb(20.0, 1.0, 1.0, 200.0), beta=0.6)
    >>> n = estimate_counts(Mix([m], [1.0]), 0.6, box_edge=200.0)
    >>> bool(abs(n.sum() - build_population(Mix([m], [1.0]), 0.6, box_edge=200.0).n) < 50)
    True
    """
    L, edges, _ = _container(mix, packing_density, box_edge, d_min, d_max, classes_per_decade)
    vol, _ = _class_volumes(mix, packing_density, L, edges, truncation, excluded_volume)
    v1 = np.pi / 6 * np.sqrt(edges[:-1] * edges[1:]) ** 3
    return np.sum(vol / v1[:, None], axis=0)


def build_population(
    mix: Mix,
    packing_density: float,
    *,
    box_edge: float | None = None,
    d_min: float = D_MIN,
    d_max: float | None = None,
    classes_per_decade: int = DEFAULT_CLASSES_PER_DECADE,
    diameters: Literal["representative", "continuous"] = "representative",
    seed: int = 0,
    truncation: Literal["drop", "renormalize"] = "drop",
    excluded_volume: float = 0.0,
) -> Population:
    """Number of particles per material and size class for a container.

    Parameters
    ----------
    mix : Mix
        Materials and their solid volume fractions.
    packing_density : float
        Solid volume fraction of the paste (e.g. the measured PD of paper Table 4).
    box_edge : float, optional
        Container edge in um; default twice ``d_max`` (the paper: 2 x 500 um).
    d_min : float
        Lower cut of the PSDs in um (the paper: 6).
    d_max : float, optional
        Upper cut in um; default the largest size of the mix's PSDs.
    classes_per_decade : int
        Geometric size classes per decade between ``d_min`` and ``d_max``.
    diameters : {'representative', 'continuous'}
        Class diameter for every particle (the paper), or diameters drawn from the PSD
        inside each class.
    seed : int
        Seed for the continuous diameters (unused for representative ones).
    truncation : {'drop', 'renormalize'}
        What becomes of the volume of each PSD below ``d_min`` (and above ``d_max``):
        ``drop`` leaves it out (the packing holds PD x the share within the cuts: the paper's
        "stored granulometry limited to 6 um" read literally), ``renormalize`` rescales the
        cut PSD to 100 % so that the particles within the cuts carry the full packing density
        (more particles of every class; a material with more fines gains most, so the PC share
        of the particles and the PC spacing change too). docs/placement.md compares them.
    excluded_volume : float
        Volume (um3) of the container that inclusions take (``[[pack.inclusions]]``): the
        paste fills the rest, V = L^3 - excluded_volume.

    Returns
    -------
    Population
    """
    L, edges, d_hi = _container(mix, packing_density, box_edge, d_min, d_max, classes_per_decade)
    if diameters not in ("representative", "continuous"):
        raise CempackError(f"diameters must be 'representative' or 'continuous', got {diameters!r}")
    n_cls, n_mat = edges.size - 1, len(mix.materials)
    vol, qs = _class_volumes(mix, packing_density, L, edges, truncation, excluded_volume)
    counts = np.zeros((n_cls, n_mat), dtype=np.int64)
    target = np.zeros(n_mat)
    realised = np.zeros(n_mat)
    removed = np.zeros((n_mat, 2))
    rng = np.random.default_rng(seed)
    radii_parts, cls_parts, mat_parts = [], [], []
    class_d = np.sqrt(edges[:-1] * edges[1:])
    for m, mat in enumerate(mix.materials):
        q, vol_k = qs[m], vol[:, m]
        removed[m] = (float(q[-1]), float(1.0 - q[0]))  # below d_min, above d_max
        target[m] = vol_k.sum()
        carry = 0.0
        for k in range(n_cls):
            want = vol_k[k] + carry
            if diameters == "representative":
                v1 = np.pi / 6 * class_d[k] ** 3
                c = max(0, int(round(want / v1)))
                d = np.full(c, class_d[k])
            else:
                sampler = _number_cdf_sampler(mat.psd, edges[k + 1], edges[k])
                if sampler is None:
                    d = np.empty(0)
                else:
                    draw, v_mean = sampler
                    c = max(0, int(round(want / v_mean)))
                    d = draw(rng, c)
            got = float(np.sum(np.pi / 6 * d**3))
            carry = want - got
            counts[k, m] = d.size
            realised[m] += got
            radii_parts.append(d / 2)
            cls_parts.append(np.full(d.size, k, dtype=np.int64))
            mat_parts.append(np.full(d.size, m, dtype=np.int64))
    radii = np.concatenate(radii_parts)
    cls = np.concatenate(cls_parts)
    mats = np.concatenate(mat_parts)
    order = np.lexsort((mats, -radii))  # largest first, then by material
    if radii.size == 0:
        raise CempackError("the mix gives no particle above d_min in this box; enlarge the box")
    return Population(
        radii=radii[order],
        class_index=cls[order],
        material_index=mats[order],
        counts=counts,
        edges=edges,
        materials=[m.name for m in mix.materials],
        is_pc=np.array([m.is_cement for m in mix.materials]),
        box_edge=L,
        d_min=float(d_min),
        d_max=d_hi,
        packing_density=float(packing_density),
        fractions=np.asarray(mix.fractions),
        target_volume=target,
        realised_volume=realised,
        diameters=diameters,
        seed=int(seed),
        excluded_volume=float(excluded_volume),
        meta={
            "classes_per_decade": classes_per_decade,
            "removed_below_d_min": removed[:, 0].tolist(),
            "removed_above_d_max": removed[:, 1].tolist(),
            "truncation": truncation,
        },
    )


def assign_labels(class_index: ArrayLike, counts: ArrayLike, seed: int = 0) -> NDArray[np.int64]:
    """Material of each particle, chosen at random within each size class (paper, section 7).

    "The absolute number of PC particles of each size is calculated, and a random function
    selects the appropriate particles": for every class ``k`` the ``counts[k, m]`` particles
    of material ``m`` are a uniformly random subset of the particles of that class.

    Parameters
    ----------
    class_index : array_like (N,)
        Size class of each (placed) particle.
    counts : array_like (n_classes, n_materials)
        Particles of each material per class. A class may hold fewer particles than its
        counts (placement stopped by jamming): it then gets a random subset of the labels.
    seed : int

    Returns
    -------
    ndarray (N,) of material indices
    """
    cls = np.asarray(class_index, dtype=np.int64)
    cnt = np.asarray(counts, dtype=np.int64)
    sizes = np.bincount(cls, minlength=cnt.shape[0])
    if sizes.size != cnt.shape[0] or np.any(sizes > cnt.sum(axis=1)):
        raise CempackError("a size class holds more particles than its label counts")
    rng = np.random.default_rng(seed)
    out = np.empty(cls.size, dtype=np.int64)
    for k in np.flatnonzero(sizes):
        idx = np.flatnonzero(cls == k)
        labels = rng.permutation(np.repeat(np.arange(cnt.shape[1]), cnt[k]))
        # a class cut short by jamming keeps a random subset of its labels
        out[idx] = labels[: idx.size]
    return out
