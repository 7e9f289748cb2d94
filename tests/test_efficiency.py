"""Optimisation of PC efficiency: the analytic screen against brute force and simulation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cempack.config import OptimizePCSpec
from cempack.errors import CempackError
from cempack.mix.materials import Mix
from cempack.simulation.population import build_population
from cempack.simulation.spacing import poisson_mean_knn_distance
from cempack.strength.efficiency import (
    optimize_pc,
    pc_number_per_volume,
    predicted_spacing,
    strength_relation,
)

from .conftest import EXAMPLES

MATS = [
    {"material": str(EXAMPLES / "materials" / f"{m}.toml")}
    for m in ("cem_i_52_5_r", "ksm_minerals_conf", "quartz_flour_w3")
]


def test_pc_number_matches_the_population(paper_materials):
    pc = paper_materials[0]
    pop = build_population(Mix([pc], [1.0]), 0.7, d_min=6.0, box_edge=300.0, d_max=100.0)
    c = pc_number_per_volume(pc, 6.0)
    assert pop.n == pytest.approx(c * 0.7 * 300.0**3, rel=1e-3)
    # predicted spacing is the Poisson baseline at that number density
    n = c * 0.7 * 0.25
    assert float(predicted_spacing(0.7 * 0.25, c)) == pytest.approx(
        poisson_mean_knn_distance(n, 100)
    )


def test_least_pc_against_brute_force(paper_materials):
    spec = OptimizePCSpec(materials=MATS, target_strength_mpa=61.0, step=0.05, verify=0)
    mats = [paper_materials[0], paper_materials[2], paper_materials[4]]
    opt = optimize_pc(spec, mats)
    rel = strength_relation(mats[0])
    c = pc_number_per_volume(mats[0], 6.0)
    ev = Mix(mats, [1 / 3] * 3).evaluator()
    best_pc = None
    for f0 in np.arange(0, 1.0001, 0.05):
        for f1 in np.arange(0, 1.0001 - f0, 0.05):
            f = np.array([f0, f1, 1 - f0 - f1])
            if f0 == 0 or f[2] < -1e-9:
                continue
            phi = ev.evaluate(np.clip(f, 0, 1)[None, :], 9.0)[1][0]
            s = float(predicted_spacing(phi * f0, c))
            if rel.intercept + rel.slope * s >= 61.0 and (best_pc is None or f0 < best_pc - 1e-9):
                best_pc = f0
    assert opt.pc_fraction == pytest.approx(best_pc)
    assert opt.predicted_strength_mpa >= 61.0
    assert opt.candidates[0]["pc_fraction"] == opt.pc_fraction


def test_spacing_target_and_errors(paper_materials):
    mats = [paper_materials[0], paper_materials[2], paper_materials[4]]
    opt = optimize_pc(
        OptimizePCSpec(materials=MATS, max_spacing_um=40.0, step=0.05, verify=0), mats
    )
    assert opt.predicted_spacing_um <= 40.0 and opt.predicted_strength_mpa is None
    with pytest.raises(CempackError, match="no blend within the bounds meets the target"):
        optimize_pc(OptimizePCSpec(materials=MATS, max_spacing_um=1.0, step=0.05), mats)
    with pytest.raises(ValueError, match="give one target"):
        OptimizePCSpec(materials=MATS)


def _least_pc_config(tmp_path, verify_box_edge: float):
    """The shipped least-PC example with its materials found, one candidate verified by one
    seed in a box of ``verify_box_edge`` um."""
    cfg = tmp_path / "opt.toml"
    text = (EXAMPLES / "optimize_pc" / "least_pc_60mpa.toml").read_text()
    text = text.replace('"../materials/', f'"{EXAMPLES / "materials"}/')
    text = text.replace("verify_box_edge = 300.0", f"verify_box_edge = {verify_box_edge}")
    text = text.replace("verify_seeds = 2", "verify_seeds = 1").replace("verify = 2", "verify = 1")
    cfg.write_text(text)
    return cfg


def test_optimize_pc_cli_verifies_by_simulation(run_cli, tmp_path):
    cfg = _least_pc_config(tmp_path, verify_box_edge=160.0)
    code, out, err = run_cli("optimize-pc", cfg, "--out", tmp_path / "o", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["predicted_strength_mpa"] >= 60.0 and 0.1 <= d["pc_fraction"] <= 0.4
    v = d["verification"][0]
    assert v["seeds_ok"] == 1
    ratio = v["simulated_spacing_um"] / d["candidates"][0]["predicted_spacing_um"]
    assert 0.9 < ratio < 1.1
    assert d["rounds"] and d["rounds"][0]["ratio_to_baseline"] == 1.0


def test_strength_predictions_state_their_calibration_and_flag_extrapolation(paper_materials):
    from cempack.mix.materials import Material
    from cempack.strength.efficiency import calibration_range, extrapolation

    pc = paper_materials[0]
    cal = calibration_range(pc)
    # the paper's pastes: PC fractions 0.20-0.28 (Tables 2-3), strengths of Table 4
    assert cal["pc_fraction"] == [0.20, 0.28] and cal["cement"] == "CEM I 52.5 R"
    inside = {"pc_fraction": 0.24, "predicted_spacing_um": sum(cal["spacing_um"]) / 2}
    assert extrapolation(cal, inside, pc) == []
    outside = {"pc_fraction": 0.35, "predicted_spacing_um": cal["spacing_um"][0] * 0.8}
    reasons = extrapolation(cal, outside, pc)
    assert any("PC fraction 0.350" in r for r in reasons) and any("spacing" in r for r in reasons)
    other = Material("CEM II/A-LL", pc.density, "cement", pc.psd, beta=0.6)
    assert any("another cement" in r for r in extrapolation(cal, inside, other))
    assert "not known" in extrapolation({"data": "given"}, inside, pc)[0]


def test_a_failed_verification_says_why(run_cli, tmp_path):
    """optimize-pc said "simulation failed" without the reason (issue 25, item 14)."""
    # a box too small for 100 PC neighbours: every verification fails, for a reason
    cfg = _least_pc_config(tmp_path, verify_box_edge=50.0)
    code, out, err = run_cli("optimize-pc", cfg, "--out", tmp_path / "o")
    line = next(ln for ln in out.splitlines() if "simulation failed" in ln)
    assert "PC particles" in line and "k = 100" in line, out


def test_the_calibration_range_says_what_its_spacings_are(paper_materials):
    """One run printed "spacing 37.6-41.2 um", another "39.0-42.7 um", both called "the
    paper's seven pastes" (issue 25, item 17): the spacings are this run's predictions."""
    from cempack.strength.efficiency import calibration_range

    a = calibration_range(paper_materials[0])
    b = calibration_range(paper_materials[0], ratio=1.04)
    assert b["spacing_um"][0] == pytest.approx(1.04 * a["spacing_um"][0])  # linear in ratio
    assert "ratio 1.0000" in a["data"] and "ratio 1.0400" in b["data"]
    assert "as this run predicts them" in a["data"] and "d_min 6 um, k = 100" in a["data"]
