"""Granulometry: particle size distributions (PSDs) by volume.

A :class:`PSD` is a cumulative passing curve by volume, ``Q3(d)``: the volume fraction of the
solid finer than the size ``d`` (micrometres). Between the tabulated sizes the curve is
interpolated linearly in ``log d``, the usual convention for laser-diffraction data, which is
the same as assuming that the volume inside each measured interval is spread uniformly in
``log d``. Every derived quantity (classes, quantiles, specific surface) uses that one
convention, so they agree with each other exactly.

The functions here cover the first stage of the cempack pipeline (paper, sections 5 and 7):
reading instrument exports (:func:`read_psd`), resampling onto size classes
(:meth:`PSD.classes`), truncation at ``d_min`` (:meth:`PSD.truncate`), blending of materials
(:func:`blend`), RRSB and log-normal models (:func:`fit_rrsb`, :func:`fit_lognormal`,
:func:`from_rrsb`, :func:`from_lognormal`) and the grading-curve figure (:func:`plot_grading`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import CempackError, PSDError

#: Largest deviation of a cumulative curve's end (or of a sum of class shares) from 100 % that
#: is accepted as rounding in an instrument export; the curve is then rescaled and a warning is
#: issued. Anything further off is an error.
ROUNDING_TOLERANCE = 0.005

__all__ = [
    "PSD",
    "SizeClasses",
    "Truncation",
    "PSDFit",
    "geometric_edges",
    "blend",
    "read_psd",
    "read_export_text",
    "parse_psd_table",
    "from_rrsb",
    "from_lognormal",
    "fit_rrsb",
    "fit_lognormal",
]


def _loginterp(x: NDArray, xp: NDArray, fp: NDArray) -> NDArray:
    """Interpolate ``fp(xp)`` at ``x`` linearly in ``log x``, constant beyond the ends."""
    return np.interp(np.log(x), np.log(xp), fp)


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
            Passed to :func:`cempack.plots.plot_grading`.
        """
        from .plots import plot_grading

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


# ---------------------------------------------------------------------- reading files
def _parse_float(text: str, decimal: str) -> float:
    t = text.strip().strip('"').strip()
    if decimal == ",":
        if "." in t:
            raise ValueError(t)
        t = t.replace(",", ".")
    return float(t)


def _detect_delimiter(line: str, decimal: str) -> str | None:
    for cand in ("\t", ";", ",", "|"):
        if cand == decimal:
            continue
        if len(line.split(cand)) >= 2:
            return cand
    return None  # whitespace


def _split(line: str, delim: str | None) -> list[str]:
    return [c.strip() for c in (line.split(delim) if delim else line.split())]


def _resolve_column(col: int | str, header: list[str] | None, source: str, what: str) -> int:
    if isinstance(col, int):
        if col < 0:
            raise PSDError(f"{source}: {what} column index must be >= 0, got {col}")
        return col
    if header is None:
        raise PSDError(f"{source}: {what} column {col!r} given by name but the file has no header")
    names = [h.strip().strip('"').lower() for h in header]
    key = col.strip().lower()
    if key not in names:
        raise PSDError(f"{source}: no column named {col!r} for {what}; the header has {header}")
    return names.index(key)


