"""Random sequential placement: invariants, the paper's algorithm as twin, RSA physics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cempack.errors import CempackError, JammingError
from cempack.simulation.packing import _free_region_kernels as FR
from cempack.simulation.packing import _voxel_kernels as VK
from cempack.simulation.packing import pack_spheres, verify_packing
from cempack.simulation.packing.verify import free_voronoi_vertices

from .naive import (
    naive_cell_has_room,
    naive_free_lattice_points,
    naive_nearest_neighbour_distances,
    naive_overlapping_pairs,
    naive_pack,
    naive_voxel_bounds,
)


def mixed_radii(rng, n):
    return np.concatenate([rng.uniform(3, 6, n // 10), rng.uniform(0.8, 2.0, n - n // 10)])


@pytest.mark.parametrize("boundary", ["walls", "periodic"])
@pytest.mark.parametrize("resolution", [None, 0.5])
@pytest.mark.parametrize("tracking", [True, False])
def test_invariants(boundary, resolution, tracking):
    rng = np.random.default_rng(0)
    radii = mixed_radii(rng, 400)
    L = 40.0
    p = pack_spheres(radii, L, boundary=boundary, seed=3, resolution=resolution, tracking=tracking)
    # exactly the requested spheres, each once, largest first
    assert p.n == radii.size and not p.jammed
    assert sorted(p.index.tolist()) == list(range(radii.size))
    np.testing.assert_array_equal(p.radii, radii[p.index])
    assert np.all(np.diff(p.radii) <= 0)
    # no overlaps, inside the container: checked by brute force (independent code)
    assert (
        naive_overlapping_pairs(
            p.positions.tolist(), p.radii.tolist(), L if boundary == "periodic" else None
        )
        == []
    )
    chk = verify_packing(p.positions, p.radii, L, boundary)
    assert chk.ok
    if boundary == "walls":
        assert np.all(p.positions >= p.radii[:, None]) and np.all(
            p.positions <= L - p.radii[:, None]
        )
    else:
        assert np.all((p.positions >= 0) & (p.positions < L))
    if resolution is not None:
        np.testing.assert_allclose(
            p.positions / resolution, np.round(p.positions / resolution), atol=1e-9
        )
    assert p.packing_fraction == pytest.approx(np.sum(4 / 3 * np.pi * radii**3) / L**3)


def test_same_seed_same_packing_other_seed_other_packing():
    radii = mixed_radii(np.random.default_rng(1), 300)
    a = pack_spheres(radii, 45.0, seed=5)
    b = pack_spheres(radii, 45.0, seed=5)
    c = pack_spheres(radii, 45.0, seed=6)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.allclose(a.positions, c.positions)


def _stats(points, radii, L, periodic):
    nn = naive_nearest_neighbour_distances(points, L if periodic else None)
    wall = [min(min(c), min(L - v for v in c)) for c in points]
    return np.mean(nn), np.mean(wall)


@pytest.mark.parametrize("boundary", ["walls", "periodic"])
def test_distribution_matches_the_papers_algorithm(boundary):
    # same radii, several seeds: the kernel and the literal paper algorithm must give the
    # same distribution of structures (mean nearest-neighbour distance, distance to walls)
    rng = np.random.default_rng(2)
    radii = np.concatenate([np.full(8, 2.5), np.full(60, 1.2), rng.uniform(0.5, 0.9, 80)])
    L = 20.0
    periodic = boundary == "periodic"
    fast, slow = [], []
    for s in range(12):
        p = pack_spheres(radii, L, boundary=boundary, seed=100 + s)
        fast.append(_stats(p.positions.tolist(), p.radii, L, periodic))
        q = naive_pack(radii.tolist(), L, seed=200 + s, boundary=boundary)
        assert len(q) == radii.size
        slow.append(_stats([c[:3] for c in q], [c[3] for c in q], L, periodic))
    fast, slow = np.array(fast), np.array(slow)
    for k in range(2):
        se = np.sqrt(fast[:, k].var(ddof=1) / 12 + slow[:, k].var(ddof=1) / 12)
        assert abs(fast[:, k].mean() - slow[:, k].mean()) < 4 * se + 1e-3


def test_lattice_free_region_sampling_matches_the_papers_algorithm(monkeypatch):
    # with free-region sampling from the first failed blind draw, nearly every sphere is
    # drawn from the listed free lattice points: the structures must still be those of the
    # paper's loop on the same lattice (mean nearest-neighbour distance, distance to walls)
    from cempack.simulation.packing import rsa

    monkeypatch.setattr(rsa, "SWITCH_FAILS", 1)
    monkeypatch.setattr(rsa, "LIST_COST_DRAWS", 0.0)  # switch whatever the listing costs
    rng = np.random.default_rng(2)
    radii = np.concatenate([np.full(8, 2.5), np.full(60, 1.2), rng.uniform(0.5, 0.9, 80)])
    L, h = 20.0, 0.5
    fast, slow = [], []
    tracked = 0
    for s in range(12):
        p = pack_spheres(radii, L, seed=100 + s, resolution=h)
        tracked += p.stats["tracked_attempts"]
        fast.append(_stats(p.positions.tolist(), p.radii, L, False))
        q = naive_pack(radii.tolist(), L, seed=200 + s, resolution=h)
        assert len(q) == radii.size
        slow.append(_stats([c[:3] for c in q], [c[3] for c in q], L, False))
    assert tracked > 12 * radii.size // 2  # most spheres came from the free-point lists
    fast, slow = np.array(fast), np.array(slow)
    for k in range(2):
        se = np.sqrt(fast[:, k].var(ddof=1) / 12 + slow[:, k].var(ddof=1) / 12)
        assert abs(fast[:, k].mean() - slow[:, k].mean()) < 4 * se + 1e-3


def test_switch_to_free_region_sampling_is_weighed_by_counts(monkeypatch):
    # on a lattice the blind draws go on while they look cheaper than listing the free
    # points: priced out of reach, the listing never starts, and a jam can only be found by
    # max_attempts; at the default price it starts and proves that no point is left
    import math

    from cempack.simulation.packing import rsa

    r = np.full(3000, 1.0)
    p = pack_spheres(r, 12.0, resolution=0.5, seed=2, on_jam="stop")
    assert p.stats["tracked_starts"] >= 1
    assert p.jam["criterion"] == "no_room" and p.jam["proven"]
    # max_attempts <= SWITCH_FAILS (what auto passes to hand over to the dense algorithm):
    # a sphere gives up before free-region sampling may start, weighed or not
    quick = pack_spheres(r, 12.0, resolution=0.5, seed=2, on_jam="stop", max_attempts=2000)
    assert quick.stats["tracked_starts"] == 0 and quick.jam["criterion"] == "max_attempts"
    monkeypatch.setattr(rsa, "LIST_COST_DRAWS", math.inf)
    q = pack_spheres(r, 12.0, resolution=0.5, seed=2, on_jam="stop", max_attempts=20_000)
    assert q.stats["tracked_starts"] == 0
    assert q.jam["criterion"] == "max_attempts"
    assert verify_packing(q.positions, q.radii, 12.0).ok


def _listed_free_points(pos, rad, r_lo, L, h, periodic):
    """The placed spheres (pos, rad) registered as the placement does, and the lattice points
    free-region sampling lists for r_lo: (set of (i, j, k), codes listed, blocks, voxel
    size, depth)."""
    from cempack.simulation.packing._locality import insert
    from cempack.simulation.packing._primitives import Voxels
    from cempack.simulation.packing.core import linked_grid
    from cempack.simulation.packing.rsa import voxel_grid

    n = rad.size
    grid = linked_grid(rad.max(), min(rad.min(), r_lo), L, n)
    nv, vs, depth = voxel_grid(L, r_lo, h, periodic, n)
    vox = Voxels(np.full(nv**3, np.inf, dtype=np.float32), nv, vs, vs - h)
    for j in range(n):
        insert(j, pos, rad, grid)
        VK.update_voxels(*pos[j], rad[j], r_lo, vox, L, periodic)
    codes, n_blocks = FR.list_free_points(
        vox.t, nv, depth, vs - h, r_lo, pos, rad, grid, L, periodic, vs / 2**depth
    )
    m = (1 << 21) - 1
    got = {(int(c) & m, (int(c) >> 21) & m, (int(c) >> 42) & m) for c in codes}
    return got, codes, n_blocks, vs, depth


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize(("r_lo", "n", "seed"), [(0.6, 14, 0), (1.6, 10, 1), (3.2, 3, 2)])
def test_free_lattice_points_match_the_literal_twin(periodic, r_lo, n, seed):
    # the lattice points listed for free-region sampling (blocks of 2**3 or 4**3 points,
    # tested in parallel) are exactly those the literal enumeration finds free
    rng = np.random.default_rng(seed)
    L, h = 12.0, 0.5
    rad = np.sort(np.concatenate([[3.0], rng.uniform(0.4, 2.0, n - 1)]))[::-1].copy()
    pos = rng.random((n, 3)) * L
    got, codes, n_blocks, vs, depth = _listed_free_points(pos, rad, r_lo, L, h, periodic)
    assert len(got) == codes.size  # each point once
    want = naive_free_lattice_points(pos.tolist(), rad.tolist(), r_lo, h, L, periodic)
    assert got == want
    assert 0 < len(want) < 0.8 * (L / h) ** 3  # some points free, many covered
    assert n_blocks * (vs / 2 ** max(0, depth - 2)) ** 3 < L**3  # excluded voxels skipped


@pytest.mark.parametrize("periodic", [False, True])
def test_free_lattice_points_at_exactly_the_contact_distance_are_free(periodic):
    # spheres on lattice points with radii whose sums with r_lo are distances between lattice
    # points (1.5 = |(0.5, 1, 1)|, 2.0): a point at exactly r_lo + r_j touches and is free (the
    # overlap test is d < r + r_j), and the voxel bounds (here one lattice point per voxel,
    # t = d - r_j = r_lo exactly) must not drop it
    L, h, r_lo = 12.0, 0.5, 0.5
    pos = np.array([[4.0, 4.0, 4.0], [7.0, 6.0, 5.0], [5.5, 8.0, 7.0], [8.0, 8.0, 8.5]])
    rad = np.array([1.5, 1.5, 1.0, 1.0])
    got = _listed_free_points(pos, rad, r_lo, L, h, periodic)[0]
    want = naive_free_lattice_points(pos.tolist(), rad.tolist(), r_lo, h, L, periodic)
    # the free points at exactly the contact distance of some sphere (exact in binary here)
    touching = {
        p
        for p in want
        if any(
            sum((a * h - b) ** 2 for a, b in zip(p, c, strict=True)) == (r_lo + rj) ** 2
            for c, rj in zip(pos, rad, strict=True)
        )
    }
    assert len(touching) >= 20
    assert got == want


def test_rsa_saturation_of_equal_spheres():
    # Random sequential addition of equal spheres saturates at a packing fraction of 0.38413
    # (Zhang & Torquato 2013, PRE 88, 053312). Periodic box of 22 diameters (about 7,800
    # spheres), 8 seeds: the mean must be within 0.0006 of it, and an independent check at
    # the Voronoi vertices of the centres must find no place where another sphere fits.
    fractions = []
    for seed in range(8):
        p = pack_spheres(np.full(9000, 0.5), 22.0, boundary="periodic", seed=seed, on_jam="stop")
        assert p.jammed and p.jam["criterion"] == "no_room" and p.jam["proven"]
        assert p.stats["unresolved_volume_um3"] == 0.0
        assert verify_packing(p.positions, p.radii, 22.0, "periodic").ok
        assert len(free_voronoi_vertices(p.positions, 0.5, 22.0)) == 0
        fractions.append(p.packing_fraction)
    assert np.mean(fractions) == pytest.approx(0.38413, abs=0.0006)


def _random_cell_case(rng):
    lo = rng.uniform(-1, 0, 3)
    hi = lo + rng.uniform(0.05, 1.0, 3)
    n = int(rng.integers(0, 9))
    centres = rng.uniform(lo - 1.0, hi + 1.0, (n, 3))
    radii = rng.uniform(0.3, 1.6, n)
    return lo, hi, centres, radii


@pytest.mark.parametrize("seed", range(6))
def test_exact_cell_test_matches_the_enumeration_twin_and_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    verdicts = []
    for _ in range(60):
        lo, hi, c, R = _random_cell_case(rng)
        room = bool(FR.cell_has_room(lo, hi, c.reshape(-1, 3), R))
        assert room == naive_cell_has_room(lo, hi, c, R)
        pts = rng.uniform(lo, hi, (4000, 3))
        free = np.ones(len(pts), bool)
        for j in range(len(R)):
            free &= np.linalg.norm(pts - c[j], axis=1) >= R[j]
        if free.any():  # a sampled free point: the test must see room
            assert room
        verdicts.append(room)
    assert 5 < sum(verdicts) < 55  # both answers occur


def test_exact_cell_test_proves_a_cover_no_single_ball_gives():
    # unit cell between two balls centred on opposite faces: with radius 1 each covers the
    # cell up to x = 0.707 at the corners (r_perp^2 = 0.5), so together they cover it though
    # neither does alone; with radius 0.8 they leave 0.374 < x < 0.626 free at the corners
    lo, hi = np.zeros(3), np.ones(3)
    c = np.array([[0.0, 0.5, 0.5], [1.0, 0.5, 0.5]])
    assert FR.cell_has_room(lo, hi, c, np.array([1.0, 1.0])) == 0
    assert FR.cell_has_room(lo, hi, c[:1], np.array([1.0])) == 1
    assert FR.cell_has_room(lo, hi, c, np.array([0.8, 0.8])) == 1


def test_jam_raises_with_a_clear_message_or_stops():
    radii = np.full(400, 1.0)
    with pytest.raises(
        JammingError,
        match=r"diameter 2 um: \d+ of 400 placed, packing "
        r"fraction 0\.\d+",
    ):
        pack_spheres(radii, 10.0, seed=0)
    p = pack_spheres(radii, 10.0, seed=0, on_jam="stop")
    assert p.jammed and 0 < p.n < 400 and p.jam["n_placed"] == p.n
    assert p.jam["packing_fraction_reached"] == pytest.approx(p.packing_fraction)
    assert verify_packing(p.positions, p.radii, 10.0).ok
    # the paper's plain redraw loop can only give up by max_attempts
    q = pack_spheres(radii, 10.0, seed=0, on_jam="stop", tracking=False, max_attempts=2000)
    assert q.jammed and q.jam["criterion"] == "max_attempts"


def test_lattice_saturation_is_exact():
    # on a lattice the free-region search can prove that no lattice point is left
    p = pack_spheres(np.full(3000, 1.0), 12.0, resolution=0.5, seed=1, on_jam="stop")
    assert p.jam["criterion"] == "no_room"
    pts = np.arange(2, 21) * 0.5  # every lattice point at least r = 1 from the walls
    g = np.stack(np.meshgrid(pts, pts, pts, indexing="ij"), axis=-1).reshape(-1, 3)
    d = np.sqrt(((g[:, None, :] - p.positions[None, :, :]) ** 2).sum(-1))
    assert np.all((d < 2.0 - 1e-12).any(axis=1))  # every lattice point is blocked


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"radii": [1.0, -1.0], "box_edge": 10}, "positive"),
        ({"radii": [6.0], "box_edge": 10}, "larger than the box"),
        ({"radii": [3.0], "box_edge": 10, "boundary": "periodic"}, "box_edge/2"),
        ({"radii": [1.0], "box_edge": 10, "boundary": "torus"}, "boundary"),
        ({"radii": [1.0], "box_edge": 10, "resolution": 0.0}, "resolution"),
        ({"radii": [1.0], "box_edge": float("nan")}, "box_edge"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(CempackError, match=match):
        pack_spheres(**kwargs)


def test_verify_detects_overlaps_and_escapes():
    pos = np.array([[5.0, 5, 5], [6.5, 5, 5], [0.5, 5, 5]])
    chk = verify_packing(pos, [1.0, 1.0, 1.0], 10.0)
    assert chk.n_overlapping_pairs == 1 and chk.max_overlap_um == pytest.approx(0.5)
    assert chk.n_outside == 1 and not chk.ok
    # periodic: spheres across the boundary overlap through the minimum image
    chk = verify_packing(np.array([[0.2, 5, 5], [9.5, 5, 5]]), [0.5, 0.5], 10.0, "periodic")
    assert chk.n_overlapping_pairs == 1


@pytest.mark.skipif(__import__("numba").config.NUMBA_NUM_THREADS < 2, reason="needs 2 threads")
@pytest.mark.parametrize("resolution", [None, 0.5])
def test_same_packing_for_any_number_of_threads(resolution):
    rng = np.random.default_rng(8)
    radii = np.concatenate([rng.uniform(2, 4, 30), rng.uniform(0.5, 1.5, 1500)])
    a = pack_spheres(radii, 30.0, seed=2, threads=1, resolution=resolution, on_jam="stop")
    b = pack_spheres(radii, 30.0, seed=2, threads=2, resolution=resolution, on_jam="stop")
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.index, b.index)
    assert a.stats["attempts"] == b.stats["attempts"]
    assert a.stats["threads"] == 1 and b.stats["threads"] == 2
    with pytest.raises(CempackError, match="threads"):
        pack_spheres(radii, 30.0, threads=0)


def test_no_voxel_grid_falls_back_to_plain_redraws():
    # a periodic lattice whose box is an odd number of spacings admits no voxel grid that
    # tiles it coarsely enough: the placement goes on with plain redraws and gives up by
    # max_attempts, saying so
    from cempack.simulation.packing.rsa import voxel_grid

    assert voxel_grid(10.01, 1.0, 0.01, True)[0] == 0
    p = pack_spheres(
        np.full(300, 1.0),
        10.01,
        boundary="periodic",
        resolution=0.01,
        seed=0,
        on_jam="stop",
        max_attempts=3000,
    )
    assert p.jammed and p.jam["criterion"] == "max_attempts" and 40 < p.n < 300
    assert verify_packing(p.positions, p.radii, 10.01, "periodic").ok
    np.testing.assert_allclose(p.positions / 0.01, np.round(p.positions / 0.01), atol=1e-6)


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_voxel_exclusion_bounds_match_the_literal_twin(periodic, seed):
    # update_voxels against naive_voxel_bounds on random spheres, a few so large that their
    # voxel slabs are processed in parallel (VK.PARALLEL_SLABS), and the bound it keeps is
    # safe: a sphere of radius r > t anywhere in such a voxel overlaps a sphere
    from cempack.simulation.packing import _voxel_kernels as VK
    from cempack.simulation.packing._primitives import Voxels

    rng = np.random.default_rng(seed)
    nv, L = 20, 10.0
    vs = L / nv
    ext = vs - (0.1 if seed == 2 else 0.0)  # a lattice of spacing 0.1, or continuous
    n = 6
    pos = rng.random((n, 3)) * L
    rad = np.concatenate([[3.5, 2.0], rng.random(n - 2) * 0.8 + 0.1])
    r_now = 0.6
    t = np.full(nv**3, np.inf, dtype=np.float32)
    vox = Voxels(t, nv, vs, ext)
    for j in range(n):
        VK.update_voxels(*pos[j], rad[j], r_now, vox, L, periodic)
    assert 2 * (rad[0] + r_now) / vs + 1 >= VK.PARALLEL_SLABS
    want = np.array(naive_voxel_bounds(pos.tolist(), rad.tolist(), r_now, nv, vs, ext, L, periodic))
    np.testing.assert_allclose(t, want.astype(np.float32), rtol=1e-6, atol=1e-5)
    assert np.isfinite(t).sum() > nv**3 // 10
    v = rng.integers(0, nv, (4000, 3))
    p = v * vs + rng.random((4000, 3)) * ext
    k = (v[:, 2] * nv + v[:, 1]) * nv + v[:, 0]
    r = np.minimum(t[k] + 1e-4, r_now)  # just larger than the bound, where one is kept
    d = p[:, None, :] - pos[None, :, :]
    if periodic:
        d -= L * np.round(d / L)
    close = np.linalg.norm(d, axis=2) < r[:, None] + rad[None, :]
    assert np.all(close.any(axis=1)[t[k] < r_now])
    # bounds kept exact only up to r_cap < r_now: those of a placement whose largest radius
    # to come is r_cap
    capped = Voxels(np.full(nv**3, np.inf, dtype=np.float32), nv, vs, ext, 0.3)
    for j in range(n):
        VK.update_voxels(*pos[j], rad[j], r_now, capped, L, periodic)
    want = naive_voxel_bounds(pos.tolist(), rad.tolist(), 0.3, nv, vs, ext, L, periodic)
    np.testing.assert_allclose(capped.t, np.array(want).astype(np.float32), rtol=1e-6, atol=1e-5)
    assert np.isfinite(capped.t).sum() < np.isfinite(t).sum()
    # the batch update shared among tasks by slabs (VK._batch_voxels, VK._voxel_updates) gives
    # the bounds of the one-by-one updates bit for bit, for any number of tasks
    xyzr = np.column_stack([pos, rad])
    for tasks in (1, 2, 3, 7):
        shared = Voxels(np.full(nv**3, np.inf, dtype=np.float32), nv, vs, ext, np.inf, tasks)
        VK._voxel_updates(xyzr, n, r_now, shared, L, periodic)
        np.testing.assert_array_equal(shared.t, t)
        batch = Voxels(np.full(nv**3, np.inf, dtype=np.float32), nv, vs, ext, np.inf, tasks)
        VK._batch_voxels(xyzr, n, r_now, batch, L, periodic)
        np.testing.assert_array_equal(batch.t, t)


def test_voxel_grid_grows_with_the_number_of_spheres_up_to_its_cap():
    # the paper's box (1000 um, 1 um lattice) at d_min 3 um: 4 um voxels for a small
    # population, 2 um for 2e6 spheres (at most VOXELS_PER_SPHERE each), never more than
    # MAX_VOXEL_AXIS per axis
    from cempack.simulation.packing.rsa import MAX_VOXEL_AXIS, voxel_grid

    assert voxel_grid(1000.0, 1.68, 1.0, False, 10_000)[:2] == (250, 4.0)
    assert voxel_grid(1000.0, 1.68, 1.0, False, 2_000_000)[:2] == (500, 2.0)
    assert voxel_grid(1000.0, 0.01, 0.0, False, 10**9)[0] == MAX_VOXEL_AXIS


def test_threads_default_to_the_cpus_the_process_may_use(monkeypatch):
    """A process limited to one CPU (a container, taskset) packs on one thread by default;
    given explicitly, the thread count is kept."""
    import numba

    import cempack.limits
    from cempack.simulation.packing.core import thread_count

    monkeypatch.setattr(cempack.limits, "available_cpus", lambda: 1)
    assert thread_count(None) == 1
    p = pack_spheres([3.0] * 30, 40.0, seed=2)
    assert p.stats["threads"] == 1
    assert thread_count(numba.config.NUMBA_NUM_THREADS) == numba.config.NUMBA_NUM_THREADS
    monkeypatch.setattr(cempack.limits, "available_cpus", lambda: 64)
    assert thread_count(None) == numba.get_num_threads()


def test_threads_left_to_other_processes_between_groups(one_free_cpu):
    """With threads=None a placement leaves the CPUs other processes keep busy: a meter
    reporting one free CPU brings it down to one thread between groups. The packing is the
    one of an explicit thread count, and numba's thread count is restored afterwards."""
    import numba

    import cempack.simulation.packing.rsa as R

    before = numba.get_num_threads()
    radii = np.random.default_rng(4).lognormal(np.log(2.0), 0.5, 1500)
    p = R.pack_rsa(radii, 80.0, seed=3, resolution=0.5)
    q = R.pack_rsa(radii, 80.0, seed=3, resolution=0.5, threads=2)
    assert numba.get_num_threads() == before
    assert p.stats["threads"] == min(before, 2) and p.stats["threads_fewest"] == 1
    assert q.stats["threads_fewest"] == 2
    np.testing.assert_array_equal(p.positions, q.positions)
    np.testing.assert_array_equal(p.index, q.index)


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_full_parallel_is_numpy_full(monkeypatch, threads):
    """The threaded fill of the voxel array gives numpy.full for any size, also where the
    size does not divide into the threads' pieces."""
    import cempack.simulation.packing.core as C

    monkeypatch.setattr(C, "PARALLEL_FILL_BYTES", 0)
    for size in (0, 1, 7, 48, 1001):
        a = C.full_parallel(size, np.inf, np.float32, threads)
        np.testing.assert_array_equal(a, np.full(size, np.inf, np.float32))
        assert a.dtype == np.float32


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.sampled_from([0.5, 1.0, 1.02, 1.05, 1.3, 2.0, 7.0]), min_size=1, max_size=60),
    st.floats(1.0, 1.5),
    st.integers(1, 20),
)
def test_size_groups_are_their_literal_twin(radii, ratio, chunk):
    from cempack.simulation.packing.rsa import _groups

    from .naive import naive_groups

    rad = np.sort(np.asarray(radii))[::-1]
    assert _groups(rad, ratio, chunk) == naive_groups(rad, ratio, chunk)


