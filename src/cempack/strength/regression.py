r"""Strength relations: linear regression of compressive strength on a metric.

The paper (section 8) correlates the measured compressive strength with the mean 100-NN PC
distance (:math:`R^2 = 0.677`) and with the w/c ratio (:math:`R^2 = 0.360`). :func:`linear_fit`
does ordinary least squares :math:`y = a + b x` with

.. math:: R^2 = 1 - \frac{\sum (y - \hat y)^2}{\sum (y - \bar y)^2},

and the standard errors of slope and intercept from :func:`scipy.stats.linregress`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._docs import shared
from ..errors import CempackError

__all__ = ["LinearFit", "linear_fit"]


@dataclass(frozen=True)
class LinearFit:
    """Result of :func:`linear_fit`: y = intercept + slope * x."""

    slope: float
    intercept: float
    r2: float
    slope_stderr: float
    intercept_stderr: float
    p_value: float
    n: int
    x_name: str = "x"
    y_name: str = "y"

    def predict(self, x: ArrayLike) -> np.ndarray:
        """Predicted y at x.

        Parameters
        ----------
        x : array_like
            Values of the metric.
        """
        return self.intercept + self.slope * np.asarray(x, dtype=float)

    def inverse(self, y: ArrayLike) -> np.ndarray:
        """The x at which the fit predicts y.

        Parameters
        ----------
        y : array_like
            Values of the response.
        """
        if self.slope == 0:
            raise CempackError("the fit has zero slope; it cannot be inverted")
        return (np.asarray(y, dtype=float) - self.intercept) / self.slope

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return asdict(self)

    @shared
    def plot(self, x: ArrayLike, y: ArrayLike, ax: Any = None, labels: Any = None) -> Any:
        """Scatter of the data with the fitted line and R2
        (:func:`cempack.interfaces.plots.plot_fit`).

        Parameters
        ----------
        %(fit_data)s

        Returns
        -------
        matplotlib Axes
        """
        from ..interfaces.plots import plot_fit

        return plot_fit(self, x, y, ax=ax, labels=labels)


def linear_fit(x: ArrayLike, y: ArrayLike, x_name: str = "x", y_name: str = "y") -> LinearFit:
    """Ordinary least squares of ``y`` on ``x`` with R2 and standard errors.

    Parameters
    ----------
    x, y : array_like
        Paired values, at least three, all finite; ``x`` must not be constant.
    x_name, y_name : str
        Labels kept in the result (used by plots and JSON).

    Examples
    --------
    >>> fit = linear_fit([1, 2, 3, 4], [2.0, 4.1, 5.9, 8.0])
    >>> round(fit.slope, 2), fit.r2 > 0.99
    (1.98, True)
    """
    from scipy.stats import linregress

    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise CempackError(f"{x_name} and {y_name} have {x.size} and {y.size} values")
    if x.size < 3:
        raise CempackError(f"a regression needs at least 3 points, got {x.size}")
    for arr, name in ((x, x_name), (y, y_name)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise CempackError(f"{name} value {bad[0] + 1} is {arr[bad[0]]}, not a number")
    if np.ptp(x) == 0:
        raise CempackError(f"{x_name} is constant ({x[0]:g}); nothing to regress on")
    r = linregress(x, y)
    return LinearFit(
        slope=float(r.slope),
        intercept=float(r.intercept),
        r2=float(r.rvalue**2),
        slope_stderr=float(r.stderr),
        intercept_stderr=float(r.intercept_stderr),
        p_value=float(r.pvalue) if math.isfinite(r.pvalue) else math.nan,
        n=int(x.size),
        x_name=x_name,
        y_name=y_name,
    )
