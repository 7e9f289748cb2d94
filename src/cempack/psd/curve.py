"""Granulometry: the particle size distribution (PSD) by volume and its size classes.

A :class:`PSD` is a cumulative passing curve by volume, ``Q3(d)``: the volume fraction of the
solid finer than the size ``d`` (micrometres). Between the tabulated sizes the curve is
interpolated linearly in ``log d``, the usual convention for laser-diffraction data, which is
the same as assuming that the volume inside each measured interval is spread uniformly in
``log d``. Every derived quantity (classes, quantiles, specific surface) uses that one
convention, so they agree with each other exactly.

This is the first stage of the cempack pipeline (paper, sections 5 and 7): resampling onto
size classes (:meth:`PSD.classes`), truncation at ``d_min`` (:meth:`PSD.truncate`) and blending
of materials (:func:`blend`). Reading files is :mod:`cempack.psd.readers` and
:mod:`cempack.psd.formats`; the RRSB and log-normal models :mod:`cempack.psd.fits`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import PSDError

#: Sizes a curve may hold (um): from 1 pm (smaller than any atom, room for the lower tail of
#: a model curve) to 1 m (far above the largest aggregate sieve); no particle lies outside,
#: so a size there is a unit or a typing error.
SIZE_RANGE_UM = (1e-6, 1e6)

#: Largest deviation of a cumulative curve's end (or of a sum of class shares) from 100 % that
#: is accepted as rounding in an instrument export; the curve is then rescaled and a warning is
#: issued. Anything further off is an error.
ROUNDING_TOLERANCE = 0.005

__all__ = ["PSD", "SizeClasses", "Truncation", "geometric_edges", "blend"]


def _loginterp(x: NDArray, xp: NDArray, fp: NDArray) -> NDArray:
    """Interpolate ``fp(xp)`` at ``x`` linearly in ``log x``, constant beyond the ends."""
    return np.interp(np.log(x), np.log(xp), fp)


def spread_below(sizes: NDArray, passing: NDArray) -> tuple[NDArray, NDArray, str]:
    """A curve whose smallest size already has material passing, given a class below it.

    Laser-diffraction exports (Sympatec, Beckman, CILAS, Anton Paar: 0.25-4 % below the
    lowest channel) and sieve analyses (the washing fines below 0.063 mm) report material
    finer than their smallest size. That share is kept: it is spread over one more class
    reaching one class width below the smallest size (the ratio of the first two sizes,
    ``d_lo = d_0^2 / d_1``), where passing is 0. The choice is stated in the returned note.

    Parameters
    ----------
    sizes : ndarray
        Sizes (um), increasing, at least two.
    passing : ndarray
        Cumulative passing 0..1 at the sizes; ``passing[0] > 0``.

    Returns
    -------
    (ndarray, ndarray, str)
        The sizes and passing with the class prepended, and one line saying so.
    """
    lo = float(sizes[0] ** 2 / sizes[1])
    note = (
        f"{100 * passing[0]:.3g} % below the smallest size {sizes[0]:g} um (the finest the "
        f"file measures) put in a class from {lo:.3g} um (one class width below)"
    )
    return np.insert(sizes, 0, lo), np.insert(passing, 0, 0.0), note


@dataclass(frozen=True, eq=False)
class PSD:
    """A cumulative particle size distribution by volume.

    Parameters
    ----------
    sizes : array_like
        Particle sizes in micrometres, strictly increasing, all positive.
    passing : array_like
        Cumulative volume fraction finer than each size (0..1), non-decreasing, starting at 0
        and ending at 1.
    name : str
        A label (material name or file name).
    meta : dict
        Provenance: file, columns, unit detected, any rescaling applied.

    Notes
    -----
    Between tabulated sizes ``Q3`` is linear in ``log d``. Below the first size ``Q3 = 0``
    and above the last ``Q3 = 1``.

    Examples
    --------
    >>> psd = PSD([1.0, 10.0, 100.0], [0.0, 0.5, 1.0], name="demo")
    >>> round(psd.d50, 6)
    10.0
    """

    sizes: NDArray[np.float64]
    passing: NDArray[np.float64]
    name: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        sizes = np.asarray(self.sizes, dtype=float)
        passing = np.asarray(self.passing, dtype=float)
        label = f"PSD {self.name!r}" if self.name else "PSD"
        if sizes.ndim != 1 or passing.shape != sizes.shape:
            raise PSDError(f"{label}: sizes and passing must be 1-D arrays of the same length")
        if sizes.size < 2:
            raise PSDError(f"{label}: needs at least two sizes, got {sizes.size}")
        for arr, what in ((sizes, "size"), (passing, "passing")):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                i = int(bad[0])
                raise PSDError(f"{label}: {what} at index {i} is {arr[i]!r}, not a finite number")
        if np.any(sizes <= 0):
            i = int(np.flatnonzero(sizes <= 0)[0])
            raise PSDError(f"{label}: size at index {i} is {sizes[i]:g} um, sizes must be > 0")
        odd = (sizes < SIZE_RANGE_UM[0]) | (sizes > SIZE_RANGE_UM[1])
        if np.any(odd):
            i = int(np.flatnonzero(odd)[0])
            raise PSDError(
                f"{label}: size at index {i} is {sizes[i]:g} um, outside "
                f"{SIZE_RANGE_UM[0]:g}-{SIZE_RANGE_UM[1]:g} um (1 pm to 1 m); is the unit right?"
            )
        if np.any(np.diff(sizes) <= 0):
            i = int(np.flatnonzero(np.diff(sizes) <= 0)[0]) + 1
            raise PSDError(
                f"{label}: size at index {i} ({sizes[i]:g} um) is not larger than the one "
                f"before ({sizes[i - 1]:g} um); sizes must increase"
            )
        if np.any(np.diff(passing) < 0):
            i = int(np.flatnonzero(np.diff(passing) < 0)[0]) + 1
            raise PSDError(
                f"{label}: passing at {sizes[i]:g} um ({passing[i]:g}) is below the value "
                f"before it ({passing[i - 1]:g}); a cumulative curve cannot decrease"
            )
        if abs(passing[0]) > 1e-12:
            raise PSDError(
                f"{label}: passing at the smallest size {sizes[0]:g} um is {passing[0]:g}, "
                "not 0; add a smaller size at which nothing passes"
            )
        if abs(passing[-1] - 1.0) > 1e-9:
            raise PSDError(
                f"{label}: passing at the largest size {sizes[-1]:g} um is {passing[-1]:g}, "
                "not 1 (100 %)"
            )
        passing = passing.copy()
        passing[0], passing[-1] = 0.0, 1.0
        sizes.setflags(write=False)
        passing.setflags(write=False)
        object.__setattr__(self, "sizes", sizes)
        object.__setattr__(self, "passing", passing)

    # ------------------------------------------------------------------ evaluation
    def passing_at(self, d: ArrayLike) -> NDArray[np.float64]:
        """Cumulative volume fraction finer than ``d`` (um), log-linear interpolation.

        Parameters
        ----------
        d : array_like
            Sizes (um).
        """
        d = np.asarray(d, dtype=float)
        if np.any(d <= 0):
            raise PSDError(f"size must be > 0 um, got {d[d <= 0].ravel()[0]:g}")
        return _loginterp(d, self.sizes, self.passing)

    def quantile(self, q: ArrayLike) -> NDArray[np.float64]:
        """Size (um) below which the volume fraction ``q`` lies (``q`` in [0, 1]).

        The inverse of :meth:`passing_at`; ``quantile(0.5)`` is d50.

        Parameters
        ----------
        q : float
            Passing fraction (0..1), e.g. 0.5 for d50.
        """
        q = np.asarray(q, dtype=float)
        if np.any((q < 0) | (q > 1)) or not np.all(np.isfinite(q)):
            raise PSDError(f"quantile must be within 0..1, got {q}")
        idx = np.searchsorted(self.passing, q, side="left")
        idx = np.clip(idx, 1, self.sizes.size - 1)
        p0, p1 = self.passing[idx - 1], self.passing[idx]
        l0, l1 = np.log(self.sizes[idx - 1]), np.log(self.sizes[idx])
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(p1 > p0, (q - p0) / (p1 - p0), 1.0)
        return np.exp(l0 + np.clip(t, 0, 1) * (l1 - l0))

    @property
    def d10(self) -> float:
        """Size (um) with 10 % of the volume finer."""
        return float(self.quantile(0.1))

    @property
    def d50(self) -> float:
        """Median size by volume (um)."""
        return float(self.quantile(0.5))

    @property
    def d90(self) -> float:
        """Size (um) with 90 % of the volume finer."""
        return float(self.quantile(0.9))

    @property
    def d_min(self) -> float:
        """Smallest tabulated size (um), where nothing passes."""
        return float(self.sizes[0])

    @property
    def d_max(self) -> float:
        """Largest tabulated size (um), where everything passes."""
        return float(self.sizes[-1])

    def specific_surface(self, density: float | None = None) -> float:
        r"""Specific surface of spheres with this PSD.

        With the volume share :math:`w_k` of interval :math:`[a_k, b_k]` spread uniformly in
        :math:`\ln d`, the surface per solid volume is

        .. math:: S_v = \sum_k w_k \, \frac{6 (1/a_k - 1/b_k)}{\ln(b_k/a_k)}

        Parameters
        ----------
        density : float, optional
            Particle density in g/cm3. Without it the result is per volume.

        Returns
        -------
        float
            cm2/cm3 without ``density``, cm2/g (the unit of the Blaine value) with it. Spheres
            have the smallest surface of any shape, so this is a lower bound for real powders.
        """
        a, b = self.sizes[:-1], self.sizes[1:]
        w = np.diff(self.passing)
        s_per_um = float(np.sum(w * 6.0 * (1.0 / a - 1.0 / b) / np.log(b / a)))
        s_cm2_per_cm3 = s_per_um * 1e4
        if density is None:
            return s_cm2_per_cm3
        if not density > 0:
            raise PSDError(f"density must be > 0 g/cm3, got {density!r}")
        return s_cm2_per_cm3 / density

    # ------------------------------------------------------------------ transforms
    def classes(self, edges: ArrayLike) -> SizeClasses:
        """Resample onto size classes bounded by ``edges`` (um, increasing).

        Each class's diameter is the geometric mean of its bounds and its fraction is the
        volume of the curve between them. Volume outside the edges is reported in
        :attr:`SizeClasses.below` and :attr:`SizeClasses.above`, not folded into classes.

        Parameters
        ----------
        edges : array_like
            Class bounds (um), coarse to fine.
        """
        edges = np.asarray(edges, dtype=float)
        if edges.ndim != 1 or edges.size < 2 or np.any(np.diff(edges) <= 0) or edges[0] <= 0:
            raise PSDError("class edges must be at least two positive, increasing sizes in um")
        q = self.passing_at(edges)
        return SizeClasses(
            lower=edges[:-1],
            upper=edges[1:],
            fraction=np.diff(q),
            below=float(q[0]),
            above=float(1.0 - q[-1]),
            name=self.name,
        )

    def truncate(self, d_min: float | None = None, d_max: float | None = None) -> Truncation:
        """Cut the distribution at ``d_min`` and/or ``d_max`` (um).

        Returns the kept part as a new PSD (normalised to the kept volume) with the volume
        fractions removed below ``d_min`` and above ``d_max`` (fractions of the original).
        This is the paper's "the stored granulometry needs to be limited" (section 7).

        Parameters
        ----------
        d_min : float, optional
            Lower cut (um).
        d_max : float, optional
            Upper cut (um).
        """
        lo = self.sizes[0] if d_min is None else float(d_min)
        hi = self.sizes[-1] if d_max is None else float(d_max)
        if not (math.isfinite(lo) and lo > 0):
            raise PSDError(f"d_min must be a positive size in um, got {d_min!r}")
        if not math.isfinite(hi) or hi <= lo:
            raise PSDError(f"d_max ({hi:g} um) must be larger than d_min ({lo:g} um)")
        q_lo, q_hi = (float(v) for v in self.passing_at([lo, hi]))
        kept = q_hi - q_lo
        if kept <= 0:
            raise PSDError(
                f"PSD {self.name!r} has no volume between {lo:g} and {hi:g} um "
                f"(its range is {self.sizes[0]:g}..{self.sizes[-1]:g} um)"
            )
        inner = self.sizes[(self.sizes > lo) & (self.sizes < hi)]
        sizes = np.concatenate([[lo], inner, [hi]])
        passing = (self.passing_at(sizes) - q_lo) / kept
        meta = dict(self.meta, truncated=(lo, hi))
        return Truncation(
            psd=PSD(sizes, passing, name=self.name, meta=meta),
            removed_below=q_lo,
            removed_above=1.0 - q_hi,
        )

    def density_log(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The volume density per decade of size, ``q3lg = dQ3 / dlog10(d)``, per interval
        of the tabulated curve (where ``Q3`` is linear in ``log d``, so ``q3lg`` is constant).

        Returns
        -------
        centres : ndarray
            Geometric centre of each interval (um).
        q3lg : ndarray
            Volume fraction per decade of size in that interval (integrates to 1 over
            ``log10 d``).

        Examples
        --------
        >>> c, q = PSD([1.0, 10.0, 100.0], [0.0, 0.5, 1.0]).density_log()
        >>> c.round(3).tolist(), q.tolist()
        ([3.162, 31.623], [0.5, 0.5])
        """
        centres = np.sqrt(self.sizes[1:] * self.sizes[:-1])
        return centres, np.diff(self.passing) / np.diff(np.log10(self.sizes))

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """Plot the grading curve (percent passing on a log size axis); returns the axes.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw; a new figure if None.
        **kwargs
            Passed to :func:`cempack.interfaces.plots.plot_grading`.
        """
        from ..interfaces.plots import plot_grading

        return plot_grading([self], ax=ax, **kwargs)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly representation."""
        return {
            "name": self.name,
            "sizes_um": self.sizes.tolist(),
            "passing": self.passing.tolist(),
            "d10_um": self.d10,
            "d50_um": self.d50,
            "d90_um": self.d90,
        }


@dataclass(frozen=True, eq=False)
class SizeClasses:
    """A PSD resampled onto size classes.

    Attributes
    ----------
    lower, upper : ndarray
        Class bounds in um.
    fraction : ndarray
        Volume fraction of the whole PSD inside each class.
    below, above : float
        Volume fraction of the PSD below the first and above the last edge.
    """

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    fraction: NDArray[np.float64]
    below: float = 0.0
    above: float = 0.0
    name: str = ""

    @property
    def diameter(self) -> NDArray[np.float64]:
        """Class diameter: the geometric mean of the bounds (docs/cpm.md, notation)."""
        return np.sqrt(self.lower * self.upper)

    def number_fractions(self) -> NDArray[np.float64]:
        r"""Number fractions per class, :math:`n_k \propto v_k / d_k^3` (class diameters)."""
        n = self.fraction / self.diameter**3
        total = n.sum()
        return n / total if total > 0 else n


@dataclass(frozen=True, eq=False)
class Truncation:
    """Result of :meth:`PSD.truncate`: the kept PSD and the removed volume fractions."""

    psd: PSD
    removed_below: float
    removed_above: float

    @property
    def kept(self) -> float:
        """Volume fraction of the original PSD that was kept."""
        return 1.0 - self.removed_below - self.removed_above


def geometric_edges(d_lo: float, d_hi: float, per_decade: int = 10) -> NDArray[np.float64]:
    """Class edges from ``d_lo`` to ``d_hi`` (um) with ``per_decade`` geometric classes.

    The last class ends exactly at ``d_hi``; the number of classes is rounded up.

    Parameters
    ----------
    d_lo, d_hi : float
        Size range (um).
    per_decade : int
        Classes per decade.

    Examples
    --------
    >>> geometric_edges(1, 100, per_decade=2).round(3).tolist()
    [1.0, 3.162, 10.0, 31.623, 100.0]
    """
    if not (d_lo > 0 and d_hi > d_lo):
        raise PSDError(f"need 0 < d_lo < d_hi, got d_lo={d_lo!r}, d_hi={d_hi!r}")
    if per_decade < 1:
        raise PSDError(f"per_decade must be >= 1, got {per_decade!r}")
    n = max(1, math.ceil(per_decade * math.log10(d_hi / d_lo) - 1e-9))
    return np.geomspace(d_lo, d_hi, n + 1)


def blend(psds: Sequence[PSD], fractions: Sequence[float], name: str = "blend") -> PSD:
    r"""Volume-weighted blend of several PSDs: :math:`Q_3(d) = \sum_m f_m Q_{3,m}(d)`.

    ``fractions`` are volume fractions of the solids and must sum to 1 (no renormalisation).

    Parameters
    ----------
    psds : sequence of PSD
        The materials' PSDs.
    fractions : sequence of float
        Their solid volume fractions (sum 1).
    name : str
        Name of the blend.
    """
    fr = np.asarray(fractions, dtype=float)
    if len(psds) == 0 or fr.shape != (len(psds),):
        raise PSDError("blend needs one fraction per PSD")
    if not np.all(np.isfinite(fr)) or np.any(fr < 0):
        raise PSDError(f"blend fractions must be finite and >= 0, got {fr.tolist()}")
    if abs(fr.sum() - 1.0) > 1e-9:
        raise PSDError(f"blend fractions sum to {fr.sum():.6g}, not 1")
    sizes = np.unique(np.concatenate([p.sizes for p in psds]))
    passing = sum(f * p.passing_at(sizes) for f, p in zip(fr, psds, strict=True))
    return PSD(sizes, np.asarray(passing), name=name, meta={"blend": list(fr)})
