"""Combination grid and optimisation against brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cempack.errors import CempackError
from cempack.mix.materials import Mix
from cempack.mix.optimize import (
    blend_for_target,
    combination_grid,
    maximize_packing,
    simplex_grid,
)

from .naive import naive_phi, naive_simplex_grid


@pytest.mark.parametrize(
    ("n", "step", "lower", "upper"),
    [(3, 0.1, None, None), (4, 0.2, None, None), (3, 0.05, [0.1, 0, 0.2], [0.5, 1, 0.6])],
)
def test_simplex_grid_matches_brute_force(n, step, lower, upper):
    fast = simplex_grid(n, step, lower, upper)
    slow = naive_simplex_grid(n, step, lower, upper)
    assert sorted(map(tuple, np.round(fast, 12))) == sorted(map(tuple, np.round(slow, 12)))


def test_simplex_grid_count_and_fixed():
    g = simplex_grid(5, 0.02)
    assert g.shape == (math.comb(54, 4), 5)  # stars and bars: C(50 + 4, 4)
    np.testing.assert_allclose(g.sum(axis=1), 1)
    g = simplex_grid(4, 0.02, fixed={0: 0.28})
    assert np.all(g[:, 0] == 0.28) and g.shape[0] == math.comb(36 + 2, 2)
    with pytest.raises(CempackError, match="not a multiple"):
        simplex_grid(3, 0.02, fixed={0: 0.25})
    with pytest.raises(CempackError, match="whole parts"):
        simplex_grid(3, 0.03)
    with pytest.raises(CempackError, match="admit no blend"):
        simplex_grid(2, 0.1, lower=[0.6, 0.6])


def test_combination_grid_against_naive(paper_materials):
    mats = paper_materials[:3]
    res = combination_grid(mats, 0.1, 9.0)
    assert np.all(np.diff(res.phi) <= 0)  # sorted, densest first
    rng = np.random.default_rng(0)
    for r in rng.choice(res.phi.size, 6, replace=False):
        f = res.fractions[r]
        c = Mix(mats, f).classes()
        keep = c.y > 0
        expect = naive_phi(
            c.diameter[keep].tolist(), c.y[keep].tolist(), c.beta[keep].tolist(), 9.0
        )
        assert res.phi[r] == pytest.approx(expect, rel=1e-10)


def test_maximize_packing_beats_grid_and_keeps_fixed(paper_materials):
    mats = paper_materials[:4]
    grid = combination_grid(mats, 0.04, 9.0, fixed={0: 0.28})
    best = maximize_packing(mats, 9.0, fixed={0: 0.28})
    assert best.fractions[0] == pytest.approx(0.28)
    assert best.fractions.sum() == pytest.approx(1)
    assert best.phi >= grid.phi[0] - 1e-12
    assert best.phi == pytest.approx(Mix(mats, best.fractions).packing_density(9.0), rel=1e-10)


def test_blend_for_target_hits_target(paper_materials):
    mats = paper_materials
    ref = maximize_packing(mats, 9.0, fixed={0: 0.28})
    target = ref.phi - 0.01
    res = blend_for_target(mats, target, 9.0, fixed={0: 0.20})
    assert res.success
    assert res.phi == pytest.approx(target, abs=1e-6)
    assert res.fractions[0] == pytest.approx(0.20)
    with pytest.raises(CempackError, match="not reachable"):
        blend_for_target(mats, 0.99, 9.0, fixed={0: 0.20})
