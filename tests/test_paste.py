"""Paste design: every row of the paper's Tables 2 and 3 within 0.2 %."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cempack.errors import CempackError
from cempack.mix.paste import cement_spacing_factor_paper, paste_from_solids, paste_from_wc
from cempack.workflows.paper import paper_pastes, reproduce_paste

PASTES = paper_pastes()


@pytest.mark.parametrize("p", PASTES, ids=[p.mix for p in PASTES])
def test_reproduces_paper_tables_2_and_3(p):
    # expected values: the paper's Tables 2 and 3 as printed (cempack/data/paper_pastes.csv)
    d = reproduce_paste(p)
    assert d.volume_pc_dm3 == pytest.approx(p.volume_pc_dm3, rel=2e-3)
    assert d.mass_pc_kg == pytest.approx(p.mass_pc_kg, rel=2e-3)
    assert d.mass_water_kg == pytest.approx(p.mass_water_kg, rel=2e-3)
    assert d.wc == pytest.approx(p.wc, rel=2e-3)
    assert d.volume_solids_dm3 + d.volume_water_dm3 + d.volume_air_dm3 == pytest.approx(1000)


def test_cli_contract_values():
    # issue 2's CLI contract: series 2 given by solids volume and water
    p = paste_from_solids(0.26, 640.4, 344.56, air=0.015)
    assert p.volume_pc_dm3 == pytest.approx(166.51, rel=2e-3)
    assert p.wc == pytest.approx(0.642, rel=2e-3)


@given(st.floats(0.05, 1.0), st.floats(0.2, 1.5), st.floats(0.0, 0.08), st.floats(2.5, 3.3))
def test_series_1_bookkeeping(f, wc, air, rho):
    p = paste_from_wc(f, wc, air, rho)
    assert p.volume_solids_dm3 + p.volume_water_dm3 + p.volume_air_dm3 == pytest.approx(1000)
    assert p.mass_water_kg / p.mass_pc_kg == pytest.approx(wc)
    assert p.volume_pc_dm3 == pytest.approx(f * p.volume_solids_dm3)
    assert p.mass_pc_kg == pytest.approx(rho * p.volume_pc_dm3)


def test_filler_masses():
    p = paste_from_wc(0.28, 0.597, fillers={"quartz": (0.5, 2.69), "limestone": (0.5, 2.84)})
    assert p.mass_fillers_kg["quartz"] == pytest.approx(0.5 * p.volume_fillers_dm3 * 2.69)
    with pytest.raises(CempackError, match="sum to"):
        paste_from_wc(0.28, 0.597, fillers={"quartz": (0.6, 2.69)})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pc_fraction": 28, "wc": 0.6}, "0.28 for 28 %"),
        ({"pc_fraction": 0.28, "wc": -1}, "wc must be a positive"),
        ({"pc_fraction": 0.28, "wc": float("nan")}, "wc"),
        ({"pc_fraction": 0.28, "wc": 0.6, "air": 1.5}, "air"),
    ],
)
def test_bad_series_1_input(kwargs, match):
    with pytest.raises(CempackError, match=match):
        paste_from_wc(**kwargs)


def test_inconsistent_series_2_input():
    with pytest.raises(CempackError, match="does not match"):
        paste_from_solids(0.26, 640.4, 344.56, air=0.05)
    with pytest.raises(CempackError, match="exceed 1000"):
        paste_from_solids(0.26, 700, 344.56)


def test_csf_paper_definition():
    assert cement_spacing_factor_paper(0.1793, 0.737) == pytest.approx(0.1793 / 0.737)
    with pytest.raises(CempackError, match="below 1"):
        cement_spacing_factor_paper(0.18, 1.0)
