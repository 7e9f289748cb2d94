"""CPM: identities of docs/cpm.md, coefficients, and the fast code against tests/naive.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cempack.errors import CempackError
from cempack.mix import cpm

from .naive import naive_gamma, naive_phi


def random_blend(rng, n):
    d = np.exp(rng.uniform(np.log(0.5), np.log(500), n))
    y = rng.dirichlet(np.ones(n))
    beta = rng.uniform(0.45, 0.72, n)
    return d, y, beta


# -- identity 1: single class, Phi = beta / (1 + 1/K); values from docs/cpm.md
@pytest.mark.parametrize(("K", "expected"), [(4.1, 0.5145), (9.0, 0.5760)])
def test_single_class_closed_form(K, expected):
    phi = cpm.packing_density([42.0], [1.0], [0.64], K=K)
    assert phi == pytest.approx(0.64 / (1 + 1 / K), rel=1e-12)
    assert round(phi, 4) == expected
    assert cpm.virtual_packing_density([42.0], [1.0], [0.64]) == pytest.approx(0.64)


# -- identity 2: splitting a class into classes of the same diameter and beta changes nothing
def test_splitting_a_class_changes_nothing():
    rng = np.random.default_rng(1)
    d, y, beta = random_blend(rng, 6)
    r0 = cpm.cpm(d, y, beta, 9.0)
    k = 2
    d2 = np.append(d, d[k])
    y2 = np.append(y, 0.3 * y[k])
    y2[k] = 0.7 * y[k]
    b2 = np.append(beta, beta[k])
    r1 = cpm.cpm(d2, y2, b2, 9.0)
    assert r1.gamma == pytest.approx(r0.gamma, rel=1e-12)
    assert r1.phi == pytest.approx(r0.phi, rel=1e-12)


# -- identity 3: Furnas limit of two very different sizes (virtual packing)
def test_furnas_limit():
    beta = 0.64
    d = [1.0, 1e-12]
    ys = np.linspace(0.5, 0.95, 4501)
    g = [cpm.virtual_packing_density(d, [y1, 1 - y1], [beta, beta]) for y1 in ys]
    k = int(np.argmax(g))
    # docs/cpm.md: gamma_max = beta1 + (1 - beta1) beta2 = 0.8704
    # at y1 = beta1 / (beta1 + beta2 (1 - beta1))
    assert g[k] == pytest.approx(beta + (1 - beta) * beta, abs=2e-4)
    assert round(g[k], 4) == 0.8704
    assert ys[k] == pytest.approx(0.7353, abs=1e-3)


# -- identity 4: continuity when two diameters merge
def test_continuity_when_diameters_merge():
    y = [0.4, 0.6]
    beta = [0.6, 0.7]
    g_eq = cpm.cpm([10.0, 10.0], y, beta).gamma_i
    for eps in (1e-6, 1e-9):
        g_near = cpm.cpm([10.0, 10.0 * (1 - eps)], y, beta).gamma_i
        np.testing.assert_allclose(g_near, g_eq, rtol=1e-3)


def test_coefficients_at_several_ratios():
    # independent closed forms from docs/cpm.md, evaluated with math here
    for r in (0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.999):
        a = cpm.loosening_coefficient(1.0, r)
        b = cpm.wall_effect_coefficient(r, 1.0)
        assert a == pytest.approx(math.sqrt(1 - (1 - r) ** 1.02), rel=1e-14)
        assert b == pytest.approx(1 - (1 - r) ** 1.5, rel=1e-14)
    # limits: 0 for very different sizes, 1 for equal sizes
    assert cpm.loosening_coefficient(1.0, 1.0) == 1.0
    assert cpm.wall_effect_coefficient(1.0, 1.0) == 1.0
    assert cpm.wall_effect_coefficient(1e-12, 1.0) == pytest.approx(0, abs=1e-10)
    # the paper's printed b_ij = 1 - r^1.5 agrees with the correct form only at r = 0.5
    assert cpm.wall_effect_coefficient(0.5, 1.0) == pytest.approx(1 - 0.5**1.5)
    assert cpm.wall_effect_coefficient(0.25, 1.0) != pytest.approx(1 - 0.25**1.5, rel=1e-3)


def test_against_naive_on_random_mixes():
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(1, 9))
        d, y, beta = random_blend(rng, n)
        K = float(rng.uniform(3, 12))
        r = cpm.cpm(d, y, beta, K)
        assert r.gamma == pytest.approx(naive_gamma(d, y, beta), rel=1e-12)
        assert r.phi == pytest.approx(naive_phi(d, y, beta, K), rel=1e-10)
        assert sum(r.K_i) == pytest.approx(K, rel=1e-9)


def test_classes_with_zero_fraction_are_skipped():
    rng = np.random.default_rng(3)
    d, y, beta = random_blend(rng, 5)
    y0 = np.append(y, 0.0)
    r = cpm.cpm(np.append(d, 0.01), y0, np.append(beta, 0.3), 9.0)
    assert r.phi == pytest.approx(cpm.packing_density(d, y, beta, 9.0), rel=1e-13)
    assert np.isnan(r.gamma_i[-1])


def test_order_does_not_matter():
    rng = np.random.default_rng(11)
    d, y, beta = random_blend(rng, 7)
    p = rng.permutation(7)
    assert cpm.packing_density(d[p], y[p], beta[p]) == pytest.approx(
        cpm.packing_density(d, y, beta), rel=1e-13
    )


def test_phi_increases_with_K_towards_gamma():
    rng = np.random.default_rng(5)
    d, y, beta = random_blend(rng, 5)
    phis = [cpm.packing_density(d, y, beta, K) for K in (2, 4.1, 9, 50, 1e9)]
    assert all(a < b for a, b in zip(phis, phis[1:], strict=False))
    assert phis[-1] == pytest.approx(cpm.virtual_packing_density(d, y, beta), rel=1e-6)


def test_compaction_index_inverts_packing_density():
    rng = np.random.default_rng(9)
    d, y, beta = random_blend(rng, 4)
    phi = cpm.packing_density(d, y, beta, 6.7)
    assert cpm.compaction_index(d, y, beta, phi) == pytest.approx(6.7, rel=1e-10)


def test_blend_evaluator_matches_naive():
    rng = np.random.default_rng(2)
    n_mat = 4
    d_all, v_all, b_all, m_all = [], [], [], []
    for m in range(n_mat):
        k = int(rng.integers(2, 6))
        d_all += list(np.exp(rng.uniform(0, 6, k)))
        v_all += list(rng.dirichlet(np.ones(k)))
        b_all += [rng.uniform(0.5, 0.7)] * k
        m_all += [m] * k
    ev = cpm.BlendEvaluator(d_all, v_all, b_all, m_all)
    f = rng.dirichlet(np.ones(n_mat), size=30)
    f[0] = [0.5, 0.5, 0.0, 0.0]  # a material absent from the blend
    gamma, phi = ev.evaluate(f, 9.0)
    for r in range(f.shape[0]):
        y = [f[r, m] * v for m, v in zip(m_all, v_all, strict=True)]
        keep = [i for i, yi in enumerate(y) if yi > 0]
        dd = [d_all[i] for i in keep]
        yy = [y[i] for i in keep]
        bb = [b_all[i] for i in keep]
        assert gamma[r] == pytest.approx(naive_gamma(dd, yy, bb), rel=1e-11)
        assert phi[r] == pytest.approx(naive_phi(dd, yy, bb, 9.0), rel=1e-10)


def test_calibrate_beta_single_class_closed_form():
    # docs/cpm.md: for one monosized class beta = C (1 + 1/K)
    assert cpm.calibrate_beta([10.0], [1.0], 0.55, 6.7) == pytest.approx(0.55 * (1 + 1 / 6.7))


def test_calibrate_beta_round_trip():
    rng = np.random.default_rng(4)
    d = np.geomspace(1, 100, 8)
    y = rng.dirichlet(np.ones(8))
    beta = cpm.calibrate_beta(d, y, 0.6, 4.1)
    assert cpm.packing_density(d, y, beta, 4.1) == pytest.approx(0.6, abs=1e-10)


@pytest.mark.parametrize(
    ("d", "y", "beta", "match"),
    [
        ([1.0, 2.0], [0.5, 0.4], [0.6, 0.6], "sum to"),
        ([1.0, 2.0], [0.5, 0.5], [0.6, 1.0], "beta"),
        ([1.0, float("nan")], [0.5, 0.5], [0.6, 0.6], "non-finite"),
        ([1.0, -2.0], [0.5, 0.5], [0.6, 0.6], "diameters"),
        ([1.0, 2.0], [1.2, -0.2], [0.6, 0.6], ">= 0"),
    ],
)
def test_bad_input_is_a_clear_error(d, y, beta, match):
    with pytest.raises(CempackError, match=match):
        cpm.packing_density(d, y, beta)


def test_bad_K():
    with pytest.raises(CempackError, match="K must be > 0"):
        cpm.packing_density([1.0], [1.0], [0.6], K=0)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.1, 1000), st.floats(0.01, 1), st.floats(0.3, 0.8)),
        min_size=1,
        max_size=8,
    ),
    st.floats(1, 20),
)
def test_phi_below_gamma_below_one(classes, K):
    d = np.array([c[0] for c in classes])
    w = np.array([c[1] for c in classes])
    beta = np.array([c[2] for c in classes])
    r = cpm.cpm(d, w / w.sum(), beta, K)
    assert 0 < r.phi < r.gamma < 1
    assert r.gamma >= min(beta) - 1e-12  # a blend packs at least as densely as its loosest class
