"""``cempack pack``: config -> particles.parquet, summary.json, particles.vtu."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cempack.io import load_pack_config, read_particles
from cempack.simulation.packing import verify_packing

from .conftest import EXAMPLES

SMALL = """
[pack]
packing_density = 0.75
d_min = 8.0
d_max = 60.0
box_edge = 150.0
boundary = "{boundary}"
seed = 4

[mix]
name = "small"
[[mix.components]]
material = "{mat}/cem_i_52_5_r.toml"
fraction = 0.3
[[mix.components]]
material = "{mat}/quartz_flour_w3.toml"
fraction = 0.7
"""


@pytest.fixture
def small_config(tmp_path):
    def make(boundary="walls"):
        p = tmp_path / f"small_{boundary}.toml"
        p.write_text(SMALL.format(boundary=boundary, mat=EXAMPLES / "materials"))
        return p

    return make


@pytest.mark.parametrize("boundary", ["walls", "periodic"])
def test_pack_writes_consistent_outputs(run_cli, small_config, tmp_path, boundary):
    out = tmp_path / "out"
    code, stdout, err = run_cli(
        "pack", small_config(boundary), "--out", out, "--vtu", "--csv", "--json"
    )
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    parts = read_particles(out / "particles.parquet")
    # the summary agrees with the particle file
    assert summary["n_placed"] == parts["radii"].size == summary["n_requested"]
    vol = 4 / 3 * np.pi * parts["radii"] ** 3
    assert summary["realised_solid_fraction"] == pytest.approx(vol.sum() / 150.0**3)
    for m in summary["materials"]:
        sel = parts["material"] == m["material"]
        assert sel.sum() == m["n_placed"] == m["n_requested"]
        assert np.all(parts["is_pc"][sel] == m["is_pc"])
        assert m["realised_placed_fraction"] == pytest.approx(vol[sel].sum() / 150.0**3)
    # what a result records
    for key in (
        "box_edge_um",
        "boundary",
        "d_min_um",
        "d_max_um",
        "seed",
        "attempts",
        "timings_s",
        "versions",
        "config",
    ):
        assert key in summary
    assert summary["boundary"] == boundary and summary["config"]["pack"]["seed"] == 4
    assert verify_packing(parts["positions"], parts["radii"], 150.0, boundary).ok
    assert (out / "particles.vtu").stat().st_size > 1000
    # the CSV holds the same particles (to the 1e-6 um it is written with)
    csv_parts = read_particles(out / "particles.csv")
    np.testing.assert_allclose(csv_parts["positions"], parts["positions"], atol=1e-6)
    np.testing.assert_allclose(csv_parts["radii"], parts["radii"], atol=1e-6)
    np.testing.assert_array_equal(csv_parts["material"], parts["material"])
    np.testing.assert_array_equal(csv_parts["is_pc"], parts["is_pc"])


def test_seed_option_overrides_and_reproduces(run_cli, small_config, tmp_path):
    cfg = small_config()
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        code, _, err = run_cli("pack", cfg, "--out", tmp_path / name, "--seed", seed, "--json")
        assert code == 0, err
    a, b, c = (read_particles(tmp_path / n / "particles.parquet") for n in "abc")
    np.testing.assert_array_equal(a["positions"], b["positions"])
    np.testing.assert_array_equal(a["material"], b["material"])
    assert not np.array_equal(a["positions"], c["positions"])


def test_labels_follow_the_population(small_config):
    from cempack.workflows.pipeline import pack_options, run_pack

    spec, mix, _ = load_pack_config(small_config())
    run = run_pack(mix, **pack_options(spec))
    cls = run.population.class_index[run.packing.index]
    for k in range(run.population.counts.shape[0]):
        got = np.bincount(run.material[cls == k], minlength=2)
        np.testing.assert_array_equal(got, run.population.counts[k])


def test_pack_config_errors(run_cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[pack]\npacking_density = 1.2\nmix = "x.toml"\n')
    code, _, err = run_cli("pack", bad, "--out", tmp_path / "o")
    assert code == 2 and "pack.packing_density" in err and "Traceback" not in err
    bad.write_text("[pack]\npacking_density = 0.7\n")
    code, _, err = run_cli("pack", bad, "--out", tmp_path / "o")
    assert code == 2 and "either as pack.mix" in err


def test_paper_configs_match_the_paper(paper_materials):
    from cempack.workflows.paper import paper_mix, paper_pack_toml, paper_pastes

    for p in paper_pastes():
        spec, mix, _ = load_pack_config(EXAMPLES / "paper" / f"{p.mix}.toml")
        # PD from Table 4, PC fraction from Tables 2-3, the paper's d_min and lattice
        assert spec.packing_density == p.pd_exp and mix.pc_fraction == pytest.approx(p.pc_fraction)
        assert spec.d_min == 6.0 and spec.boundary == "walls" and spec.resolution == 1.0
        # the filler blend is the CPM's densest at that PC fraction (paper_mix)
        ref = paper_mix(p, paper_materials)
        assert dict(zip([m.name for m in mix.materials], mix.fractions, strict=True)) == dict(
            zip([m.name for m in ref.materials], ref.fractions, strict=True)
        )
        # and the shipped file is what paper_pack_toml writes for it
        assert (EXAMPLES / "paper" / f"{p.mix}.toml").read_text() == paper_pack_toml(p, ref)


def test_run_writes_everything_and_spacing_matches_the_file(run_cli, small_config, tmp_path):
    from cempack.simulation.spacing import knn_spacing

    out = tmp_path / "run"
    code, stdout, err = run_cli("run", small_config(), "--out", out, "--k", "20", "--json")
    assert code == 0, err
    for name in ("particles.parquet", "summary.json", "spacing_histogram.png", "cross_section.png"):
        assert (out / name).stat().st_size > 100
    summary = json.loads((out / "summary.json").read_text())
    parts = read_particles(out / "particles.parquet")
    assert summary["n_placed"] == parts["radii"].size
    # the spacing section is the k-NN spacing of the PC particles in the file
    pc = parts["positions"][parts["is_pc"]]
    ref = knn_spacing(pc, 20, box_edge=150.0)
    sp = summary["spacing"]
    assert sp["n_particles"] == pc.shape[0] and sp["k"] == 20
    assert sp["mean_um"] == pytest.approx(ref.mean) and sp["std_um"] == pytest.approx(ref.std)
    assert sp["guarded"]["mean_um"] == pytest.approx(ref.guarded["mean_um"])
    assert sum(c["n_particles"] for c in sp["per_class"]) == pc.shape[0]
    # cempack spacing on the folder recomputes the same numbers (k given again)
    code, stdout, err = run_cli("spacing", out, "--k", "20", "--json")
    assert code == 0, err
    assert json.loads(stdout)["mean_um"] == pytest.approx(ref.mean)


def test_python_run_api(small_config):
    import cempack

    res = cempack.run(small_config("periodic"), k=15)
    assert res.spacing.k == 15 and res.spacing.boundary == "periodic"
    assert res.spacing.guarded is None  # a periodic box needs no guard zone
    assert res.summary["spacing"]["ratio_to_baseline"] == pytest.approx(
        res.spacing.mean / res.spacing.baseline
    )
    assert res.files == {}


NARROW = """
[material]
name = "{name}"
density = 3.1
role = "{role}"
[material.packing]
beta = 0.6
[material.psd]
sizes = [20.0, 25.0]
passing = [0.0, 100.0]
"""


def test_run_refuses_spacing_of_a_jammed_packing(run_cli, tmp_path):
    # nearly equal spheres at a solid fraction of 0.7 cannot be placed at random (RSA ~0.38)
    for name, role in (("pc", "cement"), ("filler", "inert")):
        (tmp_path / f"{name}.toml").write_text(NARROW.format(name=name, role=role))
    cfg = tmp_path / "dense.toml"
    cfg.write_text("""
