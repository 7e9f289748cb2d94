"""Dense packing (growth with overlap removal): what it reaches, checked independently.

Issue 6 is not finished: binary mixtures with a size ratio of 10 still stall near 0.62. These
tests hold the algorithm to what it does reach.
"""

from __future__ import annotations

import numpy as np
import pytest

from cempack.errors import JammingError
from cempack.packing import pack_spheres, verify_packing

from .naive import naive_overlapping_pairs


def _box(radii, phi):
    return float((np.sum(4 / 3 * np.pi * np.asarray(radii) ** 3) / phi) ** (1 / 3))


def test_equal_spheres_beyond_random_placement_without_overlap():
    # random sequential addition saturates at 0.384; the dense algorithm reaches 0.60
    radii = np.full(1000, 0.5)
    L = _box(radii, 0.60)
    p = pack_spheres(radii, L, boundary="periodic", seed=1, algorithm="dense")
    assert not p.jammed and p.n == 1000
    np.testing.assert_array_equal(np.sort(p.radii), np.sort(radii))  # exact radii
    assert p.packing_fraction == pytest.approx(0.60)
    assert verify_packing(p.positions, p.radii, L, "periodic").ok
    assert naive_overlapping_pairs(p.positions.tolist(), p.radii.tolist(), L) == []


def test_walls_and_auto_mode():
    rng = np.random.default_rng(3)
    radii = rng.uniform(0.4, 0.6, 600)
    L = _box(radii, 0.45)
    p = pack_spheres(radii, L, boundary="walls", seed=2, algorithm="auto")
    assert p.stats["algorithm"] == "auto" and p.stats["placed_by_dense"] > 0
    assert p.stats["placed_by_random_placement"] + p.stats["placed_by_dense"] == 600
    assert verify_packing(p.positions, p.radii, L, "walls").ok
    np.testing.assert_allclose(np.sort(p.radii), np.sort(radii))
    # where random placement suffices, auto is the random placement
    q = pack_spheres(radii, _box(radii, 0.2), seed=2, algorithm="auto")
    assert q.stats["algorithm"] == "auto (rsa only)"


def test_unreachable_target_is_a_clear_error_or_the_best_on_request():
    radii = np.full(300, 0.5)
    L = _box(radii, 0.72)  # above random close packing of equal spheres
    with pytest.raises(
        JammingError,
        match=r"dense packing stopped at solid fraction 0\.\d+ of "
        r"0\.7200 requested .*no radii were changed",
    ):
        pack_spheres(radii, L, boundary="periodic", algorithm="dense", max_sweeps=1500)
    p = pack_spheres(
        radii, L, boundary="periodic", algorithm="dense", max_sweeps=1500, on_jam="stop"
    )
    assert p.jammed and p.jam["criterion"] == "dense_stalled"
    assert p.packing_fraction < 0.72 and verify_packing(p.positions, p.radii, L, "periodic").ok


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
            d, _ = cKDTree(p.positions, boxsize=L).query(p.positions, k=2)
            vals.append(d[:, 1].mean())
        nn[alg] = np.mean(vals)
    assert nn["dense"] == pytest.approx(nn["rsa"], rel=0.04)
