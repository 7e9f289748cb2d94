"""Dense packing (FIRE minimisation of the overlap energy), checked independently.

Kernels against their brute-force twins in tests/naive.py; packings by verify_packing
(cKDTree) and the brute-force overlap search, never by the algorithm's own bookkeeping.
"""

from __future__ import annotations

import numpy as np
import pytest

import cempack.simulation.packing.fire as D
from cempack.errors import JammingError
from cempack.simulation.packing import _fire_kernels as FK
from cempack.simulation.packing import contact_network, pack_spheres, verify_packing
from cempack.simulation.packing._locality import CellGrid, cell_sort
from cempack.simulation.packing.fire import _search_grid
from cempack.simulation.packing.relax import NEAR_CONTACT_GAP

from .naive import (
    naive_best_of,
    naive_morton_order,
    naive_overlap_forces,
    naive_overlapping_pairs,
    naive_pairs_within,
)


def _box(radii, phi):
    return float((np.sum(4 / 3 * np.pi * np.asarray(radii) ** 3) / phi) ** (1 / 3))


def _random_spheres(seed, n=300, ratio=12.0):
    rng = np.random.default_rng(seed)
    rad = np.exp(rng.uniform(0, np.log(ratio), n))
    L = _box(rad, rng.uniform(0.2, 0.6))
    L = max(L, 4.5 * rad.max())  # periodic: every diameter <= L / 2
    pos = rng.uniform(0, L, (n, 3))
    return pos, rad, L


def _sorted(pos, rad, L):
    band_R, band_cs, band_n, band_off, n_cells = _search_grid(rad, L)
    members, start, bnd = cell_sort(pos, rad, band_R, band_cs, band_n, band_off, n_cells)
    return members, start, bnd, (band_R, band_cs, band_n, band_off)


def _random_plan(m, rng):
    """Any valid search plan: each band its own, each pair of bands from one side."""
    plan = np.eye(m, dtype=np.bool_)
    for a in range(m):
        for b in range(a + 1, m):
            plan[a, b] = rng.random() < 0.5
            plan[b, a] = not plan[a, b]
    return plan


