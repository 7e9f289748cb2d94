r"""RRSB and log-normal models of a PSD: curves from parameters and least-squares fits.

RRSB (Rosin-Rammler-Sperling-Bennett): :math:`Q_3(d) = 1 - \exp(-(d / x')^n)`;
log-normal: :math:`Q_3(d) = \Phi(\ln(d / d_{50}) / \sigma)`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import PSDError
from .curve import PSD

__all__ = ["PSDFit", "from_rrsb", "from_lognormal", "fit_rrsb", "fit_lognormal", "characterise"]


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
    from scipy.optimize import OptimizeWarning, curve_fit

    x, y = psd.sizes, psd.passing

    def f(d, a, b):
        return cdf(d, np.exp(a), np.exp(b))

    try:
        with warnings.catch_warnings():  # a covariance it cannot estimate is not our output
            warnings.simplefilter("ignore", OptimizeWarning)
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


def characterise(
    psd: PSD, *, density: float | None = None, d_min: float | None = None
) -> dict[str, Any]:
    """What ``cempack psd`` reports of a curve: d10/d50/d90, its range, the specific surface
    of spheres (per cm3, and per g with a ``density``), the RRSB and log-normal fits, and the
    volume share below ``d_min``. A fit that does not converge (a curve of three points, an
    odd shape) does not hide the rest: its entry under ``fits`` is ``{"failed": reason}``.

    Parameters
    ----------
    psd : PSD
        The curve.
    density : float, optional
        Particle density (g/cm3).
    d_min : float, optional
        A cut (um) whose truncation is reported.

    Returns
    -------
    dict
    """
    fits: dict[str, Any] = {}
    for model, fit in (("rrsb", fit_rrsb), ("lognormal", fit_lognormal)):
        try:
            f = fit(psd)
        except PSDError as exc:
            fits[model] = {"failed": str(exc)}
        else:
            fits[model] = {"params": f.params, "rmse": f.rmse, "r2": f.r2}
    res: dict[str, Any] = {
        "d10_um": psd.d10,
        "d50_um": psd.d50,
        "d90_um": psd.d90,
        "d_lo_um": psd.d_min,
        "d_hi_um": psd.d_max,
        "specific_surface_cm2_cm3": psd.specific_surface(),
        "fits": fits,
        "meta": psd.meta,
    }
    if density is not None:
        res["specific_surface_cm2_g"] = psd.specific_surface(density)
    if psd.meta.get("format") == "sieve":  # an aggregate: its fineness modulus
        from .sieves import fineness_modulus

        res["fineness_modulus"] = {s: fineness_modulus(psd, s) for s in ("EN", "ASTM")}
    if d_min is not None:
        tr = psd.truncate(d_min=d_min)
        res["truncation"] = {"d_min_um": d_min, "removed_below": tr.removed_below, "kept": tr.kept}
    return res
