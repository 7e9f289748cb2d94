"""Small helpers the study's sections share: the mean and spread over seeds, and a number
in a table cell ("-" where there is none)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def mean_sd(values: list[float | None]) -> dict[str, float]:
    """Mean and sample standard deviation of the finite values, and how many were finite.

    Parameters
    ----------
    values : list of float or None
        One value per seed; None and non-finite values are left out.

    Returns
    -------
    dict
        ``mean`` (nan if none is finite), ``sd`` (nan below two), ``n_finite``.
    """
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    return {
        "mean": float(v.mean()) if v.size else math.nan,
        "sd": float(v.std(ddof=1)) if v.size > 1 else math.nan,
        "n_finite": int(v.size),
    }


def cell(v: Any, fmt: str) -> str:
    """``v`` formatted with ``fmt`` for a table cell, or "-" where it is None or not finite."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, fmt)