@pytest.mark.parametrize(
    ("L", "r_min", "h", "periodic", "n"),
    [(1000.0, 3.36, 1.0, False, 357_432), (1000.0, 1.68, 1.0, False, 1_914_931),
     (200.0, 1.0, 0.0, True, 50_000), (120.0, 3.4, 0.0, False, 500)],
)  # fmt: skip
def test_the_voxel_estimate_is_the_array_the_placement_allocates(L, r_min, h, periodic, n):
    # the memory estimate printed before a packing counts the exclusion voxels of the grid
    # the placement then allocates (not an upper bound for any box)
    from cempack.simulation.packing import rsa

    rad = np.full(n, r_min)
    vox, _ = rsa._voxels(rad, L, h, periodic, 1, True)
    got = rsa.voxel_bytes(n, box_edge=L, r_min=r_min, resolution=h or None, periodic=periodic)
    assert got == vox.t.nbytes


def test_the_time_estimate_knows_continuous_centres_are_slower():
    # the rate measured with continuous centres (docs/performance.md, "The spacing of the
    # whole PSD, and the paper's box with continuous centres") is used where the run has no
    # lattice, the lattice rate where it has one
    from cempack.simulation import PackOptions, estimate
    from cempack.simulation.packing.rsa import COST
    from cempack.workflows.paper import paper_mix, paper_pastes

    mix = paper_mix(paper_pastes()[0])
    geometry = {"box_edge": 200.0, "d_max": 100.0, "d_min": 1.0}
    lattice = estimate(mix, PackOptions(0.6, **geometry, options={"resolution": 1.0}))
    free = estimate(mix, PackOptions(0.6, **geometry))
    assert lattice["n_particles"] == free["n_particles"] > 1e5
    assert lattice["seconds"] == pytest.approx(free["n_particles"] / COST.particles_per_second)
    rate = COST.continuous_particles_per_second
    assert rate < COST.particles_per_second
    assert free["seconds"] == pytest.approx(free["n_particles"] / rate)
    # the rate printed beside the estimate is the one it used
    assert (lattice["rate"], free["rate"]) == (COST.particles_per_second, rate)


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int32, np.int64])
def test_the_cache_prefetch_hint_changes_no_value(dtype):
    # the placement's kernels ask the caches for voxels and grid cells ahead of their reads
    # (_primitives.prefetch); a hint must leave every value, and what is read after it, as
    # it was, for each array type it is given
    import numba as nb

    from cempack.simulation.packing._primitives import prefetch

    @nb.njit
    def read_after_hints(a, order):
        s = 0.0
        for q in range(order.size):
            prefetch(a, order[min(q + 4, order.size - 1)])
            s += a[order[q]]
        return s

    rng = np.random.default_rng(3)
    a = rng.integers(-1000, 1000, 5000).astype(dtype)
    before = a.copy()
    order = rng.permutation(a.size).astype(np.int32)  # an index narrower than intp
    assert read_after_hints(a, order) == float(a.astype(np.float64).sum())
    np.testing.assert_array_equal(a, before)
    # and the hint is compiled in: a prefetch instruction (x86: prefetcht0, Arm: prfm)
    asm = read_after_hints.inspect_asm(read_after_hints.signatures[0]).lower()
    assert "prefetch" in asm or "prfm" in asm
