"""Compiled kernels of the CPM (numba). They know nothing of materials or files.

The root of the compaction index is found in :math:`u = 1/\\Phi`: with :math:`c_i = y_i/\\beta_i`
and :math:`g_i = 1/\\gamma_i`, :math:`h(u) = \\sum_i c_i/(u - g_i) - K` is convex and strictly
decreasing on :math:`u > \\max g_i`. Newton's method started left of the root (at
:math:`u_0 = g_{max} + c_{k}/K`, where :math:`h(u_0) \\ge 0`) then increases monotonically to
the root without overshooting, so it needs no bracketing safeguard.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, error_model="numpy")
def solve_phi(c, g, K):
    """Actual packing density from c_i = y_i/beta_i, g_i = 1/gamma_i and K (classes y > 0)."""
    gmax = -1.0
    kmax = 0
    for i in range(g.size):
        if g[i] > gmax:
            gmax = g[i]
            kmax = i
    u = gmax + c[kmax] / K
    if u <= gmax:  # the root is within one ulp of the pole: Phi = gamma to machine precision
        u = gmax * (1.0 + 4e-16) + 1e-300
    for _ in range(200):
        h = -K
        dh = 0.0
        for i in range(g.size):
            inv = 1.0 / (u - g[i])
            h += c[i] * inv
            dh -= c[i] * inv * inv
        step = -h / dh
        if step <= 0.0:
            break
        u += step
        if step <= 1e-15 * u:
            break
    return 1.0 / u


@nb.njit(cache=True, parallel=True, error_model="numpy")
def batch_packing_density(f, A, material, v, beta, K):
    """gamma and phi of each blend (row of f) given A[i, m] = sum_{j in m} M_ij v_j."""
    nb_rows = f.shape[0]
    n = v.size
    nm = f.shape[1]
    gamma = np.empty(nb_rows)
    phi = np.empty(nb_rows)
    for r in nb.prange(nb_rows):
        c = np.empty(n)
        g = np.empty(n)
        cnt = 0
        gmin = np.inf
        for i in range(n):
            fi = f[r, material[i]]
            if fi <= 0.0:
                continue
            s = 0.0
            for m in range(nm):
                s += f[r, m] * A[i, m]
            den = 1.0 - s
            # den >= y_i > 0 in exact arithmetic; den <= 0 only by rounding for a vanishing
            # class, whose gamma_i is then unbounded (it constrains nothing)
            gi = beta[i] / den if den > 0.0 else np.inf
            if gi < gmin:
                gmin = gi
            c[cnt] = fi * v[i] / beta[i]
            g[cnt] = 1.0 / gi  # 0 for an unbounded gamma_i
            cnt += 1
        gamma[r] = gmin
        phi[r] = solve_phi(c[:cnt], g[:cnt], K)
    return gamma, phi
