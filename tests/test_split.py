"""The split placement over Dask workers (issue 29, target 5; docs/placement.md, "Split over
Dask workers"): its subdomain kernel against the literal loop, the physical invariants by
independent code, the same packing on any number of workers, and the statistics of the
single-machine placement."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from cempack.errors import CempackError, JammingError
from cempack.simulation.packing import _split_kernels as SK
from cempack.simulation.packing import pack_rsa, pack_spheres, verify_packing
from cempack.simulation.packing.core import linked_grid
from cempack.simulation.packing.split import pack_split

from .naive import naive_window


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_ghost=st.integers(0, 12),
    n_new=st.integers(1, 25),
    lattice=st.booleans(),
)
def test_the_subdomain_kernel_is_the_literal_loop(seed, n_ghost, n_new, lattice):
    rng = np.random.default_rng(seed)
    L = 20.0
    gp = rng.uniform(0, L, (n_ghost, 3))
    gr = rng.uniform(0.5, 2.0, n_ghost)
    rad = np.sort(rng.uniform(0.3, 1.5, n_new))[::-1].copy()
    h = 0.5 if lattice else 0.0
    lo0 = rng.uniform(2, 6, 3)
    hi0 = lo0 + rng.uniform(3, 10, 3)
    lo = np.tile(lo0, (n_new, 1))
    hi = np.tile(hi0, (n_new, 1))
    if lattice:  # lattice indices
        lo, hi = np.ceil(lo / h), np.floor(hi / h)
    state = np.random.SeedSequence(seed).generate_state(1, dtype=np.uint64)
    want = naive_window(gp, gr, rad, lo, hi, h, state.copy(), 200)
    pos = np.concatenate([gp, np.zeros((n_new, 3))])
    allr = np.concatenate([gr, rad])
    grid = linked_grid(float(allr.max()), float(allr.min()), L, allr.size)
    SK.register(pos, allr, n_ghost, grid)
    placed, _ = SK.place_in_window(pos, allr, n_ghost, lo, hi, h, grid, L, state.copy(), 200)
    assert placed == sum(w is not None for w in want)
    for q, w in enumerate(want):
        got = pos[n_ghost + q]
        if w is None:
            assert np.isnan(got).all()
        else:
            np.testing.assert_array_equal(got, w)


def _radii(seed=1, n=3000):
    rng = np.random.default_rng(seed)
    return np.concatenate([np.full(40, 5.0), rng.uniform(1.5, 3.5, n)])


def test_a_split_packing_is_complete_and_exact():
    r = _radii()
    pk = pack_split(r, 100.0, parts=2, seed=3, scheduler="serial")
    assert pk.n == r.size and not pk.jammed
    assert sorted(pk.index.tolist()) == list(range(r.size))  # every sphere, once
    np.testing.assert_array_equal(pk.radii, r[pk.index])
    chk = verify_packing(pk.positions, pk.radii, pk.box_edge, pk.boundary)
    assert chk.n_overlapping_pairs == 0 and chk.ok
    assert pk.packing_fraction == pytest.approx((4 / 3 * np.pi * r**3).sum() / 100.0**3)
    # spheres do cross the faces between subdomains (the ghosts are what keeps them apart)
    x = pk.positions
    crosses = np.abs(x - 50.0) < pk.radii[:, None]
    assert crosses.any(axis=1).sum() > 50


def test_on_a_lattice_every_centre_is_a_lattice_point():
    r = _radii(n=1500)
    pk = pack_split(r, 100.0, parts=3, seed=0, scheduler="serial", resolution=1.0)
    assert pk.n == r.size
    np.testing.assert_array_equal(pk.positions, np.round(pk.positions))
    chk = verify_packing(pk.positions, pk.radii, pk.box_edge, pk.boundary)
    assert chk.ok


def test_the_same_seed_gives_the_same_packing_on_a_local_cluster():
    r = _radii(n=1200)
    serial = pack_split(r, 100.0, parts=2, seed=5, scheduler="serial")
    on_three = pack_split(r, 100.0, parts=2, seed=5, scheduler="local", workers=3)
    assert on_three.stats["scheduler"] == "local"
    np.testing.assert_array_equal(serial.positions, on_three.positions)
    np.testing.assert_array_equal(serial.index, on_three.index)
    other = pack_split(r, 100.0, parts=2, seed=6, scheduler="serial")
    assert not np.array_equal(serial.positions, other.positions)


def _measures(pk):
    t = cKDTree(pk.positions)
    d, j = t.query(pk.positions, k=2)
    gap = d[:, 1] - pk.radii - pk.radii[j[:, 1]]
    return d[:, 1].mean(), (gap < 0.05).mean(), np.mean(pk.positions[:, 0] < 5.0)


def test_it_matches_the_single_machine_placement_statistically():
    # solid fraction 0.36: nearest-neighbour distance, near contacts and the layer at a wall
    rng = np.random.default_rng(1)
    r = np.concatenate([np.full(60, 6.0), rng.uniform(1.5, 4.0, 5500)])
    a = np.array([_measures(pack_rsa(r, 120.0, seed=s)) for s in range(6)])
    b = np.array(
        [_measures(pack_split(r, 120.0, parts=2, seed=s, scheduler="serial")) for s in range(6)]
    )
    se = np.sqrt(a.var(axis=0, ddof=1) / 6 + b.var(axis=0, ddof=1) / 6)
    assert np.all(np.abs(a.mean(axis=0) - b.mean(axis=0)) < 4 * se), (a.mean(0), b.mean(0), se)


def test_more_than_fits_jams_and_says_so():
    r = np.full(3000, 3.0)  # solid fraction 0.34 of equal spheres: beyond what blind draws reach
    with pytest.raises(JammingError, match="split placement jammed"):
        pack_split(r, 60.0, parts=2, seed=0, scheduler="serial", max_attempts=300)
    pk = pack_split(r, 60.0, parts=2, seed=0, scheduler="serial", max_attempts=300, on_jam="stop")
    assert pk.jammed and 0 < pk.n < r.size and pk.jam["criterion"] == "max_attempts"
    assert verify_packing(pk.positions, pk.radii, pk.box_edge, pk.boundary).ok


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"parts": 3}, "smaller than the largest diameter"),
        ({"parts": 1}, "parts must be at least 2"),
        ({"boundary": "periodic"}, "not a periodic one"),
        ({"scheduler": "udp://x"}, "scheduler must be"),
    ],
)
def test_bad_settings_are_refused_with_one_sentence(kwargs, words):
    with pytest.raises(CempackError, match=words):
        pack_split([10.0, 2.0], 50.0, **{"scheduler": "serial", **kwargs})


def test_it_is_an_algorithm_of_the_registry():
    r = _radii(n=500)
    pk = pack_spheres(r, 100.0, algorithm="split", seed=2, parts=2, scheduler="serial")
    assert pk.stats["algorithm"] == "split" and pk.n == r.size
    with pytest.raises(CempackError, match="parts"):
        pack_spheres(r, 100.0, algorithm="split", parts=0, scheduler="serial")


def test_a_config_runs_it_through_the_cli(run_cli, tmp_path):
    import json

    from .test_hostile import small_config

    cfg = small_config(tmp_path, algorithm="split", resolution=1.0)
    with cfg.open("a") as f:
        f.write('[pack.options]\nparts = 2\nscheduler = "serial"\n')
    code, out, err = run_cli("pack", cfg, "--out", tmp_path / "o", "--json")
    assert code == 0, err
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["algorithm"] == "split"
    from cempack.simulation.folder import read_packing_folder

    f = read_packing_folder(tmp_path / "o")  # checks the files against the summary
    assert f.radii.size == summary["n_placed"] == summary["n_requested"] > 300
    assert verify_packing(f.positions, f.radii, 120.0, "walls").ok
    np.testing.assert_array_equal(f.positions, np.round(f.positions))  # the 1 um lattice
    bad = small_config(tmp_path, name="bad.toml", algorithm="split")
    with bad.open("a") as f:
        f.write('[pack.options]\nparts = 5\nscheduler = "serial"\n')
    code, _, err = run_cli("pack", bad, "--out", tmp_path / "b")
    assert code != 0 and "smaller than the largest diameter" in err and "Traceback" not in err
