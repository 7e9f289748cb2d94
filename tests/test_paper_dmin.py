"""``cempack paper --d-min``: the study at a finer PSD cut, with the coarser cuts of the
series beside it (issue 29, target 2; cempack.workflows.paper_dmin)."""

from __future__ import annotations

import json

import pytest
from scipy.stats import linregress

# a 120 um container (PSDs cut at 60 um) keeps each study to a few thousand particles
SMALL = ("--box", "120", "--k", "10")


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """The study at d_min 3 um (with its series) and the study at the paper's 6 um alone."""
    import sys

    from cempack.interfaces.cli import main

    out = {}
    for name, extra in (("fine", ["--d-min", "3"]), ("paper", [])):
        folder = tmp_path_factory.mktemp(name)
        argv = ["cempack", "paper", "--out", str(folder), *SMALL, *extra]
        old = sys.argv
        sys.argv = argv
        try:
            main()
        except SystemExit as exc:
            assert not exc.code, f"{argv} exited {exc.code}"
        finally:
            sys.argv = old
        out[name] = (json.loads((folder / "paper.json").read_text()), folder)
    return out


def test_each_cut_of_the_series_is_the_study_at_that_cut(studies):
    fine, folder = studies["fine"]
    paper, _ = studies["paper"]
    assert fine["d_min_um"] == 3.0 and "d_min_series" not in paper
    series = {e["d_min_um"]: e for e in fine["d_min_series"]}
    assert sorted(series) == [3.0, 6.0]
    for cut, study in ((3.0, fine), (6.0, paper)):
        for row in study["pastes"]:
            got = series[cut]["pastes"][row["mix"]]
            sim = row["simulation"]
            assert got["mean_um"] == sim["mean_um"]
            assert got["poisson_baseline_um"] == sim["poisson_baseline_um"]
            assert got["n_placed"] == sim["runs"][0]["n_placed"]
            assert got["ratio_to_baseline"] == pytest.approx(
                sim["mean_um"] / sim["poisson_baseline_um"]
            )
        cement = [m for m in study["materials"] if m["role"] == "cement"][0]
        assert series[cut]["cement_volume_share"] == cement["volume_share_above_d_min"]


def test_the_series_r2_is_that_of_a_least_squares_fit(studies):
    fine, _ = studies["fine"]
    cs = [row["paper"]["cs_mpa"] for row in fine["pastes"]]
    mixes = [row["mix"] for row in fine["pastes"]]
    for e in fine["d_min_series"]:
        assert e["complete"]
        x = [e["pastes"][m]["mean_um"] for m in mixes]
        b = [e["pastes"][m]["poisson_baseline_um"] for m in mixes]
        assert e["r2_strength_on_spacing"] == pytest.approx(linregress(x, cs).rvalue ** 2)
        assert e["r2_strength_on_baseline"] == pytest.approx(linregress(b, cs).rvalue ** 2)


def test_a_finer_cut_places_more_of_the_solids(studies):
    fine, _ = studies["fine"]
    by = {e["d_min_um"]: e for e in fine["d_min_series"]}
    assert by[3.0]["cement_volume_share"] > by[6.0]["cement_volume_share"]
    for mix, coarse in by[6.0]["pastes"].items():
        finer = by[3.0]["pastes"][mix]
        assert finer["n_placed"] > 2 * coarse["n_placed"]
        assert finer["realised_solid_fraction"] > coarse["realised_solid_fraction"]
        assert finer["mean_um"] < coarse["mean_um"]  # more PC grains, closer together


def test_the_report_shows_the_series_as_a_table_and_a_figure(studies):
    fine, folder = studies["fine"]
    report = (folder / "report.md").read_text()
    assert "## The PSD cut d_min" in report and "| | d_min 6 | d_min 3 |" in report
    e = {x["d_min_um"]: x for x in fine["d_min_series"]}[3.0]
    row = e["pastes"]["M_C28_0.60"]
    assert f"{row['mean_um']:.2f} / {row['ratio_to_baseline']:.3f}" in report
    assert (folder / "d_min_series.png").stat().st_size > 1000
    assert "![d_min_series.png](d_min_series.png)" in report


def test_no_series_runs_only_the_studys_own_cut(run_cli, tmp_path):
    code, out, err = run_cli(
        "paper", "--out", tmp_path, *SMALL, "--d-min", "2.5", "--no-series", "--json"
    )
    assert code == 0, err
    d = json.loads(out)
    assert d["d_min_um"] == 2.5 and "d_min_series" not in d
    assert not (tmp_path / "d_min_series.png").exists()
    # below three lattice steps per smallest diameter the centres are continuous
    assert {r["resolution_um"] for p in d["pastes"] for r in p["simulation"]["runs"]} == {None}


def test_the_lattice_is_kept_only_where_it_is_fine_enough(studies):
    from cempack.workflows.paper import paper_pack_options, paper_pastes

    p = paper_pastes()[0]
    assert paper_pack_options(p)["resolution"] == 1.0  # the paper's 1 um lattice (section 7)
    assert paper_pack_options(p, d_min=3.0)["resolution"] == 1.0
    assert paper_pack_options(p, d_min=2.0)["resolution"] is None
    assert paper_pack_options(p, d_min=2.0, resolution=0.5)["resolution"] == 0.5
    fine, _ = studies["fine"]  # d_min 3: on the lattice
    assert {r["resolution_um"] for p in fine["pastes"] for r in p["simulation"]["runs"]} == {1.0}