[pack]
packing_density = 0.7
d_min = 20.0
box_edge = 150.0
on_jam = "stop"
[mix]
[[mix.components]]
material = "pc.toml"
fraction = 0.5
[[mix.components]]
material = "filler.toml"
fraction = 0.5
""")
    code, _, err = run_cli("run", cfg, "--out", tmp_path / "o", "--k", "5")
    assert code == 2 and "not reported from an incomplete packing" in err
    code, out, err = run_cli("pack", cfg, "--out", tmp_path / "p", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["jammed"] and d["n_placed"] < d["n_requested"]
    assert d["jam"]["criterion"] == "no_room" and 0.3 < d["realised_solid_fraction"] < 0.45


@pytest.mark.parametrize("algorithm", ["dense", "auto"])
def test_pack_config_selects_the_dense_algorithm(run_cli, small_config, tmp_path, algorithm):
    cfg = small_config()
    cfg.write_text(cfg.read_text().replace("seed = 4", f'seed = 4\nalgorithm = "{algorithm}"'))
    out = tmp_path / "out"
    code, stdout, err = run_cli("pack", cfg, "--out", out)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    parts = read_particles(out / "particles.parquet")
    assert summary["config"]["pack"]["algorithm"] == algorithm
    assert summary["algorithm"].startswith(algorithm)  # "auto (rsa only)" if RSA sufficed
    assert summary["n_placed"] == parts["radii"].size == summary["n_requested"]
    assert verify_packing(parts["positions"], parts["radii"], 150.0, "walls").ok
    assert algorithm in stdout
