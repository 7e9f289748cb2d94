r"""Compressible Packing Model (CPM) of de Larrard: virtual and actual packing density.

Implements the CPM as given by de Larrard (1999), *Concrete Mixture Proportioning: a
scientific approach*, chapter 1, which the paper (section 3) uses with K = 9. The paper prints
Eq. (1), (3) and (4) with typos; the forms below are de Larrard's (docs/cpm.md in the
repository, and the README). In particular the paper's wall-effect coefficient
:math:`b_{ij} = 1 - (d_i/d_j)^{1.5}` is a typo for :math:`1 - (1 - d_i/d_j)^{1.5}`, and its
Eq. (4) sums over the wrong index.

For monosized classes of diameters :math:`d_i`, volume fractions :math:`y_i` (summing to 1)
and residual packing densities :math:`\beta_i`, the virtual packing density when class *i* is
dominant is

.. math::

    \gamma_i = \frac{\beta_i}{1 - \sum_{j:\,d_j > d_i}
        \left[1 - \beta_i + b_{ij}\beta_i\left(1 - 1/\beta_j\right)\right] y_j
        - \sum_{j:\,d_j < d_i} \left[1 - a_{ij}\beta_i/\beta_j\right] y_j}

with the loosening and wall-effect coefficients

.. math::

    a_{ij} = \sqrt{1 - (1 - d_j/d_i)^{1.02}}, \qquad
    b_{ij} = 1 - (1 - d_i/d_j)^{1.50},

and :math:`\gamma = \min_i \gamma_i` over the classes present. The actual packing density
:math:`\Phi` is the root of the compaction index

.. math:: K = \sum_i \frac{y_i/\beta_i}{1/\Phi - 1/\gamma_i},

which increases strictly from 0 to infinity on :math:`(0, \gamma)`. Classes of equal diameter
have :math:`a = b = 1`, so splitting a class changes nothing, and the order of the input
arrays does not matter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._docs import shared
from ..errors import CempackError
from ._cpm_kernels import batch_packing_density, solve_phi

__all__ = [
    "COMPACTION_INDEX",
    "compaction_index_for",
    "loosening_coefficient",
    "wall_effect_coefficient",
    "interaction_matrix",
    "virtual_packing_density",
    "packing_density",
    "compaction_index",
    "cpm",
    "CPMResult",
    "calibrate_beta",
    "BlendEvaluator",
]

#: Compaction index K per placing process (de Larrard 1999, table 1.2; docs/cpm.md).
COMPACTION_INDEX = {
    "pouring": 4.1,
    "rodding": 4.5,
    "vibration": 4.75,
    "vibration+compression": 9.0,
    "wet packing": 6.7,
}
#: Default compaction index: vibration + compression, the paper's (de Larrard's K = 9).
DEFAULT_K = COMPACTION_INDEX["vibration+compression"]
#: Other spellings of the placing processes of :data:`COMPACTION_INDEX`.
PROCESS_ALIASES = {
    "wet": "wet packing",
    "vicat": "wet packing",
    "wet/vicat": "wet packing",
    "vibration + compression": "vibration+compression",
    "vibration and compression": "vibration+compression",
    "compression": "vibration+compression",
}


def compaction_index_for(value: float | str) -> float:
    """The compaction index K of a number or of a placing process named as in
    :data:`COMPACTION_INDEX` (de Larrard 1999, table 1.2): pouring 4.1, rodding 4.5,
    vibration 4.75, wet packing (Vicat) 6.7, vibration + compression 9.

    Parameters
    ----------
    value : float or str
        K itself (a positive number, also as text) or a process name (case does not matter).

    Returns
    -------
    float

    Examples
    --------
    >>> compaction_index_for("Vibration"), compaction_index_for("9")
    (4.75, 9.0)
    """
    if isinstance(value, str):
        key = " ".join(value.strip().lower().split())
        key = PROCESS_ALIASES.get(key, key)
        if key in COMPACTION_INDEX:
            return COMPACTION_INDEX[key]
        try:
            value = float(key)
        except ValueError:
            names = ", ".join(f"{k} ({v:g})" for k, v in COMPACTION_INDEX.items())
            raise CempackError(
                f"compaction index {value!r} is neither a number nor a placing process; the "
                f"processes are {names}"
            ) from None
    if isinstance(value, bool) or not (math.isfinite(float(value)) and float(value) > 0):
        raise CempackError(f"compaction index K must be a positive number, got {value!r}")
    return float(value)


def loosening_coefficient(d_coarse: ArrayLike, d_fine: ArrayLike) -> NDArray[np.float64]:
    r"""Loosening effect :math:`a_{ij} = \sqrt{1 - (1 - d_j/d_i)^{1.02}}` of fine class *j*
    on a dominant coarse class *i* (``d_fine <= d_coarse``). 0 for very different sizes, 1 for
    equal sizes.

    Parameters
    ----------
    d_coarse : array_like
        Diameter of the dominant coarse class (um).
    d_fine : array_like
        Diameter of the fine class (um), <= d_coarse.
    """
    r = np.asarray(d_fine, dtype=float) / np.asarray(d_coarse, dtype=float)
    return np.sqrt(1.0 - (1.0 - r) ** 1.02)


def wall_effect_coefficient(d_fine: ArrayLike, d_coarse: ArrayLike) -> NDArray[np.float64]:
    r"""Wall effect :math:`b_{ij} = 1 - (1 - d_i/d_j)^{1.50}` of coarse class *j* on a
    dominant fine class *i* (``d_fine <= d_coarse``). 0 for very different sizes, 1 for equal
    sizes. (The paper's Eq. (3) drops the inner ``1 -``; that is a typo.)

    Parameters
    ----------
    d_fine : array_like
        Diameter of the dominant fine class (um).
    d_coarse : array_like
        Diameter of the coarse class (um), >= d_fine.
    """
    r = np.asarray(d_fine, dtype=float) / np.asarray(d_coarse, dtype=float)
    return 1.0 - (1.0 - r) ** 1.5


def _validate(d: ArrayLike, y: ArrayLike, beta: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    d = np.atleast_1d(np.asarray(d, dtype=float))
    y = np.atleast_1d(np.asarray(y, dtype=float))
    beta = np.broadcast_to(np.asarray(beta, dtype=float), d.shape).copy()
    if y.shape != d.shape:
        raise CempackError(f"d and y must have the same length, got {d.size} and {y.size}")
    if d.size == 0:
        raise CempackError("the CPM needs at least one size class")
    for arr, name in ((d, "d"), (y, "y"), (beta, "beta")):
        if not np.all(np.isfinite(arr)):
            raise CempackError(f"{name} holds a non-finite value: {arr[~np.isfinite(arr)][0]}")
    if np.any(d <= 0):
        raise CempackError(f"class diameters must be > 0 um, got {d[d <= 0][0]:g}")
    if np.any(y < 0):
        raise CempackError(f"volume fractions y must be >= 0, got {y[y < 0][0]:g}")
    if abs(y.sum() - 1.0) > 1e-6:
        raise CempackError(f"volume fractions y sum to {y.sum():.6g}, not 1")
    if np.any((beta <= 0) | (beta >= 1)):
        bad = beta[(beta <= 0) | (beta >= 1)][0]
        raise CempackError(f"residual packing density beta must be in (0, 1), got {bad:g}")
    return d, y, beta


def _validate_K(K: float) -> float:
    K = float(K)
    if not K > 0:
        raise CempackError(f"compaction index K must be > 0, got {K!r}")
    return K


def interaction_matrix(d: ArrayLike, beta: ArrayLike) -> NDArray[np.float64]:
    r"""The matrix :math:`M` with :math:`\gamma_i = \beta_i / (1 - \sum_j M_{ij} y_j)`.

    :math:`M_{ij} = 1 - \beta_i + b_{ij}\beta_i(1 - 1/\beta_j)` for :math:`d_j \ge d_i`,
    :math:`M_{ij} = 1 - a_{ij}\beta_i/\beta_j` for :math:`d_j < d_i`, :math:`M_{ii} = 0`.
    It does not depend on the fractions, which makes blends cheap to evaluate.

    Parameters
    ----------
    d : array_like
        Class diameters (um), coarse to fine.
    beta : array_like
        Residual packing densities of the classes.
    """
    d = np.asarray(d, dtype=float)
    beta = np.broadcast_to(np.asarray(beta, dtype=float), d.shape)
    di, dj = d[:, None], d[None, :]
    bi, bj = beta[:, None], beta[None, :]
    coarser = dj >= di
    with np.errstate(invalid="ignore"):
        wall = (
            1.0
            - bi
            + wall_effect_coefficient(np.minimum(di, dj), np.maximum(di, dj))
            * bi
            * (1.0 - 1.0 / bj)
        )
        loose = 1.0 - loosening_coefficient(np.maximum(di, dj), np.minimum(di, dj)) * bi / bj
    m = np.where(coarser, wall, loose)
    np.fill_diagonal(m, 0.0)
    return m


def _gamma_i(d: NDArray, y: NDArray, beta: NDArray) -> NDArray:
    m = interaction_matrix(d, beta)
    return beta / (1.0 - m @ y)


def virtual_packing_density(d: ArrayLike, y: ArrayLike, beta: ArrayLike) -> float:
    """Virtual packing density :math:`\\gamma = \\min_i \\gamma_i` (de Larrard 1999, eq. 1.20).

    Parameters
    ----------
    d : array_like
        Class diameters in um, any order.
    y : array_like
        Solid volume fractions per class, summing to 1; classes with ``y = 0`` are skipped.
    beta : array_like or float
        Residual packing density per class (0 < beta < 1).

    Returns
    -------
    float

    Examples
    --------
    >>> round(virtual_packing_density([100.0], [1.0], [0.64]), 4)
    0.64
    """
    d, y, beta = _validate(d, y, beta)
    g = _gamma_i(d, y, beta)
    return float(g[y > 0].min())


@shared
def packing_density(d: ArrayLike, y: ArrayLike, beta: ArrayLike, K: float = DEFAULT_K) -> float:
    """Actual packing density :math:`\\Phi` of the CPM for compaction index ``K``.

    Solves :math:`K = \\sum_i (y_i/\\beta_i)/(1/\\Phi - 1/\\gamma_i)` (de Larrard 1999, eq.
    1.36). ``K = 9`` (vibration plus 10 kPa compression) is the paper's choice; see
    :data:`COMPACTION_INDEX` for others. Arguments as for :func:`virtual_packing_density`.

    Parameters
    ----------
    %(cpm_classes)s
    %(cpm_K)s

    Examples
    --------
    A single class: :math:`\\Phi = \\beta/(1 + 1/K)`.

    >>> round(packing_density([10.0], [1.0], [0.64], K=DEFAULT_K), 4)
    0.576
    """
    return cpm(d, y, beta, K).phi


def compaction_index(d: ArrayLike, y: ArrayLike, beta: ArrayLike, phi: float) -> float:
    """Compaction index K of a packing of density ``phi`` (the forward form of the CPM).

    Parameters
    ----------
    d : array_like
        Class diameters (um).
    y : array_like
        Solid volume fractions of the classes (sum 1).
    beta : array_like
        Residual packing densities of the classes.
    phi : float
        Actual packing density.
    """
    d, y, beta = _validate(d, y, beta)
    g = _gamma_i(d, y, beta)
    keep = y > 0
    if not 0 < phi < g[keep].min():
        raise CempackError(f"phi must be in (0, gamma={g[keep].min():.4f}), got {phi!r}")
    return float(np.sum((y[keep] / beta[keep]) / (1.0 / phi - 1.0 / g[keep])))


@dataclass(frozen=True, eq=False)
class CPMResult:
    """Full CPM result for one blend.

    Attributes
    ----------
    d, y, beta : ndarray
        The classes as given (input order).
    gamma_i : ndarray
        Virtual packing density with each class dominant (NaN where ``y = 0``).
    gamma : float
        Virtual packing density of the blend, the smallest ``gamma_i``.
    dominant : int
        Index of the dominant class (the one giving ``gamma``).
    phi : float
        Actual packing density for compaction index ``K``.
    K : float
        The compaction index used.
    K_i : ndarray
        Contribution of each class to K at ``phi``.
    """

    d: NDArray[np.float64]
    y: NDArray[np.float64]
    beta: NDArray[np.float64]
    gamma_i: NDArray[np.float64]
    gamma: float
    dominant: int
    phi: float
    K: float
    K_i: NDArray[np.float64]

    def to_dict(self) -> dict:
        """JSON-friendly summary."""
        return {
            "gamma": self.gamma,
            "phi": self.phi,
            "K": self.K,
            "dominant_class_um": float(self.d[self.dominant]),
        }


@shared
def cpm(d: ArrayLike, y: ArrayLike, beta: ArrayLike, K: float = DEFAULT_K) -> CPMResult:
    """Virtual packing densities per class, dominant class and actual packing density.

    Arguments as for :func:`packing_density`; returns a :class:`CPMResult`.

    Parameters
    ----------
    %(cpm_classes)s
    %(cpm_K)s
    """
    d, y, beta = _validate(d, y, beta)
    K = _validate_K(K)
    g = _gamma_i(d, y, beta)
    keep = y > 0
    g_masked = np.where(keep, g, np.inf)
    dom = int(np.argmin(g_masked))
    gamma = float(g[dom])
    c = y[keep] / beta[keep]
    phi = float(solve_phi(c, 1.0 / g[keep], K))
    k_i = np.zeros_like(y)
    k_i[keep] = c / (1.0 / phi - 1.0 / g[keep])
    return CPMResult(
        d=d,
        y=y,
        beta=beta,
        gamma_i=np.where(keep, g, np.nan),
        gamma=gamma,
        dominant=dom,
        phi=phi,
        K=K,
        K_i=k_i,
    )


def calibrate_beta(d: ArrayLike, y: ArrayLike, measured: float, K: float) -> float:
    """Residual packing density of a material from its measured packing density.

    Assumes one beta for all classes of the material and solves
    :math:`\\Phi_{CPM}(\\beta; d, y, K) = C` for beta (docs/cpm.md, "beta from a measured packing
    density"). For a single class this is :math:`\\beta = C(1 + 1/K)`.

    Parameters
    ----------
    d, y : array_like
        The material's classes: diameters (um) and volume fractions (summing to 1).
    measured : float
        Measured packing density C of the material (0 < C < 1).
    K : float
        Compaction index of the test that measured C (e.g. 6.7 for wet packing, 4.1 for
        dry pouring).

    Returns
    -------
    float
        beta in (0, 1).
    """
    from scipy.optimize import brentq

    if not 0 < measured < 1:
        raise CempackError(f"measured packing density must be in (0, 1), got {measured!r}")
    K = _validate_K(K)
    d, y, _ = _validate(d, y, 0.5)

    def f(b: float) -> float:
        return cpm(d, y, b, K).phi - measured

    lo, hi = 1e-6, 1.0 - 1e-9
    if f(hi) < 0:
        raise CempackError(
            f"measured packing density {measured:g} is not reachable with K={K:g} for this "
            "PSD even with beta -> 1"
        )
    if f(lo) > 0:
        raise CempackError(
            f"measured packing density {measured:g} is below what this PSD gives for any beta"
        )
    return float(brentq(f, lo, hi, xtol=1e-13))


class BlendEvaluator:
    r"""Fast CPM for many blends of the same materials (the combination grid).

    A blend of materials with solid volume fractions :math:`f_m` has class fractions
    :math:`y_j = f_{m(j)} v_j`, where :math:`v_j` is the share of class *j* in its material's
    PSD. Then :math:`\sum_j M_{ij} y_j = \sum_m f_m A_{im}` with
    :math:`A_{im} = \sum_{j \in m} M_{ij} v_j`, so each blend costs
    :math:`O(n_{classes} \times n_{materials})` instead of :math:`O(n_{classes}^2)`. The roots
    are found by a compiled, parallel Newton iteration (see ``_cpm_kernels``).

    Parameters
    ----------
    d : array_like
        Class diameters (um).
    v : array_like
        Share of each class within its material (per material these sum to 1).
    beta : array_like
        Residual packing density per class.
    material : array_like of int
        Material index (0..n_materials-1) of each class.
    """

    def __init__(self, d: ArrayLike, v: ArrayLike, beta: ArrayLike, material: ArrayLike):
        d = np.asarray(d, dtype=float)
        v = np.asarray(v, dtype=float)
        beta = np.broadcast_to(np.asarray(beta, dtype=float), d.shape).copy()
        mat = np.asarray(material, dtype=np.int64)
        keep = v > 0
        self.d, self.v, self.beta, self.material = d[keep], v[keep], beta[keep], mat[keep]
        self.n_materials = int(mat.max()) + 1
        m = interaction_matrix(self.d, self.beta)
        a = np.zeros((self.d.size, self.n_materials))
        for k in range(self.n_materials):
            sel = self.material == k
            a[:, k] = m[:, sel] @ self.v[sel]
        self.A = a

    def evaluate(self, fractions: ArrayLike, K: float = DEFAULT_K) -> tuple[NDArray, NDArray]:
        """Virtual (gamma) and actual (phi) packing density for each row of ``fractions``.

        ``fractions`` has shape (n_blends, n_materials); each row sums to 1.

        Parameters
        ----------
        fractions : array_like (M, n_materials)
            Solid volume fractions of each blend (rows sum to 1).
        K : float
            Compaction index.
        """
        f = np.ascontiguousarray(np.atleast_2d(np.asarray(fractions, dtype=float)))
        if f.shape[1] != self.n_materials:
            raise CempackError(f"fractions need {self.n_materials} columns, got {f.shape[1]}")
        if np.any(np.abs(f.sum(axis=1) - 1.0) > 1e-6) or np.any(f < 0):
            raise CempackError("each blend's material fractions must be >= 0 and sum to 1")
        K = _validate_K(K)
        return batch_packing_density(f, self.A, self.material, self.v, self.beta, K)