def parse_psd_table(
    text: str,
    *,
    size_col: int | str = 0,
    passing_col: int | str | None = None,
    share_col: int | str | None = None,
    unit: Literal["auto", "percent", "fraction"] = "auto",
    share_bound: Literal["upper", "lower"] = "upper",
    delimiter: str | None = None,
    decimal: str = ".",
    size_unit: Literal["um", "mm"] = "um",
    source: str = "<text>",
    name: str = "",
) -> PSD:
    """Parse a PSD table from text (the body of :func:`read_psd`).

    Lines before the first row whose size column is a number form the header block; the last
    of them, if any, names the columns. Lines starting with ``#`` and blank lines are skipped.
    Every row after the header must parse: a bad value is an error naming the line.

    Parameters
    ----------
    text : str
        The file's text.
    size_col, passing_col, share_col : int or str
        Columns (index from 0 or header name) of sizes, cumulative passing, per-class shares.
    unit : {'auto', 'percent', 'fraction'}
        Unit of the values.
    share_bound : {'upper', 'lower'}
        Which class bound a share row's size is.
    delimiter : str, optional
        Column separator (detected if None).
    decimal : {'.', ','}
        Decimal mark.
    size_unit : {'um', 'mm'}
        Unit of the sizes.
    source : str
        Name of the source, for messages.
    name : str, optional
        Name of the PSD.
    """
    if passing_col is not None and share_col is not None:
        raise PSDError(f"{source}: give either passing_col or share_col, not both")
    if passing_col is None and share_col is None:
        passing_col = 1
    if unit not in ("auto", "percent", "fraction"):
        raise PSDError(f"{source}: unit must be 'auto', 'percent' or 'fraction', got {unit!r}")
    if share_bound not in ("upper", "lower"):
        raise PSDError(f"{source}: share_bound must be 'upper' or 'lower', got {share_bound!r}")
    if size_unit not in ("um", "mm"):
        raise PSDError(f"{source}: size_unit must be 'um' or 'mm', got {size_unit!r}")
    if decimal not in (".", ","):
        raise PSDError(f"{source}: decimal must be '.' or ',', got {decimal!r}")

    lines = [
        (i + 1, ln)
        for i, ln in enumerate(text.splitlines())
        if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not lines:
        raise PSDError(f"{source}: the file holds no data")
    delim = delimiter if delimiter is not None else _detect_delimiter(lines[-1][1], decimal)

    header: list[str] | None = None
    start = None
    for k, (_, ln) in enumerate(lines):
        cells = _split(ln, delim)
        probe = size_col if isinstance(size_col, int) else 0
        try:
            _parse_float(cells[probe], decimal)
        except (ValueError, IndexError):
            header = cells
            continue
        start = k
        break
    if start is None:
        raise PSDError(f"{source}: no row with a number in the size column was found")

    icol_size = _resolve_column(size_col, header, source, "size")
    value_col = passing_col if passing_col is not None else share_col
    assert value_col is not None
    what = "passing" if passing_col is not None else "share"
    icol_val = _resolve_column(value_col, header, source, what)

    sizes, values, rows = [], [], []
    for lineno, ln in lines[start:]:
        cells = _split(ln, delim)
        for icol, label in ((icol_size, "size"), (icol_val, what)):
            if icol >= len(cells):
                raise PSDError(
                    f"{source}, line {lineno}: has {len(cells)} columns, no column {icol} ({label})"
                )
        try:
            s = _parse_float(cells[icol_size], decimal)
        except ValueError:
            raise PSDError(
                f"{source}, line {lineno}: size {cells[icol_size]!r} is not a number"
            ) from None
        try:
            v = _parse_float(cells[icol_val], decimal)
        except ValueError:
            raise PSDError(
                f"{source}, line {lineno}: {what} {cells[icol_val]!r} is not a number"
            ) from None
        for val, label in ((s, "size"), (v, what)):
            if not math.isfinite(val):
                raise PSDError(f"{source}, line {lineno}: {label} is {val}, not a finite number")
        sizes.append(s)
        values.append(v)
        rows.append(lineno)

    sizes_a = np.asarray(sizes)
    vals = np.asarray(values)
    rows_a = np.asarray(rows)
    if sizes_a.size < 2:
        raise PSDError(f"{source}: needs at least two data rows, got {sizes_a.size}")
    bad = np.flatnonzero(sizes_a <= 0)
    if bad.size:
        i = bad[0]
        raise PSDError(f"{source}, line {rows_a[i]}: size {sizes_a[i]:g} must be > 0")
    meta: dict[str, Any] = {"source": source, "columns": {"size": size_col, what: value_col}}
    if size_unit == "mm":
        sizes_a = sizes_a * 1000.0
        meta["size_unit"] = "mm (converted to um)"
    if np.all(np.diff(sizes_a) < 0):
        sizes_a, vals, rows_a = sizes_a[::-1], vals[::-1], rows_a[::-1]
        meta["reversed"] = True
    d = np.diff(sizes_a)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        raise PSDError(
            f"{source}, line {rows_a[i]}: size {sizes_a[i]:g} um does not follow the sizes "
            "before it in order; sizes must strictly increase (or strictly decrease)"
        )
    if size_unit == "um" and sizes_a[-1] < 1.0:
        raise PSDError(
            f"{source}: the largest size is {sizes_a[-1]:g}, which as micrometres is finer than "
            "any cement or filler; were the sizes given in mm? (set size_unit='mm')"
        )

    if unit == "auto":
        unit = "percent" if np.max(vals) > 1.0 + 1e-9 else "fraction"
        meta["unit_detected"] = unit
    scale = 100.0 if unit == "percent" else 1.0
    sym = " %" if unit == "percent" else ""
    neg = np.flatnonzero(vals < 0)
    if neg.size:
        i = neg[0]
        raise PSDError(f"{source}, line {rows_a[i]}: {what} {vals[i]:g}{sym} is negative")
    frac = vals / scale

    if what == "passing":
        over = np.flatnonzero(frac > 1.0 + 1e-9)
        if over.size:
            i = over[0]
            raise PSDError(f"{source}, line {rows_a[i]}: passing {vals[i]:g}{sym} is above 100 %")
        dec = np.flatnonzero(np.diff(frac) < 0)
        if dec.size:
            i = dec[0] + 1
            raise PSDError(
                f"{source}, line {rows_a[i]}: passing {vals[i]:g}{sym} is below the previous "
                f"value {vals[i - 1]:g}{sym}; a cumulative curve cannot decrease"
            )
        passing = frac
    else:
        if share_bound == "upper":
            if frac[0] > 0:
                raise PSDError(
                    f"{source}, line {rows_a[0]}: share {vals[0]:g}{sym} belongs to a class "
                    f"below {sizes_a[0]:g} um with no lower bound; the first row's share must "
                    "be 0 (or use share_bound='lower')"
                )
            passing = np.cumsum(frac)
        else:
            if frac[-1] > 0:
                raise PSDError(
                    f"{source}, line {rows_a[-1]}: share {vals[-1]:g}{sym} belongs to a class "
                    f"above {sizes_a[-1]:g} um with no upper bound; the last row's share must "
                    "be 0 (or use share_bound='upper')"
                )
            passing = np.concatenate([[0.0], np.cumsum(frac[:-1])])
    if passing[0] > 1e-9:
        raise PSDError(
            f"{source}, line {rows_a[0]}: passing at the smallest size {sizes_a[0]:g} um is "
            f"{vals[0]:g}{sym}, not 0; the curve must start where nothing passes"
        )
    top = passing[-1]
    if abs(top - 1.0) > ROUNDING_TOLERANCE:
        label = "passing at the largest size" if what == "passing" else "the shares sum to"
        raise PSDError(
            f"{source}: {label} {top * scale:g}{sym}, not 100 % (more than "
            f"{ROUNDING_TOLERANCE * 100:g} percentage points off)"
        )
    if top != 1.0:
        warnings.warn(
            f"{source}: curve ends at {top * 100:.3f} %, rescaled to 100 % (rounding)",
            stacklevel=2,
        )
        meta["rescaled_from"] = float(top)
        passing = passing / top
    return PSD(sizes_a, passing, name=name or Path(source).stem, meta=meta)


def read_psd(path: str | Path, **options: Any) -> PSD:
    """Read a PSD from a CSV/TSV file, e.g. a laser-diffraction export.

    Parameters
    ----------
    path : str or Path
        The file. A header block before the table is skipped; its last line names columns.
    size_col : int or str, default 0
        Column with the particle size (index from 0, or header name).
    passing_col : int or str, optional
        Column with the cumulative passing by volume (default: column 1).
    share_col : int or str, optional
        Column with the volume share of each class instead of a cumulative curve.
    unit : {'auto', 'percent', 'fraction'}
        Unit of the passing/share values; ``auto`` takes percent if any value exceeds 1.
    share_bound : {'upper', 'lower'}
        Whether a row's share is for the class ending (``upper``) or starting at its size.
    delimiter : str, optional
        Column separator; detected among tab, ``;``, ``,``, ``|`` and whitespace by default.
    decimal : {'.', ','}
        Decimal mark (``,`` for many European instrument exports).
    size_unit : {'um', 'mm'}
        Unit of the size column; converted to um.
    name : str, optional
        Label of the PSD (default: the file stem).

    Returns
    -------
    PSD

    Raises
    ------
    PSDError
        Naming the file, line and value of the first problem found.
    """
    p = Path(path)
    text, _ = read_export_text(p)
    return parse_psd_table(text, source=str(p), **options)


def read_export_text(path: str | Path) -> tuple[str, str]:
    """The text of a PSD file or instrument export and its encoding: a regular file of
    bounded size (:func:`cempack.limits.read_input_bytes`), UTF-8 with or without a BOM, else
    cp1252 (Windows instrument software; a micro sign as byte 0xB5).

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    (str, str)
        The text and ``'utf-8'`` or ``'cp1252'``.

    Raises
    ------
    PSDError
        Not a regular file, too large, or not text (NUL bytes).
    """
    from .limits import read_input_bytes

    p = Path(path)
    try:
        data = read_input_bytes(p, "PSD file")
    except CempackError as exc:
        raise PSDError(str(exc)) from None
    try:
        text, encoding = data.decode("utf-8-sig"), "utf-8"
    except UnicodeDecodeError:
        text, encoding = data.decode("cp1252", errors="replace"), "cp1252"
    if "\x00" in text:
        raise PSDError(f"{p}: not a text PSD export (it holds NUL bytes)")
    return text, encoding


# ---------------------------------------------------------------------- models and fits
def _rrsb_cdf(d: NDArray, x_prime: float, n: float) -> NDArray:
    return 1.0 - np.exp(-((d / x_prime) ** n))


def _lognormal_cdf(d: NDArray, d50: float, sigma: float) -> NDArray:
    from scipy.special import ndtr

    return ndtr(np.log(d / d50) / sigma)


def _model_psd(cdf, params, d_lo, d_hi, points, name, model) -> PSD:
    if not (d_lo > 0 and d_hi > d_lo):
        raise PSDError(f"{model}: need 0 < d_lo < d_hi, got d_lo={d_lo!r}, d_hi={d_hi!r}")
    if points < 3:
        raise PSDError(f"{model}: points must be >= 3, got {points!r}")
    sizes = np.geomspace(d_lo, d_hi, int(points))
    f = cdf(sizes, *params)
    lo, hi = f[0], f[-1]
    if hi - lo <= 0:
        raise PSDError(f"{model}: no volume between {d_lo:g} and {d_hi:g} um")
    meta = {
        "model": model,
        "params": list(params),
        "model_volume_below_d_lo": float(lo),
        "model_volume_above_d_hi": float(1.0 - hi),
    }
    return PSD(sizes, (f - lo) / (hi - lo), name=name, meta=meta)


def from_rrsb(
    x_prime: float, n: float, d_lo: float, d_hi: float, points: int = 60, name: str = "RRSB"
) -> PSD:
    r"""PSD of a Rosin-Rammler-Sperling-Bennett model truncated to ``[d_lo, d_hi]``.

    .. math:: Q_3(d) = 1 - \exp\left[-(d/x')^n\right]

    The model's tails outside ``[d_lo, d_hi]`` are cut and the rest scaled to 100 %; the cut
    volumes are recorded in ``meta``.

    Parameters
    ----------
    x_prime : float
        Position parameter x' (um): 63.2 % of the volume is finer.
    n : float
        Uniformity (slope) parameter.
    d_lo, d_hi : float
        Range of the curve in um.
    points : int
        Number of log-spaced sizes.
    name : str
        Name of the PSD.

    Examples
    --------
    >>> psd = from_rrsb(10.0, 1.0, 0.1, 200.0)
    >>> 6.0 < psd.d50 < 7.5
    True
    """
    if not (x_prime > 0 and n > 0):
        raise PSDError(f"RRSB needs x_prime > 0 and n > 0, got x_prime={x_prime!r}, n={n!r}")
    return _model_psd(_rrsb_cdf, (x_prime, n), d_lo, d_hi, points, name, "rrsb")


def from_lognormal(
    d50: float, sigma: float, d_lo: float, d_hi: float, points: int = 60, name: str = "lognormal"
) -> PSD:
    r"""PSD of a log-normal volume distribution truncated to ``[d_lo, d_hi]``.

    .. math:: Q_3(d) = \Phi\left(\frac{\ln(d/d_{50})}{\sigma}\right)

    Parameters
    ----------
    d50 : float
        Median diameter (um).
    sigma : float
        Geometric standard deviation of ln d.
    d_lo, d_hi : float
        Size range (um).
    points : int
        Points of the curve.
    name : str
        Name of the PSD.
    """
    if not (d50 > 0 and sigma > 0):
        raise PSDError(f"log-normal needs d50 > 0 and sigma > 0, got {d50!r}, {sigma!r}")
    return _model_psd(_lognormal_cdf, (d50, sigma), d_lo, d_hi, points, name, "lognormal")


@dataclass(frozen=True)
class PSDFit:
    """A fitted PSD model.

    Attributes
    ----------
    model : str
        ``'rrsb'`` (params x' in um, n) or ``'lognormal'`` (params d50 in um, sigma).
    params : dict
        Fitted parameters by name.
    rmse : float
        Root-mean-square deviation of the cumulative curve (fraction, 0..1).
    r2 : float
        Coefficient of determination of the cumulative curve.
    """

    model: str
    params: dict[str, float]
    rmse: float
    r2: float

    def psd(self, d_lo: float, d_hi: float, points: int = 60) -> PSD:
        """A PSD built from the fitted parameters on ``[d_lo, d_hi]``.

        Parameters
        ----------
        d_lo, d_hi : float
            Size range (um).
        points : int
            Points of the curve.
        """
        if self.model == "rrsb":
            return from_rrsb(self.params["x_prime"], self.params["n"], d_lo, d_hi, points)
        return from_lognormal(self.params["d50"], self.params["sigma"], d_lo, d_hi, points)


def _fit(psd: PSD, cdf, p0, names, model) -> PSDFit:
    from scipy.optimize import curve_fit

    x, y = psd.sizes, psd.passing

    def f(d, a, b):
        return cdf(d, np.exp(a), np.exp(b))

    try:
        popt, _ = curve_fit(f, x, y, p0=np.log(p0), maxfev=20000)
    except RuntimeError as exc:
        raise PSDError(f"{model} fit to PSD {psd.name!r} did not converge: {exc}") from None
    resid = y - f(x, *popt)
    ss_res = float(np.sum(resid**2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    params = dict(zip(names, (float(v) for v in np.exp(popt)), strict=True))
    return PSDFit(
        model=model,
        params=params,
        rmse=math.sqrt(ss_res / x.size),
        r2=1.0 - ss_res / ss_tot if ss_tot > 0 else float("nan"),
    )


def fit_rrsb(psd: PSD) -> PSDFit:
    """Least-squares fit of the RRSB model (x', n) to a measured cumulative curve.

    Parameters
    ----------
    psd : PSD
        The measured curve.
    """
    x_prime0 = float(psd.quantile(1.0 - math.exp(-1.0)))
    return _fit(psd, _rrsb_cdf, (x_prime0, 1.0), ("x_prime", "n"), "rrsb")


def fit_lognormal(psd: PSD) -> PSDFit:
    """Least-squares fit of the log-normal model (d50, sigma) to a measured cumulative curve.

    Parameters
    ----------
    psd : PSD
        The measured curve.
    """
    d16, d50, d84 = (float(v) for v in psd.quantile([0.16, 0.5, 0.84]))
    sigma0 = max(0.05, 0.5 * math.log(d84 / d16))
    return _fit(psd, _lognormal_cdf, (d50, sigma0), ("d50", "sigma"), "lognormal")
