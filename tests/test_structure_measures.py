"""The structure measures of issue 28 (cempack.simulation.spacing.structure): on Poisson
spheres each equals its closed-form reference within its noise; a label arrangement that
is not random survives the label shuffle, a random one does not."""

from __future__ import annotations

import numpy as np
import pytest

from cempack.errors import CempackError
from cempack.simulation.spacing.structure import MEASURES, size_classes, structure_measures


def _poisson_spheres(seed, L=40.0, n=8000):
    rng = np.random.default_rng(seed)
    m = rng.poisson(n)
    x = rng.random((m, 3)) * L
    r = rng.choice([0.4, 0.8], size=m)
    pc = rng.random(m) < 0.4
    return x, r, pc, L


def test_on_poisson_spheres_every_measure_matches_its_closed_form():
    x, r, pc, L = _poisson_spheres(1)
    # 6 shuffles: with fewer, a 3-sd test on their spread raises false alarms often enough
    # that six measures would see one (docs/spacing.md)
    res = structure_measures(x, r, pc, L, periodic=True, n_points=30_000, shuffles=6)
    rows = {row["name"]: row for row in res.rows}
    assert set(rows) == {m.name for m in MEASURES}
    for name in ("pc_gap_mean_um", "pc_any_gap_mean_um", "contact_mean_um", "contact_pc_mean_um",
                 "pc_contacts_per_grain"):  # fmt: skip
        row = rows[name]
        assert row["excess"] == pytest.approx(0.0, abs=0.03 * abs(row["reference"]) + 0.02), row
    # labels drawn at random: no measure moves under the shuffle
    assert not any(row["survives_shuffle"] for row in res.rows)
    # per size class (0.8 then 0.4 um), the gaps equal their closed forms too, and the
    # classes hold every PC grain measured
    by = res.gaps_by_class
    assert [c["diameter_um"] for c in by] == [[1.6, 1.6], [0.8, 0.8]]
    assert sum(c["n"] for c in by) == res.n_pc
    for c in by:
        for key in ("pc_gap", "any_gap"):
            ref = c[f"{key}_poisson_um"]
            assert c[f"{key}_mean_um"] == pytest.approx(ref, abs=0.04 * abs(ref) + 0.02), c


def test_labels_placed_by_position_survive_the_shuffle():
    """The same spheres, PC where x < L/3: PC grains crowd each other, which the shuffle
    (labels re-drawn within each size class, anywhere) undoes."""
    x, r, _, L = _poisson_spheres(2)
    pc = x[:, 0] < L / 3
    res = structure_measures(x, r, pc, L, periodic=True, n_points=20_000, shuffles=4)
    rows = {row["name"]: row for row in res.rows}
    assert rows["pc_gap_mean_um"]["survives_shuffle"]
    assert rows["pc_gap_mean_um"]["value"] < rows["pc_gap_mean_um"]["shuffled_mean"]
    assert rows["contact_pc_mean_um"]["survives_shuffle"]
    near = rows["pc_contacts_per_grain"]
    assert near["survives_shuffle"] and near["value"] > near["shuffled_mean"]
    assert not rows["contact_mean_um"]["survives_shuffle"]  # no label in it
    cols, table = res.table()
    assert cols[0] == "measure" and len(table) == len(MEASURES)


def test_the_guard_keeps_grains_and_points_away_from_the_walls():
    x, r, pc, L = _poisson_spheres(3, L=30.0, n=3000)
    res = structure_measures(x, r, pc, L, guard_um=5.0, n_points=5000, shuffles=2)
    inside = np.all((x >= 5.0) & (x <= 25.0), axis=1)
    assert res.n_pc == int((pc & inside).sum()) and res.guard_um == 5.0


def test_size_classes_are_the_distinct_radii_or_bins_per_decade():
    assert size_classes([1.0, 2.0, 1.0]).tolist() == [0, 1, 0]
    many = np.geomspace(1, 100, 500)
    c = size_classes(many)
    assert c.min() == 0 and c.max() == 20


def test_bad_input_is_one_sentence():
    x, r, pc, L = _poisson_spheres(4, n=200)
    with pytest.raises(CempackError, match="at least 2 shuffles"):
        structure_measures(x, r, pc, L, shuffles=1)
    with pytest.raises(CempackError, match="at least two PC grains"):
        structure_measures(x, r, np.zeros_like(pc), L)
    with pytest.raises(CempackError, match="leaves nothing"):
        structure_measures(x, r, pc, L, guard_um=L)


