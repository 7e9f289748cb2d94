"""Aggregate inclusions in the packing and the profiles around them (issue 28 items 3-5;
docs/spacing.md, "Profiles around an aggregate")."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cempack.errors import CempackError
from cempack.simulation.packing import pack_spheres
from cempack.simulation.packing.verify import verify_packing
from cempack.simulation.spacing.profiles import inclusion_distance, inclusion_profiles

from .naive import naive_nearest_neighbour_distances, naive_pack
from .test_hostile import one_sentence, small_config


def _with_inclusion(path, *tables: str):
    """The config at ``path`` with ``[[pack.inclusions]]`` tables (TOML bodies) added."""
    text = path.read_text()
    extra = "".join(f"[[pack.inclusions]]\n{t}\n" for t in tables)
    path.write_text(text.replace("[mix]", extra + "[mix]", 1))
    return path


def _shell_count(points, inc, L, periodic, width=1.0):
    """Grains whose surface lies within ``width`` of the inclusion (own arithmetic)."""
    c = np.asarray([p[:3] for p in points], dtype=float)
    r = np.asarray([p[3] for p in points], dtype=float)
    d = c - inc[:3]
    if periodic:
        d -= L * np.round(d / L)
    return int(np.sum(np.sqrt((d**2).sum(axis=1)) - r - inc[3] < width))


# ---------------------------------------------------------------------- placement
@pytest.mark.parametrize("resolution", [None, 1.0])
@pytest.mark.parametrize("boundary", ["walls", "periodic"])
def test_grains_never_overlap_the_inclusions(boundary, resolution):
    rng = np.random.default_rng(1)
    r = np.concatenate([np.full(60, 5.0), rng.uniform(1.0, 3.0, 1500)])
    inc = np.array([[60.0, 60.0, 60.0, 30.0], [130.0, 140.0, 50.0, 20.0]])
    p = pack_spheres(r, 200.0, boundary=boundary, seed=4, inclusions=inc, resolution=resolution)
    assert p.n == r.size and not p.jammed
    np.testing.assert_array_equal(p.inclusions, inc)
    # the independent check (cKDTree), with the inclusions as spheres among the grains
    check = verify_packing(p.positions, p.radii, 200.0, boundary, inclusions=inc)
    assert check.ok, check
    gap = inclusion_distance(p.positions, inc, 200.0, boundary == "periodic") - p.radii
    assert gap.min() >= -1e-9
    # the paste fraction is over the volume the inclusions leave
    v_paste = 200.0**3 - np.sum(4 / 3 * np.pi * inc[:, 3] ** 3)
    assert p.packing_fraction == pytest.approx(np.sum(4 / 3 * np.pi * r**3) / v_paste)
    q = pack_spheres(r, 200.0, boundary=boundary, seed=4, inclusions=inc, resolution=resolution)
    np.testing.assert_array_equal(p.positions, q.positions)  # same seed, same packing


def test_a_grain_overlapping_an_inclusion_is_found_by_the_check():
    inc = np.array([[50.0, 50.0, 50.0, 20.0]])
    bad = verify_packing([[50.0, 50.0, 72.0]], [3.0], 100.0, inclusions=inc)
    assert bad.n_overlapping_pairs == 1 and bad.max_overlap_um == pytest.approx(1.0)
    assert verify_packing([[50.0, 50.0, 74.0]], [3.0], 100.0, inclusions=inc).ok


@pytest.mark.parametrize("tracked", [False, True])
def test_placement_around_an_inclusion_matches_the_papers_algorithm(monkeypatch, tracked):
    # the grains around a fixed sphere: the kernel (blind draws, or free-region sampling
    # from the first failed draw) against the literal loop of tests/naive.py, which takes
    # the inclusion as placed: mean nearest-neighbour distance and grains touching it
    from cempack.simulation.packing import rsa

    if tracked:
        monkeypatch.setattr(rsa, "SWITCH_FAILS", 1)
    rng = np.random.default_rng(3)
    radii = np.concatenate([np.full(6, 2.5), np.full(50, 1.2), rng.uniform(0.5, 0.9, 70)])
    L, inc = 20.0, np.array([10.0, 10.0, 10.0, 4.0])
    fast, slow, tracked_attempts = [], [], 0
    for s in range(12):
        p = pack_spheres(radii, L, seed=100 + s, inclusions=inc[None])
        tracked_attempts += p.stats["tracked_attempts"]
        pts = [(*c, rr) for c, rr in zip(p.positions.tolist(), p.radii, strict=True)]
        fast.append((np.mean(naive_nearest_neighbour_distances(p.positions.tolist())),
                     _shell_count(pts, inc, L, False)))  # fmt: skip
        q = naive_pack(radii.tolist(), L, seed=200 + s, inclusions=[inc.tolist()])
        assert len(q) == radii.size
        slow.append((np.mean(naive_nearest_neighbour_distances([c[:3] for c in q])),
                     _shell_count(q, inc, L, False)))  # fmt: skip
    if tracked:
        assert tracked_attempts > 12 * radii.size // 2
    fast, slow = np.array(fast), np.array(slow)
    for k in range(2):
        se = np.sqrt(fast[:, k].var(ddof=1) / 12 + slow[:, k].var(ddof=1) / 12)
        assert abs(fast[:, k].mean() - slow[:, k].mean()) < 4 * se + 1e-3


@pytest.mark.parametrize(
    ("inc", "words"),
    [
        ([[50, 50, 50, 2.0]], "at least as large as every grain"),
        ([[10, 50, 50, 20.0]], "does not lie inside"),
        ([[40, 50, 50, 15.0], [60, 50, 50, 15.0]], "inclusions 1 and 2 overlap"),
        ([[50, 50, 50, np.nan]], "finite"),
        ([[50, 50, 50]], "rows (x, y, z, r)"),
    ],
)
def test_bad_inclusions_are_named(inc, words):
    with pytest.raises(CempackError) as e:
        pack_spheres(np.full(10, 3.0), 100.0, inclusions=np.array(inc, dtype=float))
    assert words in str(e.value)


def test_only_algorithms_that_take_inclusions_get_them():
    with pytest.raises(CempackError, match="cannot pack around inclusions"):
        pack_spheres(np.full(10, 3.0), 100.0, algorithm="dense", inclusions=[[50, 50, 50, 20.0]])


# ---------------------------------------------------------------------- population
def test_the_paste_fills_the_volume_the_inclusions_leave():
    from cempack.simulation.pack_label_measure import PackOptions, simulate
    from cempack.workflows.paper import paper_mix, paper_pastes

    p = paper_pastes()[0]
    base = PackOptions(0.6, box_edge=200.0, d_max=60.0, seed=1)
    with_inc = PackOptions(0.6, box_edge=200.0, d_max=60.0, seed=1,
                           inclusions=({"diameter": 100.0, "centre": None},))  # fmt: skip
    a, b = simulate(paper_mix(p), base), simulate(paper_mix(p), with_inc)
    # target volumes scale with L^3 - pi/6 d^3 (closed form), the centre is the box's
    share = (200.0**3 - np.pi / 6 * 100.0**3) / 200.0**3
    np.testing.assert_allclose(b.population.target_volume, share * a.population.target_volume)
    np.testing.assert_array_equal(b.packing.inclusions, [[100.0, 100.0, 100.0, 50.0]])
    assert b.packing.packing_fraction == pytest.approx(b.population.realised_fraction)


# ---------------------------------------------------------------------- profiles
def test_profiles_around_a_phantom_inclusion_are_flat():
    # no inclusion in the packing: the profiles around a phantom sphere must be flat, every
    # slab within 4 standard errors of the bulk (a periodic hard-sphere fluid, one size)
    L = 60.0
    p = pack_spheres(np.full(4000, 1.0), L, boundary="periodic", seed=2)
    pc = np.random.default_rng(0).random(p.n) < 0.4
    phantom = [[30.0, 30.0, 30.0, 10.0]]
    prof = inclusion_profiles(p.positions, p.radii, pc, phantom, L, periodic=True, bin_um=2.0,
                              depth_um=10.0, n_points=200_000)  # fmt: skip
    phi = np.asarray(prof.solid_fraction)
    assert np.all(
        np.abs(phi - prof.bulk["solid_fraction"]) < 4 * np.asarray(prof.solid_fraction_err) + 0.01
    )
    dens, err = np.asarray(prof.pc_number_density), np.asarray(prof.pc_number_density_err)
    assert np.all(np.abs(dens - prof.bulk["pc_number_density"]) < 4 * err + 1e-4)
    # the plot draws each profile over its bulk value, at the slab centres
    lines = {ln.get_label(): ln for ln in prof.plot().get_lines()}
    np.testing.assert_allclose(lines["solid fraction"].get_xdata(), np.asarray(prof.t_um) + 1.0)
    np.testing.assert_allclose(lines["solid fraction"].get_ydata(),
                               phi / prof.bulk["solid_fraction"])  # fmt: skip


def test_profiles_around_a_large_sphere_agree_with_an_independent_count(tmp_path):
    # the paste around one large grain: the first-layer density and the PC profiles from
    # the particle file itself, with cKDTree and our own binning
    from cempack.simulation.pack_label_measure import PackOptions, simulate
    from cempack.workflows.paper import paper_mix, paper_pastes

    grain = {"diameter": 100.0, "centre": [120.0, 120.0, 120.0]}
    opts = PackOptions(0.6, box_edge=240.0, d_max=60.0, seed=3, boundary="periodic",
                       inclusions=(grain,))  # fmt: skip
    sim = simulate(paper_mix(paper_pastes()[0]), opts)
    pk, pc = sim.packing, sim.is_pc
    L, (cx, cy, cz, R) = pk.box_edge, pk.inclusions[0]
    prof = inclusion_profiles(pk.positions, pk.radii, pc, pk.inclusions, L, periodic=True,
                              bin_um=4.0, depth_um=24.0, n_points=300_000, seed=5)  # fmt: skip
    tree = cKDTree(pk.positions, boxsize=L)
    near = tree.query_ball_point([cx, cy, cz], R + 24.0 + pk.radii.max())
    d = np.linalg.norm((pk.positions[near] - [cx, cy, cz] + L / 2) % L - L / 2, axis=1)
    gap = d - pk.radii[near] - R
    first = gap < 4.0
    assert prof.first_layer["n_first_layer"] == int(first.sum())
    area = 4 * np.pi * R**2
    assert prof.first_layer["grains_per_1000um2"] == pytest.approx(1e3 * first.sum() / area)
    assert prof.first_layer["pc_number_share"] == pytest.approx(pc[near][first].mean())
    # PC centre number density per shell, our own bins and shell volumes
    t = d - R
    for k, a in enumerate(np.arange(0.0, 24.0, 4.0)):
        sel = (t >= a) & (t < a + 4.0)
        vol = 4 / 3 * np.pi * ((R + a + 4.0) ** 3 - (R + a) ** 3)
        assert prof.pc_number_density[k] == pytest.approx(np.sum(pc[near][sel]) / vol)
        assert prof.number_density[k] == pytest.approx(sel.sum() / vol)
    # the PC volume fraction per shell against points on our own sampling (a regular
    # grid of points), each marked when it lies in a PC grain: a cKDTree of the points
    # asked once per PC grain near the shell for the points within the grain's radius
    g = np.arange(cx - R - 24, cx + R + 24, 1.3)
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    tp = np.linalg.norm(pts - [cx, cy, cz], axis=1) - R
    pts, tp = pts[(tp >= 0) & (tp < 24.0)], tp[(tp >= 0) & (tp < 24.0)]
    grains = np.asarray(near)[pc[near]]
    inside = cKDTree(pts % L, boxsize=L).query_ball_point(pk.positions[grains], pk.radii[grains])
    in_pc = np.zeros(len(pts), bool)
    in_pc[np.concatenate([np.asarray(js, dtype=int) for js in inside] + [np.zeros(0, int)])] = True
    for k, a in enumerate(np.arange(0.0, 24.0, 4.0)):
        sel = (tp >= a) & (tp < a + 4.0)
        ours = in_pc[sel].mean()
        se = np.sqrt(ours * (1 - ours) / sel.sum()) + np.sqrt(ours * (1 - ours) / 5e4)
        assert abs(prof.pc_volume_fraction[k] - ours) < 5 * se + 0.01


# ---------------------------------------------------------------------- through the CLI
def test_cempack_itz_packs_around_an_aggregate_and_reports_the_seeds(run_cli, tmp_path):
    cfg = _with_inclusion(small_config(tmp_path, boundary="periodic", d_max=30.0),
                          "diameter = 50.0")  # fmt: skip
    out = tmp_path / "itz"
    code, text, err = run_cli("itz", cfg, "--out", out, "--seeds", "3", "--bin-um", "3")
    assert code == 0, err
    assert "ITZ width" in text and "first layer" in text
    rec = json.loads((out / "itz.json").read_text())
    assert rec["seeds"] == [0, 1, 2] and len(rec["profiles"]) == 3
    assert rec["inclusions_um"] == [[60.0, 60.0, 60.0, 25.0]]
    w = rec["itz_width_um"]["solid_fraction"]
    assert set(w) == {"mean", "sd", "n_finite"}
    for name in ("itz_profiles.csv", "itz_profiles.png", "itz_section.png"):
        assert (out / name).stat().st_size > 0
    # the seeds differ, so do their profiles
    a, b = (rec["profiles"][i]["solid_fraction"] for i in (0, 1))
    assert a != b


def test_cempack_itz_adds_one_aggregate_or_says_there_is_none(run_cli, tmp_path):
    cfg = small_config(tmp_path, boundary="periodic", d_max=30.0)
    msg = one_sentence(*run_cli("itz", cfg, "--out", tmp_path / "o", "--seeds", "1")[::2])
    assert "[[pack.inclusions]]" in msg and "--diameter" in msg
    code, _, err = run_cli("itz", cfg, "--out", tmp_path / "o", "--seeds", "1",
                           "--diameter", "40")  # fmt: skip
    assert code == 0, err
    rec = json.loads((tmp_path / "o" / "itz.json").read_text())
    assert rec["inclusions_um"] == [[60.0, 60.0, 60.0, 20.0]]


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ("diameter = 4.0", "at least as large as every grain"),
        ("diameter = 70.0\ncentre = [5.0, 60.0, 60.0]", "does not lie inside"),
        ("diameter = 70.0\ncentre = [5.0, 60.0]", "centre"),
        ("diameter = -3.0", "diameter"),
    ],
)
def test_a_bad_inclusion_is_one_sentence(run_cli, tmp_path, table, words):
    cfg = _with_inclusion(small_config(tmp_path), table)
    msg = one_sentence(*run_cli("pack", cfg, "--out", tmp_path / "p")[::2])
    assert words in msg


def test_a_packing_folder_keeps_its_inclusions(run_cli, tmp_path):
    from cempack.simulation.folder import read_packing_folder

    cfg = _with_inclusion(small_config(tmp_path), "diameter = 60.0")
    code, _, err = run_cli("pack", cfg, "--out", tmp_path / "p")
    assert code == 0, err
    f = read_packing_folder(tmp_path / "p")
    np.testing.assert_array_equal(f.inclusions, [[60.0, 60.0, 60.0, 30.0]])
    assert verify_packing(f.positions, f.radii, 120.0, inclusions=f.inclusions).ok
    # relaxation cannot move grains around an inclusion, and says so
    cfg2 = _with_inclusion(small_config(tmp_path, "r.toml", relax_sweeps=5), "diameter = 60.0")
    msg = one_sentence(*run_cli("pack", cfg2, "--out", tmp_path / "q")[::2])
    assert "relax_sweeps" in msg
