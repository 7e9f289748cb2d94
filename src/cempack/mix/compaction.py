r"""Experimental packing density of a paste from a compaction test (paper, section 4).

After Lowke et al.: the paste is compacted in an extraction cell at several pressures (the
paper: 2, 4, 10 and 40 MPa) until equilibrium; the pore solution left in the sample equals its
void volume. With the solid volume :math:`V_s` and the remaining water volume :math:`V_w`,

.. math:: \phi(p) = \frac{V_s}{V_s + V_w},

and the paste's packing density is the quadratic regression
:math:`\phi(p) = c_0 + c_1 p + c_2 p^2` extrapolated to zero pressure, :math:`\phi_{exp} = c_0`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CempackError

__all__ = ["CompactionFit", "fit_compaction", "read_compaction"]


@dataclass(frozen=True, eq=False)
class CompactionFit:
    """Result of :func:`fit_compaction`.

    Attributes
    ----------
    pressure_mpa, packing_density : ndarray
        Per measurement: pressure and packing density V_s / (V_s + V_w).
    coefficients : tuple
        (c0, c1, c2) of phi = c0 + c1 p + c2 p^2.
    packing_density_at_zero : float
        The extrapolated packing density c0 (the paper's phi_paste,exp).
    r2 : float
        Coefficient of determination of the quadratic fit.
    """

    pressure_mpa: NDArray[np.float64]
    packing_density: NDArray[np.float64]
    coefficients: tuple[float, float, float]
    packing_density_at_zero: float
    r2: float

    def to_dict(self) -> dict:
        """JSON-friendly dict."""
        return {
            "points": [
                {"pressure_mpa": float(p), "packing_density": float(v)}
                for p, v in zip(self.pressure_mpa, self.packing_density, strict=True)
            ],
            "coefficients": list(self.coefficients),
            "packing_density_at_zero": self.packing_density_at_zero,
            "r2": self.r2,
        }

    def plot(self, ax: Any = None) -> Any:
        """Packing density against pressure with the fitted parabola
        (:func:`cempack.interfaces.plots.plot_compaction`).

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw; a new figure if None.

        Returns
        -------
        matplotlib Axes
        """
        from ..interfaces.plots import plot_compaction

        return plot_compaction(self, ax=ax)


def fit_compaction(
    pressure_mpa: ArrayLike, volume_solids: ArrayLike, volume_water: ArrayLike
) -> CompactionFit:
    """Packing density per pressure and its quadratic extrapolation to zero pressure.

    Parameters
    ----------
    pressure_mpa : array_like
        Compaction pressure per measurement (MPa, > 0); at least three distinct pressures.
    volume_solids : array_like
        Solid volume of the sample (any volume unit, e.g. cm3).
    volume_water : array_like
        Volume of pore solution left in the sample after compaction (same unit).

    Returns
    -------
    CompactionFit
    """
    p = np.asarray(pressure_mpa, dtype=float).ravel()
    vs = np.asarray(volume_solids, dtype=float).ravel()
    vw = np.asarray(volume_water, dtype=float).ravel()
    if not (p.shape == vs.shape == vw.shape):
        raise CempackError("pressure, solid volume and water volume need one value per test")
    for arr, name in ((p, "pressure_mpa"), (vs, "volume_solids"), (vw, "volume_water")):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise CempackError(f"{name} of test {bad[0] + 1} is {arr[bad[0]]}, not a number")
    for arr, name, strict in (
        (p, "pressure_mpa", True),
        (vs, "volume_solids", True),
        (vw, "volume_water", False),
    ):
        bad = np.flatnonzero(arr <= 0 if strict else arr < 0)
        if bad.size:
            rel = "> 0" if strict else ">= 0"
            raise CempackError(f"{name} of test {bad[0] + 1} is {arr[bad[0]]:g}; must be {rel}")
    if np.unique(p).size < 3:
        raise CempackError(
            f"a quadratic extrapolation needs at least three different pressures, got "
            f"{np.unique(p).size}"
        )
    phi = vs / (vs + vw)
    c2, c1, c0 = np.polyfit(p, phi, 2)
    pred = c0 + c1 * p + c2 * p**2
    ss_res = float(np.sum((phi - pred) ** 2))
    ss_tot = float(np.sum((phi - phi.mean()) ** 2))
    if not 0 < c0 < 1:
        raise CempackError(
            f"the extrapolated packing density is {c0:.4g}, outside (0, 1); check the volumes"
        )
    return CompactionFit(
        pressure_mpa=p,
        packing_density=phi,
        coefficients=(float(c0), float(c1), float(c2)),
        packing_density_at_zero=float(c0),
        r2=1.0 - ss_res / ss_tot if ss_tot > 0 else math.nan,
    )


def read_compaction(path: str | Path) -> CompactionFit:
    """Read a compaction CSV and fit it.

    The file has a header with the columns ``pressure_mpa``, ``volume_solids`` and
    ``volume_water`` (one row per test; replicates allowed).

    Parameters
    ----------
    path : str or Path
        CSV with columns pressure_mpa, volume_solids, volume_water.
    """
    from ..io import numeric_column, read_table

    path = Path(path)
    table = read_table(path)
    need = ("pressure_mpa", "volume_solids", "volume_water")
    missing = [k for k in need if k not in table]
    if missing:
        raise CempackError(
            f"{path}: needs the columns {', '.join(need)}; lacks {', '.join(missing)}"
        )
    cols = {k: numeric_column(table, k, str(path)) for k in need}
    return fit_compaction(*(cols[k] for k in need))
