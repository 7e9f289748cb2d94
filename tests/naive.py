"""Slow, obvious reference versions of cempack's fast kernels.

Each function here is written literally from its formula or from the paper's description,
with plain Python loops and no cleverness, so that the fast kernels can be compared with it on
small random inputs.
"""

from __future__ import annotations

import itertools
import math

from scipy.optimize import brentq


# ---------------------------------------------------------------------- CPM (cpm.md)
def naive_gamma_i(d, y, beta):
    """gamma_i for every class, classes sorted coarse to fine as in cpm.md (j < i coarser)."""
    n = len(d)
    order = sorted(range(n), key=lambda k: -d[k])
    ds = [d[k] for k in order]
    ys = [y[k] for k in order]
    bs = [beta[k] for k in order]
    g_sorted = []
    for i in range(n):
        s_coarse = 0.0
        for j in range(i):
            b_ij = 1.0 - (1.0 - ds[i] / ds[j]) ** 1.5
            s_coarse += (1.0 - bs[i] + b_ij * bs[i] * (1.0 - 1.0 / bs[j])) * ys[j]
        s_fine = 0.0
        for j in range(i + 1, n):
            a_ij = math.sqrt(1.0 - (1.0 - ds[j] / ds[i]) ** 1.02)
            s_fine += (1.0 - a_ij * bs[i] / bs[j]) * ys[j]
        g_sorted.append(bs[i] / (1.0 - s_coarse - s_fine))
    out = [0.0] * n
    for pos, k in enumerate(order):
        out[k] = g_sorted[pos]
    return out


def naive_gamma(d, y, beta):
    """Virtual packing density: min of gamma_i over the classes present."""
    g = naive_gamma_i(d, y, beta)
    return min(gi for gi, yi in zip(g, y, strict=True) if yi > 0)


def naive_phi(d, y, beta, K):
    """Actual packing density: root of K = sum (y_i/beta_i)/(1/Phi - 1/gamma_i), by brentq."""
    g = naive_gamma_i(d, y, beta)
    terms = [(yi / bi, gi) for yi, bi, gi in zip(y, beta, g, strict=True) if yi > 0]
    gamma = min(gi for _, gi in terms)

    def f(phi):
        return sum(c / (1.0 / phi - 1.0 / gi) for c, gi in terms) - K

    return brentq(f, 1e-12, gamma * (1 - 1e-15), xtol=1e-15, rtol=1e-14, maxiter=500)


# ---------------------------------------------------------------------- simplex grid
def naive_simplex_grid(n, step, lower=None, upper=None):
    """Every tuple of n multiples of step summing to 1, within bounds, by brute force."""
    units = round(1 / step)
    lower = lower or [0.0] * n
    upper = upper or [1.0] * n
    out = []
    for combo in itertools.product(range(units + 1), repeat=n):
        if sum(combo) != units:
            continue
        f = [c / units for c in combo]
        if all(lo - 1e-9 <= v <= hi + 1e-9 for v, lo, hi in zip(f, lower, upper, strict=True)):
            out.append(f)
    return out
