"""Pair correlation of centres and clusters at a surface gap (issue 28, item 1): the fast
versions against their naive twins, Poisson points against g = 1, and hard spheres against
g = 0 below contact (cempack.simulation.spacing.pairs)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cempack.errors import CempackError
from cempack.simulation.spacing.pairs import near_contacts, pair_correlation, pc_clusters
from tests.naive import naive_clusters, naive_near_contacts, naive_pair_correlation


@settings(max_examples=30, deadline=None)
@given(n=st.integers(2, 60), seed=st.integers(0, 2**31), periodic=st.booleans())
def test_the_pair_correlation_matches_its_naive_twin(n, seed, periodic):
    rng = np.random.default_rng(seed)
    L = 10.0
    x = rng.random((n, 3)) * L
    edges = np.array([0.0, 0.7, 1.5, 2.4])
    got = pair_correlation(x, edges, box_edge=L, periodic=periodic)
    want = naive_pair_correlation(x.tolist(), edges.tolist(), L, periodic)
    assert np.allclose(got, want, equal_nan=True, rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(1, 40),
    seed=st.integers(0, 2**31),
    gap=st.floats(0.0, 2.0),
    periodic=st.booleans(),
)
def test_the_clusters_match_their_naive_twin(n, seed, gap, periodic):
    rng = np.random.default_rng(seed)
    L = 10.0
    x = rng.random((n, 3)) * L
    r = rng.random(n) * 0.8
    res = pc_clusters(x, r, gap, box_edge=L, periodic=periodic)
    sizes, spans = naive_clusters(x.tolist(), r.tolist(), gap, L, periodic)
    assert res.sizes.tolist() == sizes
    assert res.spans == spans
    assert res.largest_share == pytest.approx(sizes[0] / n)


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(1, 40),
    seed=st.integers(0, 2**31),
    gap=st.floats(0.01, 2.0),
    periodic=st.booleans(),
)
def test_the_near_contacts_match_their_naive_twin(n, seed, gap, periodic):
    rng = np.random.default_rng(seed)
    L = 10.0
    x = rng.random((n, 3)) * L
    r = rng.random(n) * 0.8
    got = near_contacts(x, r, gap, box_edge=L, periodic=periodic)
    want = naive_near_contacts(x.tolist(), r.tolist(), gap, L if periodic else None)
    assert got.tolist() == want


def test_poisson_points_have_a_flat_pair_correlation():
    rng = np.random.default_rng(1)
    L = 40.0
    x = rng.random((rng.poisson(20_000), 3)) * L
    edges = np.linspace(0.5, 4.0, 8)
    g = pair_correlation(x, edges, box_edge=L)
    # pairs per shell are Poisson counts: about 2.5e4 or more, so 1 +- 4 / sqrt(count)
    assert np.all(np.abs(g - 1) < 0.04), g
    gp = pair_correlation(x, edges, box_edge=L, periodic=True)
    assert np.all(np.abs(gp - 1) < 0.04), gp


def test_hard_spheres_have_no_pairs_below_contact_and_a_peak_at_it():
    from cempack.simulation.packing import pack_spheres

    radii = np.full(2200, 1.0)  # a solid fraction of 0.34, below RSA saturation (0.38)
    p = pack_spheres(radii, 30.0, boundary="periodic", seed=3, algorithm="rsa")
    edges = np.array([0.0, 1.0, 1.99, 2.0, 2.2, 3.0, 4.5, 6.0])
    g = pair_correlation(p.positions, edges, box_edge=30.0, periodic=True)
    assert g[0] == 0 and g[1] == 0  # no centres closer than 2 r
    assert g[3] > 1.2 > g[5]  # the first shell beyond contact is crowded


def test_clusters_grow_into_one_that_spans_the_box():
    rng = np.random.default_rng(2)
    L = 20.0
    x = rng.random((400, 3)) * L
    r = np.full(400, 0.5)
    small = pc_clusters(x, r, 0.0, box_edge=L)
    big = pc_clusters(x, r, 3.0, box_edge=L)
    assert small.largest_share < 0.2 and not small.spans
    assert big.largest_share > 0.9 and big.spans
    assert big.to_dict()["n_clusters"] == big.sizes.size


def test_bad_input_is_one_sentence():
    with pytest.raises(CempackError, match="shell edges must increase"):
        pair_correlation(np.zeros((2, 3)), [1.0, 0.5], box_edge=5.0)
    with pytest.raises(CempackError, match="need a box of at least twice"):
        pair_correlation(np.zeros((2, 3)), [0.0, 3.0], box_edge=5.0, periodic=True)
    with pytest.raises(CempackError, match="linking gap must be >= 0"):
        pc_clusters(np.zeros((2, 3)), [1.0, 1.0], -1.0, box_edge=5.0)
