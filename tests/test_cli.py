"""The command line: JSON output, exit codes, one-line errors without tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from .conftest import EXAMPLES


def test_paste_contract_series_1(run_cli):
    code, out, _ = run_cli(
        "paste",
        "--pc-fraction",
        "0.28",
        "--wc",
        "0.597",
        "--air",
        "0.015",
        "--pc-density",
        "3.22",
        "--json",
    )
    assert code == 0
    d = json.loads(out)
    for k in ("volume_pc_dm3", "mass_pc_kg", "mass_water_kg", "wc", "volume_solids_dm3"):
        assert k in d
    assert d["volume_pc_dm3"] == pytest.approx(179.30, rel=2e-3)  # paper Table 2


def test_paste_contract_series_2(run_cli):
    code, out, _ = run_cli(
        "paste",
        "--pc-fraction",
        "0.26",
        "--solids-volume",
        "640.4",
        "--water",
        "344.56",
        "--air",
        "0.015",
        "--json",
    )
    assert code == 0
    assert json.loads(out)["wc"] == pytest.approx(0.642, rel=2e-3)  # paper Table 3


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["paste", "--pc-fraction", "28", "--wc", "0.6"], "pc_fraction"),
        (["paste", "--pc-fraction", "0.28"], "give --wc"),
        (["cpm", "missing.toml"], "no such file"),
        (["pd-exp", str(EXAMPLES / "mixes" / "pc20_quartz.toml")], "needs the columns"),
        (
            ["fit", str(EXAMPLES / "paper" / "pastes.csv"), "--x", "nope", "--y", "cs_mpa"],
            "no column 'nope'",
        ),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(run_cli, args, match):
    code, out, err = run_cli(*args)
    assert code == 2
    assert match in err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 2


def test_cpm_json(run_cli):
    code, out, _ = run_cli("cpm", EXAMPLES / "mixes" / "pc28_five_materials.toml", "--json")
    assert code == 0
    d = json.loads(out)
    assert 0 < d["phi"] < d["gamma"] < 1 and d["K"] == 9.0


def test_optimize_json_and_plot(run_cli, tmp_path):
    png = tmp_path / "map.png"
    code, out, _ = run_cli(
        "optimize", EXAMPLES / "optimize" / "fillers_at_pc28.toml", "--json", "--plot", png
    )
    assert code == 0
    d = json.loads(out)
    assert d["n_blends"] == 703  # C(36 + 2, 2) blends of three fillers summing to 0.72
    phis = [r["phi"] for r in d["top"]]
    assert phis == sorted(phis, reverse=True)
    assert all(r["CEM I 52.5 R"] == 0.28 for r in d["top"])
    assert d["refined"]["phi"] >= phis[0] - 1e-12
    assert png.stat().st_size > 1000


def test_fit_reproduces_paper_r2(run_cli):
    code, out, _ = run_cli(
        "fit", EXAMPLES / "paper" / "pastes.csv", "--x", "nn100_um", "--y", "cs_mpa", "--json"
    )
    assert code == 0
    assert json.loads(out)["r2"] == pytest.approx(0.677, abs=0.005)  # paper, Figure 7


def test_pd_exp_and_psd(run_cli):
    code, out, _ = run_cli("pd-exp", EXAMPLES / "compaction_example.csv", "--json")
    assert code == 0 and 0 < json.loads(out)["packing_density_at_zero"] < 1
    code, out, _ = run_cli(
        "psd",
        EXAMPLES / "psd" / "laser_export_example.csv",
        "--share-col",
        "1",
        "--decimal",
        ",",
        "--d-min",
        "6",
        "--json",
    )
    assert code == 0
    d = json.loads(out)
    assert d["d10_um"] < d["d50_um"] < d["d90_um"]
    assert 0 < d["truncation"]["removed_below"] < 1


def test_every_subcommand_has_help():
    out = subprocess.run(
        [sys.executable, "-m", "cempack", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for cmd in ("psd", "cpm", "optimize", "paste", "pd-exp", "fit", "paper"):
        assert cmd in out
        r = subprocess.run(
            [sys.executable, "-m", "cempack", cmd, "--help"], capture_output=True, text=True
        )
        assert r.returncode == 0 and "--json" in r.stdout


def test_paper_study_writes_report(run_cli, tmp_path):
    # a small container (200 um, PSDs cut at 100 um) keeps the test quick
    code, out, err = run_cli(
        "paper", "--out", tmp_path, "--box", "200", "--k", "30", "--seeds", "2", "--json"
    )
    assert code == 0, err
    d = json.loads(out)
    assert len(d["pastes"]) == 7
    for name in (
        "paper.json",
        "report.md",
        "grading_curves.png",
        "regressions_table4.png",
        "fig6_spacing.png",
        "fig7_strength_vs_spacing.png",
    ):
        assert (tmp_path / name).stat().st_size > 100
    saved = json.loads((tmp_path / "paper.json").read_text())
    assert saved["pastes"][0]["mix"] == "M_C28_0.60"
    for row in saved["pastes"]:
        run = row["simulation"]["runs"][0]
        assert run["n_placed"] == run["n_requested"] and not run["jammed"]
        assert run["box_edge_um"] == 200.0
        sp = run["spacing"]
        assert sp["k"] == 30 and 0.9 < sp["ratio_to_baseline"] < 1.3
        assert len(row["simulation"]["runs"]) == 2
        assert row["simulation"]["seed_to_seed_std_um"] > 0  # two seeds, two packings
    assert "simulated_nn_um" in saved["regressions"]
    report = (tmp_path / "report.md").read_text()
    assert "Packing simulation" in report and "Discussion" in report
    # the solid fraction below the PD is explained by the d_min cut (issue 25, item 17)
    first = saved["pastes"][0]
    pd, want = first["paper"]["pd_exp"], first["simulation"]["runs"][0]["requested_solid_fraction"]
    assert pd == 0.737  # paper Table 4
    assert f"M_C28_0.60: PD 0.737, {want:.3f} requested ({1 - want / pd:.0%} left out)" in report
    t = saved["timings_s"]  # per stage; the stages add up to no more than the total
    assert t["placement"] > 0 and t["spacing"] > 0 and "Where the time went" in report
    assert sum(v for k, v in t.items() if k != "total") <= t["total"] * 1.001


def test_version_and_compaction_index_by_process(run_cli):
    from cempack import __version__

    code, out, _ = run_cli("--version")
    assert code == 0 and out.strip() == f"cempack {__version__}"
    # the installed metadata (pyproject.toml reads the version from cempack._version)
    from importlib.metadata import version

    assert version("cempack") == __version__
    mix = EXAMPLES / "mixes" / "pc28_five_materials.toml"
    by_name = json.loads(run_cli("cpm", mix, "--K", "vibration", "--json")[1])
    by_value = json.loads(run_cli("cpm", mix, "--K", "4.75", "--json")[1])
    assert by_name["K"] == 4.75 and by_name["phi"] == by_value["phi"]  # de Larrard: 4.75
    code, _, err = run_cli("cpm", mix, "--K", "shaking")
    assert code == 2 and "pouring (4.1)" in err


@pytest.mark.parametrize(
    ("args", "key", "row"),
    [
        (["psd", EXAMPLES / "psd" / "laser_export_example.csv"], "d50_um", 1),  # row d50
        (["cpm", EXAMPLES / "mixes" / "pc28_five_materials.toml"], None, None),
        (["optimize", EXAMPLES / "optimize" / "fillers_at_pc28.toml"], None, None),
        (["paste", "--pc-fraction", "0.28", "--wc", "0.597"], None, None),
    ],
)
def test_tabular_commands_write_csv(run_cli, tmp_path, args, key, row):
    import csv

    out = tmp_path / "t.csv"
    code, stdout, err = run_cli(*args, "--csv", out, "--json")
    assert code == 0, err
    data = json.loads(stdout)
    rows = list(csv.reader(out.open(encoding="utf-8")))
    assert len(rows) >= 2 and all(len(r) == len(rows[0]) for r in rows)
    if key is not None:
        assert float(rows[row + 1][1]) == pytest.approx(data[key], rel=1e-5)


def test_every_command_option_and_argument_has_help():
    import typer.main

    from cempack.interfaces.cli import app

    root = typer.main.get_command(app)
    missing = []

    def walk(cmd, path):
        for name, sub in getattr(cmd, "commands", {}).items():
            walk(sub, [*path, name])
        if not getattr(cmd, "commands", None):
            if not (cmd.help or "").strip():
                missing.append(" ".join(path))
            for p in cmd.params:
                if p.name == "help":
                    continue
                if not (getattr(p, "help", None) or "").strip():
                    missing.append(f"{' '.join(path)} {p.name}")

    walk(root, ["cempack"])
    assert missing == []
