"""k-NN PC spacing against brute force and the Poisson closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cempack.errors import CempackError
from cempack.simulation.spacing import knn_cross_spacing, knn_spacing, poisson_mean_knn_distance

from .naive import naive_knn_distances, naive_knn_stats


@pytest.mark.parametrize("periodic", [False, True])
def test_against_brute_force(periodic):
    rng = np.random.default_rng(1)
    L = 50.0
    x = rng.random((150, 3)) * L
    k = 12
    res = knn_spacing(x, k, box_edge=L, periodic=periodic, chunk=37)
    ref = np.array(naive_knn_distances(x.tolist(), k, L if periodic else None))
    np.testing.assert_allclose(res.per_particle_mean, ref.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(res.kth_distance, ref[:, -1], rtol=1e-12)
    np.testing.assert_allclose(res.per_particle_std, ref.std(axis=1), rtol=1e-9, atol=1e-12)
    assert res.mean == pytest.approx(ref.mean(), rel=1e-12)  # all values pooled
    assert res.std == pytest.approx(ref.std(), rel=1e-9)
    assert res.spread == pytest.approx(ref.mean(axis=1).std(), rel=1e-9)
    assert res.histogram.sum() == ref.size
    width = res.bin_edges[1] - res.bin_edges[0]
    assert res.percentiles["p50"] == pytest.approx(np.median(ref), abs=2 * width)
    if not periodic:
        wall = np.minimum(x.min(axis=1), (L - x).min(axis=1))
        keep = wall >= ref[:, -1]
        assert res.n_guarded == keep.sum() > 0
        assert res.guarded["mean_um"] == pytest.approx(ref[keep].mean(), rel=1e-12)


@pytest.mark.parametrize("bins", [1, 7, 80, 10**6])
def test_the_coarse_histogram_counts_the_brute_force_distances(bins):
    """What the web app draws: the fine histogram merged; np.histogram of the brute-force
    distances in the same bins gives the same counts."""
    rng = np.random.default_rng(4)
    x = rng.random((120, 3)) * 30.0
    res = knn_spacing(x, 8, box_edge=30.0)
    h = res.coarse_histogram(bins)
    edges = np.array(h["bin_edges_um"])
    ref = np.array(naive_knn_distances(x.tolist(), 8))
    assert len(h["counts"]) <= max(bins, 1) and sum(h["counts"]) == ref.size
    assert np.isin(edges, res.bin_edges).all()
    assert edges[0] <= ref.min() and ref.max() <= edges[-1]
    np.testing.assert_array_equal(h["counts"], np.histogram(ref, bins=edges)[0])
    with pytest.raises(ValueError, match="bins"):
        res.coarse_histogram(0)


def _run_kernel(knn_stats, xs, rs, start, c, nc, k, h0, surface, L, guard, edges):
    """knn_stats over every point, in three ranges (as the threads share them out)."""
    n, nb = len(xs), len(edges) - 1
    mean, var, kth, keep = np.empty(n), np.empty(n), np.empty(n), np.zeros(n, dtype=bool)
    hist, hist_g = np.zeros(nb, dtype=np.int64), np.zeros(nb, dtype=np.int64)
    from cempack.simulation.spacing._knn_kernels import KnnCells, KnnOut, KnnQuery

    cells = KnnCells(xs, rs, start, 0.0, c, nc)
    query = KnnQuery(k, h0, surface, L, guard, edges)
    out = KnnOut(mean, var, kth, keep, hist, hist_g)
    for q0, q1 in ((0, n // 3), (n // 3, n // 2), (n // 2, n)):
        knn_stats(cells, query, q0, q1, out)
    return mean, var, kth, keep, hist, hist_g


def _same_as_naive(x, r, k, L, cells, h0, surface, edges):
    """knn_stats on ``cells`` cells per axis against its naive twin: every output."""
    from cempack.simulation.spacing._knn_kernels import build_cells, knn_stats

    c = L / cells
    order, start = build_cells(x, 0.0, c, cells)
    xs, rs = x[order], r[order]
    got = _run_kernel(knn_stats, xs, rs, start, c, cells, k, h0, surface, L, True, edges)
    ref = naive_knn_stats(xs.tolist(), rs.tolist(), k, L, surface, edges.tolist())
    for a, b in zip(got[:3], ref[:3], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    for a, b in zip(got[3:], ref[3:], strict=True):
        np.testing.assert_array_equal(a, b)
    return got


@pytest.mark.parametrize(
    ("n", "k", "cells", "h0", "clustered", "surface"),
    [
        (60, 5, 4, 1, False, False),
        (90, 12, 6, 1, True, True),
        (40, 39, 3, 1, False, True),
        (120, 7, 1, 1, False, False),
        (150, 20, 9, 2, True, False),
    ],
)
def test_the_cell_kernel_is_its_naive_twin(n, k, cells, h0, clustered, surface):
    """knn_stats against brute force: cubes that grow, a grid of one cell, a cluster of
    points in one corner (far from the walls and the other points), surface gaps."""
    rng = np.random.default_rng(n + k)
    L = 20.0
    x = rng.random((n, 3)) * L
    if clustered:
        x[: n // 2] = 0.5 + rng.random((n // 2, 3))
    r = 0.05 + 0.2 * rng.random(n)
    edges = np.linspace(-1.0 if surface else 0.0, L * math.sqrt(3.0), 41)
    got = _same_as_naive(x, r, k, L, cells, h0, surface, edges)
    assert got[4].sum() == n * k


@settings(max_examples=25, deadline=None)
@given(
    side=st.integers(3, 7),
    k=st.integers(1, 60),
    cells=st.integers(1, 6),
    h0=st.integers(1, 3),
    drop=st.integers(0, 2**20),
)
def test_the_cell_kernel_is_its_naive_twin_on_a_lattice(side, k, cells, h0, drop):
    """Points on a cubic lattice (the paper's 1 um centres), where many distances are
    equal: the selection must still return the k smallest values, whatever ties it breaks
    (centre distances only: with ties the k nearest are a set of equal values, not one set
    of points)."""
    g = np.arange(side) + 0.5
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    x = np.delete(x, drop % x.shape[0], axis=0)  # one point fewer: not every point alike
    k = min(k, x.shape[0] - 1)
    L = float(side)
    edges = np.linspace(0.0, L * math.sqrt(3.0), 31)
    _same_as_naive(x, np.zeros(x.shape[0]), k, L, cells, h0, False, edges)


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(30, 160),
    k=st.integers(1, 40),
    cells=st.integers(2, 8),
    dense=st.floats(0.02, 0.5),
    seed=st.integers(0, 2**20),
)
def test_the_cell_kernel_is_its_naive_twin_where_the_density_jumps(n, k, cells, dense, seed):
    """Half the points crowded into a thin slab across the box, the rest spread out: a block
    of cells gathered for the k-th distances of the block before (in the slab) holds too few
    for the first points beyond it, which must then be searched again, wider and by their
    own cube of cells (docs/spacing.md, "How the neighbours are found")."""
    rng = np.random.default_rng(seed)
    L = 20.0
    x = rng.random((n, 3)) * L
    x[: n // 2, 2] = L * (0.4 + dense * 0.2 * rng.random(n // 2))
    k = min(k, n - 1)
    r = 0.05 + 0.2 * rng.random(n)
    edges = np.linspace(0.0, L * math.sqrt(3.0), 31)
    _same_as_naive(x, r, k, L, cells, 1, False, edges)


@settings(max_examples=60, deadline=None)
@given(
    values=st.lists(st.integers(0, 12), min_size=1, max_size=80),
    k=st.integers(1, 80),
    piv=st.floats(-1.0, 14.0),
)
def test_the_selection_from_a_guessed_pivot_gives_the_k_smallest(values, k, piv):
    """``_select_near``, whatever the guess of the k-th value (below all, above all, equal
    to some, between): its first k are the k smallest (ties included) and carry their own
    indices."""
    from cempack.simulation.spacing._knn_kernels import _select_near

    buf = np.array(values, dtype=float)
    k = min(k, buf.size)
    ib = np.arange(buf.size, dtype=np.int64)
    orig = buf.copy()
    _select_near(buf, ib, buf.size, k, piv)
    np.testing.assert_array_equal(np.sort(buf[:k]), np.sort(orig)[:k])
    np.testing.assert_array_equal(orig[ib], buf)
    np.testing.assert_array_equal(np.sort(ib), np.arange(orig.size))


def test_surface_gaps():
    rng = np.random.default_rng(2)
    x = rng.random((80, 3)) * 40
    r = rng.uniform(0.1, 0.5, 80)
    res = knn_spacing(x, 5, box_edge=40.0, radii=r, surface=True)
    d = np.sqrt(((x[:, None] - x[None]) ** 2).sum(-1))
    np.fill_diagonal(d, np.inf)
    idx = np.argsort(d, axis=1)[:, :5]
    gaps = np.take_along_axis(d, idx, 1) - r[:, None] - r[idx]
    np.testing.assert_allclose(res.per_particle_mean, gaps.mean(axis=1), rtol=1e-10)


def test_poisson_closed_form():
    # docs/spacing.md (closed form): for k = 100 the mean of the first 100 neighbour
    # distances is 2.1643 n^(-1/3)
    assert poisson_mean_knn_distance(1.0, 100) == pytest.approx(2.1643, abs=5e-5)
    assert poisson_mean_knn_distance(8.0, 100) == pytest.approx(2.1643 / 2, abs=5e-5)
    # k = 1: the nearest-neighbour distance of Poisson points, Gamma(4/3) (3/(4 pi n))^(1/3)
    assert poisson_mean_knn_distance(1.0, 1) == pytest.approx(
        math.gamma(4 / 3) * (3 / (4 * math.pi)) ** (1 / 3)
    )


def test_poisson_points_match_closed_form_within_statistical_error():
    rng = np.random.default_rng(3)
    L, n, k = 100.0, 20000, 100
    means = []
    for _ in range(4):
        res = knn_spacing(rng.random((n, 3)) * L, k, box_edge=L, periodic=True)
        means.append(res.mean)
    base = poisson_mean_knn_distance(n / L**3, k)
    se = np.std(means, ddof=1) / 2
    assert abs(np.mean(means) - base) < 4 * se + 1e-3 * base
    assert res.baseline == pytest.approx(base)


def test_walls_bias_and_guard_zone():
    # walls make the plain mean too large; the guard-zone estimator removes that bias
    rng = np.random.default_rng(4)
    L, n, k = 100.0, 20000, 100
    res = knn_spacing(rng.random((n, 3)) * L, k, box_edge=L, periodic=False)
    base = poisson_mean_knn_distance(n / L**3, k)
    assert res.mean > 1.02 * base
    assert res.guarded["mean_um"] == pytest.approx(base, rel=0.01)
    assert 0 < res.n_guarded < n


def test_per_class_and_cross():
    rng = np.random.default_rng(5)
    x = rng.random((600, 3)) * 30
    cls = rng.integers(0, 3, 600)
    res = knn_spacing(x, 10, box_edge=30.0, periodic=True, classes=cls)
    assert sum(c["n_particles"] for c in res.per_class) == 600
    w = np.array([c["n_particles"] for c in res.per_class])
    assert np.average([c["mean_um"] for c in res.per_class], weights=w) == pytest.approx(res.mean)
    y = rng.random((900, 3)) * 30
    cross = knn_cross_spacing(x, y, 10, box_edge=30.0, periodic=True)
    d = x[:, None] - y[None]
    d -= 30.0 * np.round(d / 30.0)
    ref = np.sort(np.sqrt((d**2).sum(-1)), axis=1)[:, :10]
    assert cross["mean_um"] == pytest.approx(ref.mean(), rel=1e-10)


def test_errors():
    with pytest.raises(CempackError, match="at least 101"):
        knn_spacing(np.zeros((50, 3)), 100)
    with pytest.raises(CempackError, match="box_edge"):
        knn_spacing(np.random.default_rng(0).random((20, 3)), 3, periodic=True)
    # without a box the points' bounding box sets the density: none if they span no volume
    flat = np.random.default_rng(1).random((30, 3))
    flat[:, 2] = 0.5
    for x in (np.ones((30, 3)), flat):
        with pytest.raises(CempackError, match="span no volume"):
            knn_spacing(x, 3)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ("nan", "not finite"),
        ("outside", "outside the box"),
        ("negative_r", "radii must be positive"),
        ("few_r", "radii for"),
    ],
)
def test_spacing_refuses_impossible_particles(change, match):
    rng = np.random.default_rng(0)
    x = rng.random((50, 3)) * 10.0
    r = np.full(50, 0.1)
    if change == "nan":
        x[3, 1] = np.nan
    elif change == "outside":
        x[3, 1] = 11.0
    elif change == "negative_r":
        r[4] = -0.1
    elif change == "few_r":
        r = r[:10]
    with pytest.raises(CempackError, match=match):
        knn_spacing(x, k=5, box_edge=10.0, radii=r)


def test_the_cell_kernel_grows_its_buffer_past_one_crowded_cell():
    """4,500 points in one cell (more than the first buffer of 4,096 candidates), checked
    against scipy's k-d tree."""
    from scipy.spatial import cKDTree

    from cempack.simulation.spacing._knn_kernels import build_cells, knn_stats

    rng = np.random.default_rng(9)
    x = rng.random((4500, 3)) * 10.0
    order, start = build_cells(x, 0.0, 10.0, 1)
    xs = x[order]
    edges = np.linspace(0.0, 10.0 * math.sqrt(3.0), 101)
    mean, var, kth, *_ = _run_kernel(
        knn_stats, xs, np.ones(4500), start, 10.0, 1, 8, 1, False, 10.0, False, edges
    )
    d, _ = cKDTree(xs).query(xs, k=9)
    np.testing.assert_allclose(mean, d[:, 1:].mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(kth, d[:, -1], rtol=1e-12)


@pytest.mark.parametrize("surface", [False, True])
def test_cells_and_tree_give_the_same_statistics(surface):
    """The two methods of knn_spacing on the same particles in a box with walls."""
    rng = np.random.default_rng(11)
    x = rng.random((3000, 3)) * 100.0
    r = 0.2 + rng.random(3000)
    a = knn_spacing(x, 30, box_edge=100.0, radii=r, surface=surface, method="cells")
    b = knn_spacing(x, 30, box_edge=100.0, radii=r, surface=surface, method="tree", chunk=700)
    np.testing.assert_allclose(a.per_particle_mean, b.per_particle_mean, rtol=1e-12)
    np.testing.assert_allclose(a.per_particle_std, b.per_particle_std, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.kth_distance, b.kth_distance, rtol=1e-12)
    assert a.n_guarded == b.n_guarded
    np.testing.assert_array_equal(a.histogram, b.histogram)
    assert a.guarded["mean_um"] == pytest.approx(b.guarded["mean_um"], rel=1e-12)
    with pytest.raises(CempackError, match="method"):
        knn_spacing(x, 3, box_edge=100.0, method="kd")
    with pytest.raises(CempackError, match="periodic"):
        knn_spacing(x, 3, box_edge=100.0, periodic=True, method="cells")