def test_cempack_spacing_structure_reports_every_measure_and_keeps_it(run_cli, tmp_path):
    """Through the entry point: a small paste packing, then `spacing --structure`; the
    summary keeps the table and stays one unit with its manifest."""
    import json

    from tests.test_hostile import small_config

    cfg = small_config(tmp_path, box_edge=150.0, d_max=75.0)
    out = tmp_path / "p"
    code, _, err = run_cli("pack", cfg, "--out", out)
    assert code == 0, err
    code, stdout, err = run_cli("spacing", out, "--structure", "--shuffles", "3")
    assert code == 0, err
    assert "structure measures" in stdout and "pc_gap_mean_um" in stdout
    summary = json.loads((out / "summary.json").read_text())
    rows = {r["name"]: r for r in summary["structure"]["rows"]}
    assert set(rows) == {m.name for m in MEASURES}
    assert rows["pc_any_gap_mean_um"]["value"] >= 0  # a packing has no overlaps
    # the gaps by size class: every class's mean gap is that of its grains, from the files
    by = summary["structure"]["gaps_by_class"]
    assert "PC surface gaps by size class" in stdout
    assert sum(c["n"] for c in by) == summary["structure"]["n_pc"]
    n_weighted = sum(c["n"] * c["pc_gap_mean_um"] for c in by) / summary["structure"]["n_pc"]
    assert n_weighted == pytest.approx(rows["pc_gap_mean_um"]["value"])
    from cempack.simulation.folder import read_packing_folder

    read_packing_folder(out)  # the summary rewritten with its manifest: still one unit


def test_strength_analysis_separates_number_density_from_the_rest():
    # a measure that is the baseline itself: all of it is number density (R2 on baseline 1),
    # nothing is left for the partial correlation; one that is not (independent of the
    # baseline, strength built from both) keeps a partial correlation the residual method
    # gives too (regress x and y on b, correlate the residuals)
    from cempack.workflows.paper_structure import strength_analysis

    rng = np.random.default_rng(4)
    b = rng.uniform(10, 14, 7)
    z = rng.normal(size=7)
    y = 100 - 4 * b + 3 * z
    out = strength_analysis({"same": list(2 * b + 1), "other": list(z)}, list(b), list(y))
    assert out["same"]["r2_on_baseline"] == pytest.approx(1.0)
    assert out["same"]["r2_strength"] == pytest.approx(out["poisson_baseline_um"]["r2_strength"])

    def resid(v):
        A = np.vstack([b, np.ones_like(b)]).T
        return v - A @ np.linalg.lstsq(A, v, rcond=None)[0]

    want = np.corrcoef(resid(z), resid(y))[0, 1]
    assert out["other"]["partial_r_given_baseline"] == pytest.approx(want)
    lo, hi = out["other"]["r2_strength_ci95"]
    assert 0 <= lo <= out["other"]["r2_strength"] <= hi <= 1


def test_cempack_paper_structure_and_itz_report_each_measure_against_number_density(
    run_cli, tmp_path
):
    import json

    from scipy.stats import linregress

    out = tmp_path / "paper"
    code, text, err = run_cli("paper", "--out", out, "--box", "160", "--seeds", "2",
                              "--structure", "--shuffles", "2", "--itz")  # fmt: skip
    assert code == 0, err
    assert "partial r" in text and "ITZ of M_C28_0.60" in text
    r = json.loads((out / "paper.json").read_text())
    st = r["structure"]
    assert len(st["per_paste"]) == 7
    # the per-paste means recomputed from every seed's own record
    xs, cs, base = [], [], []
    for row in r["pastes"]:
        runs = row["simulation"]["runs"]
        vals = [next(m["value"] for m in run["structure"]["rows"] if m["name"] == "pc_gap_mean_um")
                for run in runs]  # fmt: skip
        summary = st["per_paste"][row["mix"]]["pc_gap_mean_um"]
        assert summary["seeds"] == 2
        assert summary["value"]["mean"] == pytest.approx(np.mean(vals))
        assert summary["value"]["sd"] == pytest.approx(np.std(vals, ddof=1))
        xs.append(np.mean(vals))
        cs.append(row["paper"]["cs_mpa"])
        base.append(row["simulation"]["poisson_baseline_um"])
    a = st["strength"]["pc_gap_mean_um"]
    assert a["r2_strength"] == pytest.approx(linregress(xs, cs).rvalue ** 2)
    assert a["r2_on_baseline"] == pytest.approx(linregress(base, xs).rvalue ** 2)
    report = (out / "report.md").read_text()
    assert "## Structure measures: what the packing adds to number density" in report
    assert "partial r given baseline" in report
    # the ITZ of every paste, around one aggregate of half the (periodic) box
    itz = r["itz"]
    assert itz["box_edge_um"] == 160.0 and itz["aggregate_diameter_um"] == 80.0
    assert len(itz["pastes"]) == 7
    for row in r["pastes"]:
        e = itz["pastes"][row["mix"]]
        fillers = set(row["simulation"]["mix"]["materials"]) - {"CEM I 52.5 R"}
        assert set(e["fillers"]) <= fillers
        assert 0 < e["first_layer"]["pc_number_share"]["mean"] < 1
        assert e["itz_width_um"]["solid_fraction"]["n_finite"] <= 2
    assert "## The ITZ around an aggregate grain" in report
