"""Relaxation at fixed density (hard-sphere Monte Carlo): the kernel against its twin, and
the structure it reaches against equilibrium hard spheres (independent counts, scipy)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cempack.errors import CempackError
from cempack.simulation.packing import _relax_kernels as RK
from cempack.simulation.packing import contact_network, pack_spheres, relax_sweeps, verify_packing
from cempack.simulation.packing._locality import insert
from cempack.simulation.packing.core import linked_grid, seed_state

from .naive import naive_mc_moves


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_moves_match_the_one_by_one_twin(periodic, seed):
    rng = np.random.default_rng(seed)
    radii = rng.uniform(0.3, 1.0, 40)
    L = 9.0
    p = pack_spheres(radii, L, boundary="periodic" if periodic else "walls", seed=seed)
    pos, rad = p.positions.copy(), p.radii.copy()
    steps = rng.uniform(0.05, 0.6, rad.size)
    state = seed_state(seed + 7)
    want, acc = naive_mc_moves(
        pos.tolist(), rad.tolist(), L, periodic, steps.tolist(), 600, int(state[0])
    )
    grid = linked_grid(rad.max(), rad.min(), L, rad.size)
    for j in range(rad.size):
        insert(j, pos, rad, grid)
    counts = np.zeros(2, dtype=np.int64)
    RK.mc_moves(pos, rad, grid, steps, L, periodic, 600, state, counts)
    np.testing.assert_array_equal(pos, np.array(want))
    assert counts[0] == 600 and counts[1] == acc and 0 < acc < 600


def _dense(phi, seed, n=1000):
    radii = np.full(n, 0.5)
    L = float((np.sum(4 / 3 * np.pi * radii**3) / phi) ** (1 / 3))
    return pack_spheres(radii, L, boundary="periodic", algorithm="dense", seed=seed), L


@pytest.mark.parametrize(
    ("phi", "near", "nn"),
    # equilibrium hard spheres: near-contact (within 1 %) about 16 % and 40 % of spheres,
    # mean nearest-neighbour distance 1.050 and 1.019 diameters (Torquato, Lu and Rubinstein,
    # Phys. Rev. A 41, 2059, 1990)
    [(0.30, 0.16, 1.050), (0.45, 0.40, 1.019)],
)
def test_relaxation_brings_dense_packings_to_hard_sphere_structure(phi, near, nn):
    p, L = _dense(phi, seed=2)
    before = contact_network(p.positions, p.radii, L, "periodic", gap=0.01).near_contact_fraction
    assert before > near + 0.25  # the dense algorithm leaves them contact-rich
    assert p.stats["near_contact_fraction"] == pytest.approx(before)
    q = relax_sweeps(p, seed=2)
    assert verify_packing(q.positions, q.radii, L, "periodic").ok
    np.testing.assert_array_equal(q.radii, p.radii)
    after = contact_network(q.positions, q.radii, L, "periodic", gap=0.01).near_contact_fraction
    assert after == pytest.approx(near, abs=0.06)
    assert q.stats["relaxation"]["near_contact_after"] == pytest.approx(after)
    d, _ = cKDTree(q.positions, boxsize=L).query(q.positions, k=2)
    assert d[:, 1].mean() == pytest.approx(nn, abs=0.008)


def test_relaxation_is_reproducible_and_keeps_walls():
    radii = np.random.default_rng(0).uniform(0.4, 0.8, 300)
    L = float((np.sum(4 / 3 * np.pi * radii**3) / 0.35) ** (1 / 3))
    p = pack_spheres(radii, L, boundary="walls", algorithm="dense", seed=0)
    a = relax_sweeps(p, sweeps=40, seed=3)
    b = relax_sweeps(p, sweeps=40, seed=3)
    c = relax_sweeps(p, sweeps=40, seed=4)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)
    assert verify_packing(a.positions, a.radii, L, "walls").ok
    assert a.packing_fraction == pytest.approx(p.packing_fraction)


@pytest.mark.parametrize("kw", [{"sweeps": -1}, {"sweeps": 1.5}, {"seed": -2}, {"sweeps": True}])
def test_bad_relaxation_arguments(kw):
    p, _ = _dense(0.3, 0, n=50)
    with pytest.raises(CempackError):
        relax_sweeps(p, **kw)


def test_relax_sweeps_from_a_config_table(tmp_path):
    from cempack.io import load_pack_config
    from cempack.workflows.pipeline import pack_options, run_pack

    from .test_hostile import small_config

    cfg = small_config(tmp_path, algorithm="dense", packing_density=0.6, relax_sweeps=100)
    spec, mix, _ = load_pack_config(cfg)
    run = run_pack(mix, **pack_options(spec))
    rel = run.packing.stats["relaxation"]
    assert rel["sweeps"] == 100 and rel["near_contact_after"] < rel["near_contact_before"]
    assert verify_packing(run.packing.positions, run.packing.radii, 120.0, "walls").ok
    assert run.summary()["attempts"]["relaxation"]["sweeps"] == 100
