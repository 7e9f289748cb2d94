"""``cempack pack``: config -> particles.parquet, summary.json, particles.vtu."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cempack.io import load_pack_config, read_particles
from cempack.packing import verify_packing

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
    code, stdout, err = run_cli("pack", small_config(boundary), "--out", out, "--vtu", "--json")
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
    from cempack.pipeline import run_pack

    spec, mix, _ = load_pack_config(small_config())
    run = run_pack(spec, mix)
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
    from cempack.paper import paper_mix, paper_pastes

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
