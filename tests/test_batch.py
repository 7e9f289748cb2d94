"""Batch sheet: the closed form against the paper's paste bookkeeping (Table 2), volumes that
add up, the admixture's water, w/b with k-values, and the CLI's CSV and xlsx files."""

from __future__ import annotations

import csv
import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cempack.errors import CempackError
from cempack.mix.batch import batch_sheet, wc_for_water
from cempack.mix.materials import Material, Mix
from cempack.mix.paste import paste_from_wc

from .conftest import EXAMPLES


@pytest.fixture
def pc_quartz(paper_materials):
    pc = next(m for m in paper_materials if m.is_cement)
    quartz = next(m for m in paper_materials if "Quartz" in m.name)
    return pc, quartz


def test_without_admixture_it_is_the_papers_paste(pc_quartz):
    pc, quartz = pc_quartz
    s = batch_sheet(Mix([pc, quartz], [0.28, 0.72]), wc=0.597, air=0.015)
    p = paste_from_wc(0.28, 0.597, 0.015, pc.density)
    assert s.rows[0]["dm3_per_m3"] == pytest.approx(179.30, rel=2e-3)  # paper Table 2
    assert s.volume_solids_dm3 == pytest.approx(p.volume_solids_dm3)
    assert s.rows[0]["kg_per_m3"] == pytest.approx(p.mass_pc_kg)
    assert s.water_total_kg == pytest.approx(p.mass_water_kg)


@pytest.mark.parametrize(("sp", "F", "rho"), [(0.0, 0.3, 1.06), (1.5, 0.3, 1.06), (3.0, 0.4, 1.1)])
def test_volumes_add_up_and_the_admixture_water_counts(pc_quartz, sp, F, rho):
    pc, quartz = pc_quartz
    s = batch_sheet(
        Mix([pc, quartz], [0.4, 0.6]),
        0.45,
        0.02,
        sp_percent=sp,
        sp_solids=F,
        sp_density=rho,
        batch_litres=30,
    )
    vol = sum(r["dm3_per_m3"] for r in s.rows) + 1000 * 0.02
    assert vol == pytest.approx(1000.0)
    m_c = s.rows[0]["kg_per_m3"]
    added = next(r["kg_per_m3"] for r in s.rows if r["role"] == "water")
    assert added + (1 - F) * sp / 100 * m_c == pytest.approx(0.45 * m_c)  # all water counted
    assert s.wc == pytest.approx(0.45)
    assert s.rows[0]["kg_per_batch"] == pytest.approx(m_c * 0.030)


def test_water_binder_ratio_counts_additions_with_their_k_values(pc_quartz):
    pc, quartz = pc_quartz
    fa = Material("FA", 2.3, "fly_ash", quartz.psd, beta=0.6)  # EN 206: k = 0.4
    sf = Material("SF", 2.2, "silica_fume", quartz.psd, beta=0.6, k_value=1.0)
    s = batch_sheet(Mix([pc, fa, sf], [0.6, 0.3, 0.1]), 0.5)
    m = {r["constituent"]: r["kg_per_m3"] for r in s.rows}
    assert s.wb == pytest.approx(s.water_total_kg / (m[pc.name] + 0.4 * m["FA"] + 1.0 * m["SF"]))
    assert s.wb < s.wc


def test_no_excess_water_is_a_warning(pc_quartz):
    pc, quartz = pc_quartz
    s = batch_sheet(Mix([pc, quartz], [0.28, 0.72]), 0.2)
    assert s.excess_water_dm3 < 0 and "no excess water" in s.warnings[0]
    assert batch_sheet(Mix([pc, quartz], [0.28, 0.72]), 1.2).warnings == []


@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"wc": 0.0}, "w/c"),
        ({"wc": 0.4, "sp_percent": 50}, "--sp"),
        ({"wc": 0.4, "air": 0.9}, "air"),
    ],
)
def test_bad_batch_input_names_the_option(pc_quartz, kw, field):
    pc, quartz = pc_quartz
    with pytest.raises(CempackError, match=field):
        batch_sheet(Mix([pc, quartz], [0.3, 0.7]), **kw)


def test_cli_writes_csv_and_xlsx_with_the_same_numbers(run_cli, tmp_path):
    from openpyxl import load_workbook

    mix = EXAMPLES / "mixes" / "pc28_five_materials.toml"
    code, out, err = run_cli(
        "batch",
        mix,
        "--wc",
        "0.45",
        "--air",
        "0.02",
        "--sp",
        "1",
        "--volume",
        "20",
        "--csv",
        tmp_path / "b.csv",
        "--xlsx",
        tmp_path / "b.xlsx",
        "--json",
    )
    assert code == 0, err
    d = json.loads(out)
    rows = list(csv.reader((tmp_path / "b.csv").open()))
    assert rows[0][2] == "kg/m3" and float(rows[1][2]) == pytest.approx(
        d["rows"][0]["kg_per_m3"], rel=1e-5
    )
    ws = load_workbook(tmp_path / "b.xlsx").active
    assert ws["A2"].value == "constituent" and ws["C3"].value == pytest.approx(
        d["rows"][0]["kg_per_m3"]
    )
    code, _, err = run_cli("batch", mix, "--wc", "-1")
    assert code == 2 and "w/c" in err


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    water=st.floats(5.0, 700.0),
    air=st.floats(0.0, 0.1),
    sp=st.floats(0.0, 2.0),
    pc_share=st.floats(0.1, 0.9),
)
def test_a_sheet_given_by_its_water_holds_that_water(pc_quartz, water, air, sp, pc_share):
    """wc_for_water inverts batch_sheet: the sheet at that w/c holds the water asked for."""
    pc, quartz = pc_quartz
    mix = Mix([pc, quartz], [pc_share, 1 - pc_share])
    try:
        wc = wc_for_water(mix, water, air, sp_percent=sp)
    except CempackError as exc:  # w/c beyond 5, or less water than the admixture brings
        assert str(exc).startswith("water (--water)")
        return
    s = batch_sheet(mix, wc, air, sp_percent=sp)
    assert s.water_total_kg == pytest.approx(water, rel=1e-10)


@pytest.mark.parametrize("water", [0.0, -5.0, 980.0, 2000.0, float("nan")])
def test_an_impossible_water_content_is_named(pc_quartz, water):
    pc, quartz = pc_quartz
    with pytest.raises(CempackError, match=r"water \(--water\)"):
        wc_for_water(Mix([pc, quartz], [0.3, 0.7]), water, air=0.02)


def test_the_cli_takes_water_or_wc_but_not_both(run_cli, tmp_path):
    mix = EXAMPLES / "mixes" / "pc20_quartz.toml"
    code, out, _ = run_cli("batch", mix, "--water", "250", "--air", "0.02", "--json")
    assert code == 0 and json.loads(out)["water_total_kg"] == pytest.approx(250.0)
    for args in (("--water", "250", "--wc", "0.5"), ()):
        code, _, err = run_cli("batch", mix, *args)
        assert code == 2 and "either --wc or --water" in err