@pytest.mark.parametrize("n", [1, 7, 300, 5000])
def test_morton_order_is_the_literal_z_order(n):
    # storage order of the dense packing: a counting sort by the Morton code of each
    # sphere's cell, against the bit-by-bit twin (points on the faces included)
    rng = np.random.default_rng(n)
    L = 37.0
    pos = rng.uniform(0, L, (n, 3))
    pos[: n // 3, rng.integers(0, 3)] = rng.choice([0.0, L], n // 3)
    got = FK.morton_order(pos, L)
    assert got.tolist() == naive_morton_order(pos.tolist(), L)


@pytest.mark.parametrize("n_rows", [0, 1, 63, 64, 1000])
def test_fire_power_and_norms_match_the_plain_sums(n_rows):
    # FK.power sums in fixed pieces, in parallel: P = sum F.v, |v|, |a| with a = F / m over
    # the given rows, as plain Python sums give them
    rng = np.random.default_rng(n_rows)
    F, v = rng.normal(size=(2000, 3)), rng.normal(size=(2000, 3))
    mass = rng.uniform(0.5, 2.0, 2000)
    rows = np.sort(rng.choice(2000, n_rows, replace=False))
    P = sum(float(F[i] @ v[i]) for i in rows)
    vv = sum(float(v[i] @ v[i]) for i in rows)
    aa = sum(float((F[i] / mass[i]) @ (F[i] / mass[i])) for i in rows)
    got = FK.power(rows, F, v, mass)
    np.testing.assert_allclose(got, (P, np.sqrt(vv), np.sqrt(aa)), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_start_positions_of_left_out_spheres_match_the_one_by_one_twin(seed, periodic):
    # auto mode's start: the left-out spheres' best-of-candidates positions against
    # naive_best_of, for batches of 1, 3 and 64 spheres (the kernel tests a batch in
    # parallel against the grid, then the batch's earlier spheres one by one), at a density
    # where some candidates fit and most do not
    from cempack.simulation.packing.core import linked_grid

    pos, rad, L = _random_spheres(seed, n=160)
    order = np.argsort(-rad, kind="stable")
    pos, rad = np.ascontiguousarray(pos[order]), np.ascontiguousarray(rad[order])
    rng = np.random.default_rng(seed)
    kept = rng.random(rad.size) < 0.6
    placed, rest = np.flatnonzero(kept), np.flatnonzero(~kept)
    key = np.uint64(seed + 7)
    cand = FK.best_of_candidates(key, rad, rest, 0, rest.size, 8, L, periodic)
    part = FK.best_of_candidates(key, rad, rest, 5, 9, 8, L, periodic)
    np.testing.assert_array_equal(part, cand[5:9])  # any sphere's draw on its own
    lo = 0.0 if periodic else rad[rest][:, None, None]
    assert np.all((cand >= lo) & (cand <= L - lo))
    want = naive_best_of(pos.tolist(), rad.tolist(), placed, rest, cand.tolist(), L, periodic)
    picks = set()
    for batch in (1, 3, 64):
        p = pos.copy()
        p[rest] = np.nan
        grid = linked_grid(rad[0], rad[-1], L, rad.size)
        FK.insert_best_of(p, rad, placed, rest, key, 8, L, periodic, grid, batch)
        np.testing.assert_array_equal(p[rest], np.array(want))
        np.testing.assert_array_equal(p[placed], pos[placed])
        picks = {int(np.flatnonzero((cand[q] == p[i]).all(axis=1))[0]) for q, i in enumerate(rest)}
    assert 0 in picks and len(picks) > 2  # some fit at once, others take a later candidate


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("periodic", [False, True])
def test_verlet_list_is_the_brute_force_pair_list(seed, periodic):
    pos, rad, L = _random_spheres(seed)
    members, start, bnd, (band_R, band_cs, band_n, band_off) = _sorted(pos, rad, L)
    # cell_sort: a permutation, grouped by band then cell
    assert sorted(members.tolist()) == list(range(rad.size))
    assert np.all(np.diff(bnd[members]) >= 0)
    skin = 0.3
    # a guess too small for most spheres: the overflow path must give the same list
    rng = np.random.default_rng(seed)
    guess = rng.integers(0, 6, rad.size)
    plan = _random_plan(band_R.size, rng)  # which side searches must not change the list
    assert band_R.size >= 3
    grid = CellGrid(band_R, band_cs, band_n, band_off, start, members)
    off, nbr, _ = FK.verlet_pairs(pos, rad, bnd, grid, plan, L, periodic, skin, guess, 3)
    got = set()
    for i in range(rad.size):
        row = nbr[off[i] : off[i + 1]].tolist()
        assert len(row) == len(set(row)) and i not in row  # no duplicates, no self
        got |= {(min(i, j), max(i, j)) for j in row}
        for j in row:  # both directions
            assert i in nbr[off[j] : off[j + 1]]
    want = naive_pairs_within(pos.tolist(), rad.tolist(), skin, L if periodic else None)
    assert got == want


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("periodic", [False, True])
def test_forces_match_the_pairwise_twin(seed, periodic):
    pos, rad, L = _random_spheres(seed + 10, n=150)
    members, start, bnd, (band_R, band_cs, band_n, band_off) = _sorted(pos, rad, L)
    p, r = pos, rad
    plan = _random_plan(band_R.size, np.random.default_rng(seed))
    grid = CellGrid(band_R, band_cs, band_n, band_off, start, members)
    off, nbr, _ = FK.verlet_pairs(p, r, bnd, grid, plan, L, periodic, 0.2, np.full(r.size, 50), 2)
    F, rel, smin = np.zeros_like(p), np.zeros(r.size), np.zeros(r.size)
    none = (np.zeros(0, dtype=np.uint8), np.zeros(1, dtype=np.int64), nbr[:0])
    no_jump, flag = np.zeros(0), np.zeros(r.size, dtype=np.uint8)
    FK.forces(
        np.arange(r.size), (p, r), (off, nbr, none), (L, periodic), (F, rel, smin), no_jump, flag
    )
    nF, nrel, nsmin = naive_overlap_forces(p.tolist(), r.tolist(), L, periodic)
    assert rel.max() > 0.1  # the configuration does overlap
    np.testing.assert_allclose(F, nF, rtol=1e-9, atol=1e-9 * np.abs(nF).max())
    np.testing.assert_allclose(rel, nrel, rtol=1e-12)
    np.testing.assert_allclose(smin, nsmin, rtol=1e-12)


def _forces_match_naive(f):
    nF, nrel, nsmin = naive_overlap_forces(f.pos.tolist(), f.rad.tolist(), f.L, f.periodic)
    np.testing.assert_allclose(f.F, nF, rtol=1e-9, atol=1e-9 * np.abs(nF).max())
    np.testing.assert_allclose(f.rel, nrel, rtol=1e-12)
    np.testing.assert_allclose(f.smin, nsmin, rtol=1e-12)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("periodic", [False, True])
def test_partial_list_updates_and_active_forces_match_the_pairwise_twin(seed, periodic):
    """Moves of a few spheres past their skin (partial list updates, then a full build once
    too many) and within it (forces only for the moved spheres and their neighbours): the
    forces must be those of all pairs, whatever path the object took."""
    pos, rad, L = _random_spheres(seed + 20, n=300)
    rng = np.random.default_rng(seed)
    f = D._Fire(pos, rad, L, periodic)
    f.evaluate()
    _forces_match_naive(f)
    paths = {"partial": 0, "active": 0}
    for _ in range(30):
        k = rng.integers(1, 8)
        who = rng.choice(rad.size, k, replace=False)
        far = rng.random() < 0.5  # past the skin of each (list no longer valid for them)
        for i in who:
            u = rng.normal(size=3)
            length = (rng.uniform(1.2, 4.0) if far else rng.uniform(0.0, 0.1)) * f.s[i]
            x = f.pos[i] + u / np.linalg.norm(u) * length
            x = np.mod(x, L) if periodic else np.clip(x, f.rad[i], L - f.rad[i])
            f.pos[i] = x
            d = x - f.ref[i]
            if periodic:
                d -= L * np.round(d / L)
            f.disp[i] = d @ d
            f.moved[i] = 1
            f.jump[i] = length
        before = f.partial_updates, f.rebuilds
        f.evaluate()
        paths["partial"] += f.partial_updates > before[0]
        paths["active"] += (f.partial_updates, f.rebuilds) == before
        _forces_match_naive(f)
    assert paths["partial"] > 0 and paths["active"] > 0


@pytest.mark.parametrize("boundary", ["walls", "periodic"])
def test_forces_of_the_moved_spheres_only_give_the_same_packing(monkeypatch, boundary):
    """Recomputing only the forces that can have changed is exact: the trajectory, and so
    the packing, is the same to the bit as with every force recomputed at every step."""
    rng = np.random.default_rng(11)
    radii = rng.uniform(0.3, 1.0, 600)
    L = _box(radii, 0.58)
    out = []
    for share in (-1.0, 1.0):  # never / always (after the first step) only the moved ones
        monkeypatch.setattr(D, "ACTIVE_SHARE", share)
        out.append(pack_spheres(radii, L, boundary=boundary, seed=3, algorithm="dense"))
    np.testing.assert_array_equal(out[0].positions, out[1].positions)
    assert out[0].stats["steps"] == out[1].stats["steps"] > 100


def _check(p, radii, L, boundary):
    assert not p.jammed and p.n == len(radii)
    np.testing.assert_array_equal(np.sort(p.radii), np.sort(radii))  # exact radii
    np.testing.assert_array_equal(p.radii, np.asarray(radii)[p.index])
    assert sorted(p.index.tolist()) == list(range(len(radii)))  # the exact list
    rep = verify_packing(p.positions, p.radii, L, boundary)
    assert rep.ok, rep


def test_equal_spheres_beyond_random_placement_without_overlap():
    # random sequential addition saturates at 0.384; the dense algorithm reaches 0.60
    radii = np.full(1000, 0.5)
    L = _box(radii, 0.60)
    p = pack_spheres(radii, L, boundary="periodic", seed=1, algorithm="dense")
    _check(p, radii, L, "periodic")
    assert p.packing_fraction == pytest.approx(0.60)
    assert naive_overlapping_pairs(p.positions.tolist(), p.radii.tolist(), L) == []


def test_binary_mixture_size_ratio_10_packs_denser_than_equal_spheres_can():
    # 70/30 by volume, radii 5 and 0.5: 0.72, above random close packing of equal spheres
    # (~0.64, and the dense algorithm stops below 0.63 for them, test below)
    radii = np.concatenate([np.full(20, 5.0), np.full(8571, 0.5)])
    L = _box(radii, 0.72)
    p = pack_spheres(radii, L, boundary="periodic", seed=0, algorithm="dense")
    _check(p, radii, L, "periodic")
    assert p.packing_fraction == pytest.approx(0.72, abs=1e-3)


def test_walls_and_auto_mode():
    rng = np.random.default_rng(3)
    radii = rng.uniform(0.4, 0.6, 600)
    L = _box(radii, 0.50)
    p = pack_spheres(radii, L, boundary="walls", seed=2, algorithm="auto")
    assert p.stats["algorithm"] == "auto" and p.stats["placed_by_dense"] > 0
    assert p.stats["placed_by_random_placement"] + p.stats["placed_by_dense"] == 600
    _check(p, radii, L, "walls")
    # inside the walls, checked here by hand too
    assert np.all(p.positions - p.radii[:, None] >= 0)
    assert np.all(p.positions + p.radii[:, None] <= L)
    # where random placement suffices, auto is the random placement
    q = pack_spheres(radii, _box(radii, 0.2), seed=2, algorithm="auto")
    assert q.stats["algorithm"] == "auto (rsa only)"


def test_same_seed_same_packing_for_any_thread_count():
    rng = np.random.default_rng(5)
    radii = rng.uniform(0.3, 1.0, 800)
    L = _box(radii, 0.55)
    a = pack_spheres(radii, L, boundary="walls", seed=4, algorithm="dense", threads=1)
    b = pack_spheres(radii, L, boundary="walls", seed=4, algorithm="dense", threads=2)
    np.testing.assert_array_equal(a.positions, b.positions)
    c = pack_spheres(radii, L, boundary="walls", seed=5, algorithm="dense", threads=2)
    assert not np.array_equal(a.positions, c.positions)


def test_a_budget_too_small_to_jam_is_reported_as_not_converged():
    radii = np.full(300, 0.5)
    L = _box(radii, 0.70)  # above random close packing of equal spheres
    with pytest.raises(
        JammingError,
        match=r"dense packing cannot reach 0\.7000: not converged: the step budget "
        r"\(3,000 FIRE steps\) ran out .*not a jammed packing.*; no radii were changed",
    ):
        pack_spheres(radii, L, boundary="periodic", algorithm="dense", max_steps=3000)
    p = pack_spheres(
        radii, L, boundary="periodic", algorithm="dense", max_steps=3000, on_jam="stop"
    )
    assert p.jammed and p.jam["criterion"] == "dense_not_converged" and not p.jam["converged"]
    assert p.packing_fraction == pytest.approx(p.jam["packing_fraction_reached"], rel=1e-6)
    assert verify_packing(p.positions, p.radii, L, "periodic").ok


def _desmond_weeks(r):
    # Desmond & Weeks, Phys. Rev. E 90, 022204 (2014): phi_rcp = 0.634 + 0.0658 delta
    # + 0.0857 S delta^2 (delta: polydispersity of the radii, S: their skewness)
    d = r - r.mean()
    delta = np.sqrt(np.mean(d**2)) / r.mean()
    skew = np.mean(d**3) / np.mean(d**2) ** 1.5
    return 0.634 + 0.0658 * delta + 0.0857 * skew * delta**2


@pytest.mark.parametrize(
    ("sigma", "seed", "target"), [(0.0, 0, 0.70), (0.0, 1, 0.80), (0.3, 0, 0.78)]
)
def test_unreachable_target_returns_a_jammed_packing(sigma, seed, target):
    # the jamming protocol of O'Hern et al. (PRE 68, 011306, 2003): equal spheres jam at
    # about 0.639 with 6 contacts per non-rattler (isostatic), whatever the target; checked
    # with an independent contact count (scipy, cempack.simulation.packing.verify)
    rng = np.random.default_rng(seed)
    radii = 0.5 * np.exp(rng.normal(0.0, sigma, 500)) if sigma else np.full(500, 0.5)
    L = _box(radii, target)
    p = pack_spheres(radii, L, boundary="periodic", algorithm="dense", seed=seed, on_jam="stop")
    assert p.jammed and p.jam["criterion"] == "dense_jammed" and p.jam["converged"]
    assert verify_packing(p.positions, p.radii, L, "periodic").ok
    lo, hi = p.jam["bracket"]
    assert hi / lo - 1 < 1e-3 and p.packing_fraction <= hi
    net = contact_network(p.positions, p.radii, L, "periodic", gap=1e-3)
    assert 5.9 <= net.contact_number <= 6.3
    assert net.rattler_fraction < (0.10 if sigma == 0 else 0.20)
    assert p.jam["contact_number"] == pytest.approx(net.contact_number)
    expected = 0.639 if sigma == 0 else _desmond_weeks(radii)
    assert abs(p.packing_fraction - expected) < 0.009


def test_contact_network_counts_like_a_pair_loop():
    # FCC: 12 touching neighbours each, no rattler; a loose random set: the brute-force count
    a = 1.0
    cells = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    pts = np.array(
        [c + [i, j, k] for i in range(3) for j in range(3) for k in range(3) for c in cells]
    )
    r = np.full(len(pts), a / (2 * np.sqrt(2)))  # touching: the FCC neighbour distance
    net = contact_network(pts * 1.0, r, 3.0, "periodic", gap=1e-6)
    assert set(net.contacts.tolist()) == {12} and not net.rattler.any()
    assert net.contact_number == pytest.approx(12.0)
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 6, (120, 3))
    rr = rng.uniform(0.3, 0.7, 120)
    net = contact_network(x, rr, 6.0, "periodic", gap=0.05)
    count = np.zeros(120, int)
    for i in range(120):
        for j in range(i + 1, 120):
            d = x[i] - x[j]
            d -= 6.0 * np.round(d / 6.0)
            if np.sqrt(d @ d) < (rr[i] + rr[j]) * 1.05:
                count[i] += 1
                count[j] += 1
    np.testing.assert_array_equal(net.contacts, count)
    assert net.near_contact_fraction == pytest.approx(np.mean(count > 0))


class _DenseProgress:
    """A progress callback as the CLI's: counts, and the dense algorithm's own reports."""

    def __init__(self, seen):
        self.seen = seen

    def __call__(self, done, total):
        pass

    def dense(self, fraction, overlap):
        self.seen.append((fraction, overlap))


def test_progress_reports_fraction_and_overlap():
    radii = np.full(400, 0.5)
    L = _box(radii, 0.55)
    seen = []
    pack_spheres(
        radii,
        L,
        boundary="periodic",
        algorithm="dense",
        progress=_DenseProgress(seen),
    )
    assert seen and seen[-1][1] < 5e-5  # last report: converged
    assert seen[-1][0] == pytest.approx(0.55, rel=1e-3)


def test_structure_at_moderate_density_matches_random_placement():
    # at 0.30 both are uniform random structures: mean nearest-neighbour distances agree
    from scipy.spatial import cKDTree

    radii = np.full(2000, 0.5)
    L = _box(radii, 0.30)
    nn = {}
    for alg in ("rsa", "dense"):
        vals = []
        for s in range(3):
            p = pack_spheres(radii, L, boundary="periodic", seed=s, algorithm=alg)
            d, _ = cKDTree(p.positions, boxsize=L).query(p.positions, k=11)
            vals.append([d[:, 1].mean(), d[:, 1:].mean()])
        nn[alg] = np.mean(vals, axis=0)
    np.testing.assert_allclose(nn["dense"], nn["rsa"], rtol=0.03)


@pytest.mark.parametrize("periodic", [False, True])
def test_exact_final_check_sees_the_slightest_overlap(periodic):
    from cempack.simulation.packing.dense import _exact_check

    r = np.array([1.0, 1.0, 0.5])
    p = np.array([[3.0, 3.0, 3.0], [5.0, 3.0, 3.0], [8.0, 8.0, 8.0]])  # in contact: allowed
    assert _exact_check(p, r, 10.0, periodic) == (0, None)
    q = p.copy()
    q[1, 0] = np.nextafter(5.0, 0.0)  # one ulp closer than contact
    assert _exact_check(q, r, 10.0, periodic)[0] == 2
    q = p.copy()
    q[2] = [9.75, 8.0, 8.0]  # crosses the wall x = 10 (periodic: wraps, no overlap)
    assert _exact_check(q, r, 10.0, periodic)[0] == (0 if periodic else 1)


@pytest.mark.parametrize("boundary", ["walls", "periodic"])
def test_near_contact_share_of_the_final_check_is_that_of_contact_network(boundary):
    """The share of spheres near contact that the dense packing reports comes from its own
    final list (radii x 1.01); scipy's cKDTree in contact_network counts it independently."""
    from cempack.simulation.packing.dense import _exact_check

    rng = np.random.default_rng(11)
    r = rng.uniform(0.2, 1.0, 300)
    L = float(np.cbrt(np.sum(4 / 3 * np.pi * r**3) / 0.5))
    p = pack_spheres(r, L, boundary=boundary, algorithm="dense", seed=3)
    net = contact_network(p.positions, p.radii, L, boundary, gap=NEAR_CONTACT_GAP)
    assert 0.2 < net.near_contact_fraction < 1.0  # something to count, not everything
    assert p.stats["near_contact_fraction"] == pytest.approx(net.near_contact_fraction)
    for gap in (0.0, 0.05, 0.3):  # and at other gaps, where fewer or more count
        want = contact_network(p.positions, p.radii, L, boundary, gap=gap).near_contact_fraction
        got = _exact_check(p.positions, p.radii, L, boundary == "periodic", gap)
        assert got == (0, pytest.approx(want))


def test_dense_threads_left_to_other_processes(one_free_cpu):
    """With threads=None the minimisation leaves the CPUs other processes keep busy: a meter
    reporting one free CPU brings it to one thread, with the packing of an explicit count."""
    import numba

    before = numba.get_num_threads()
    radii = np.random.default_rng(5).uniform(0.3, 1.0, 800)
    L = _box(radii, 0.55)
    a = pack_spheres(radii, L, boundary="walls", seed=4, algorithm="dense")
    b = pack_spheres(radii, L, boundary="walls", seed=4, algorithm="dense", threads=2)
    assert numba.get_num_threads() == before
    assert a.stats["threads_fewest"] == 1 and b.stats["threads_fewest"] == 2
    np.testing.assert_array_equal(a.positions, b.positions)
