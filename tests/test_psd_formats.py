"""Laser-diffraction exports read with no flags (tests/data/instruments/, written from the
instruments' documented export layouts). Each d50 was worked out by hand from its file:
log-linear interpolation between the two sizes around 50 % passing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cempack.errors import CempackError
from cempack.psd.formats import FORMATS, detect_format, read_instrument

DATA = Path(__file__).parent / "data" / "instruments"

CASES = [
    # file, layout, d50 by hand (um), d_max (um), sample name
    ("mastersizer3000_vertical.csv", "mastersizer", 8 * 2**0.6, 128.0, "Fly ash FA-1"),
    # 35 % at 8 um, 60 % at 16 um: 8 * 2**((50 - 35) / 25)
    ("mastersizer3000_wide.csv", "mastersizer-wide", 8 * 2**0.6, 128.0, "Fly ash FA-1"),
    # three replicates whose mean is the vertical file's classes
    ("horiba_la960.txt", "horiba", 8 * 2**0.5, 64.0, "CEM I 52.5 R lot 7"),
    # Undersize 40 % at 8, 60 % at 16; cp1252 file (micro sign 0xB5), footer lines
    ("sympatec_helos.csv", "sympatec", 7.2 * 2**0.75, 115.2, "Quartz flour W3"),
    # Q3 35 % at 7.2, 55 % at 14.4: 7.2 * 2**(15 / 20)
    ("microtrac_s3500.csv", "microtrac", 11 * 2**0.5, 176.0, "microtrac_s3500"),
    # sizes descending; %Pass 40 at 11, 60 at 22
    ("beckman_ls13320.csv", "beckman", 8.0, 64.0, "GGBS batch 3"),
    # Cum. > (retained) 50 % at the lower diameter 8 um: exactly 8
    ("spreadsheet_mm.csv", "spreadsheet", 8 * 2**0.5, 125.0, "Limestone filler LF-3"),
    # mm, ';', decimal commas, BOM, '%' signs: 38 % at 0.008 mm, 62 % at 0.016 mm
    ("en933_sand_0_4.csv", "sieve", 500 * 2 ** (12.2 / 23.01), 8000.0, "en933_sand_0_4"),
    # g retained on mm sieves, M1 1000 g: 37.80 % passing at 0.5 mm, 60.81 % at 1 mm
]


@pytest.mark.parametrize(("name", "layout", "d50", "d_max", "sample"), CASES)
def test_each_export_reads_with_no_flags(run_cli, name, layout, d50, d_max, sample):
    code, out, err = run_cli("psd", DATA / name, "--json")
    assert code == 0, err
    assert json.loads(out)["d50_um"] == pytest.approx(d50, rel=1e-9)
    psd = read_instrument(DATA / name)
    assert psd.meta["format"] == layout
    assert psd.d_max == pytest.approx(d_max)  # where passing reaches 100 %, not the top class
    assert psd.name == sample
    assert psd.passing[0] == 0.0 and psd.passing[-1] == 1.0


def test_sympatec_share_below_the_lens_limit_goes_to_a_first_class():
    psd = read_instrument(DATA / "sympatec_helos.csv")
    assert psd.sizes[0] == pytest.approx(0.45) and psd.passing_at(0.9) == pytest.approx(0.04)
    assert "4 % below the smallest size 0.9 um" in psd.meta["below_lower_limit"]


def test_replicates_are_averaged_and_metadata_kept():
    psd = read_instrument(DATA / "mastersizer3000_wide.csv")
    assert psd.meta["replicates"] == 3 and psd.meta["replicates_averaged"]
    assert psd.meta["header"]["Measurement Date and Time"] == "29/11/2026 14:02:11"
    assert read_instrument(DATA / "horiba_la960.txt").meta["encoding"] == "cp1252"


def test_explicit_format_and_unknown_format(run_cli):
    psd = read_instrument(DATA / "horiba_la960.txt", "horiba")
    assert psd.d50 == pytest.approx(8 * 2**0.5)
    code, _, err = run_cli("psd", DATA / "horiba_la960.txt", "--format", "coulter")
    assert code == 2 and "--format 'coulter'" in err and "beckman" in err


def test_wide_layout_with_two_samples_is_refused(tmp_path):
    text = (
        (DATA / "mastersizer3000_wide.csv")
        .read_text()
        .replace("Fly ash FA-1,29/11/2026 14:03:11", "Fly ash FA-2,29/11/2026 14:03:11")
    )
    f = tmp_path / "two.csv"
    f.write_text(text)
    with pytest.raises(CempackError, match="different samples"):
        read_instrument(f)


def test_ambiguous_columns_name_the_candidates_and_the_flag(run_cli, tmp_path):
    f = tmp_path / "two_curves.csv"
    rows = "1,0,0\n3,20,22\n10,50,52\n30,80,82\n100,100,100\n"
    f.write_text("Size (um),Passing run 1 (%),Passing run 2 (%)\n" + rows)
    code, _, err = run_cli("psd", f)
    assert code == 2
    msg = " ".join(err.split())
    assert "'Passing run 1 (%)' (column 1)" in msg and "--passing-col" in msg
    code, out, _ = run_cli("psd", f, "--passing-col", "2", "--json")
    assert code == 0  # run 2: 22 % at 3 um, 52 % at 10 um
    assert json.loads(out)["d50_um"] == pytest.approx(3 * (10 / 3) ** (28 / 30))


def test_q3_density_per_log_is_integrated(tmp_path):
    # a constant q3lg between 1 and 100 um: passing linear in log d, d50 = 10 um exactly
    f = tmp_path / "density.csv"
    rows = "\n".join(f"{10 ** (k / 4):.6f};50.0" for k in range(9))
    f.write_text("x0/µm;q3lg\n" + rows + "\n")
    psd = read_instrument(f)
    assert psd.meta["value_kind"] == "density_log"
    assert psd.d50 == pytest.approx(10.0, rel=1e-6)


def test_preview_shows_what_was_detected(run_cli):
    code, out, _ = run_cli("psd", DATA / "beckman_ls13320.csv", "--preview", "--json")
    assert code == 0
    info = json.loads(out)
    assert info["format"] == "beckman" and info["value_kind"] == "retained"
    assert info["header"]["Sample ID"] == "GGBS batch 3"
    assert info["passing_percent"][0] == 0 and math.isclose(info["passing_percent"][-1], 100)


def test_every_layout_is_detected_from_its_own_file():
    seen = {detect_format((DATA / c[0]).read_bytes().decode("cp1252"))[0] for c in CASES}
    assert seen == set(FORMATS)


def test_retained_and_density_columns_chosen_by_flag(run_cli, tmp_path):
    # two retained columns: ambiguous until --retained-col names one; passing = 100 - R
    f = tmp_path / "sieves.csv"
    f.write_text("Size (um);Retained A (%);Retained B (%)\n1;100;100\n10;50;60\n100;0;0\n")
    code, _, err = run_cli("psd", f)
    assert code == 2 and "--retained-col" in " ".join(err.split())
    psd = read_instrument(f, value_col=2, value_kind="retained")
    assert psd.passing_at(10.0) == pytest.approx(0.4)
    code, out, err = run_cli("psd", f, "--retained-col", "Retained A", "--preview", "--json")
    assert code == 0, err
    assert json.loads(out)["passing_percent"] == pytest.approx([0.0, 50.0, 100.0])


def test_q3_density_per_um_is_integrated(tmp_path):
    # a constant q3 per um from 10 to 110 um: passing linear in d, half at 60 um
    f = tmp_path / "lin.csv"
    rows = "\n".join(f"{10 + 10 * k},1.0" for k in range(11))
    f.write_text("Size (um),q3 per um\n" + rows + "\n")
    psd = read_instrument(f)
    assert psd.meta["value_kind"] == "density_lin"
    assert psd.passing_at(60.0) == pytest.approx(0.5)


def test_a_material_file_reads_an_export_by_format(tmp_path):
    import shutil

    from cempack.io import load_material

    shutil.copy(DATA / "horiba_la960.txt", tmp_path / "lot7.txt")
    (tmp_path / "cem.toml").write_text(
        '[material]\nname = "CEM lot 7"\ndensity = 3.15\nrole = "cement"\n'
        "[material.packing]\nbeta = 0.6\n"
        '[material.psd]\nfile = "lot7.txt"\nformat = "auto"\n'
    )
    m = load_material(tmp_path / "cem.toml")
    assert m.psd.d50 == pytest.approx(8 * 2**0.5) and m.psd.meta["format"] == "horiba"


# ---------------------------------------------------------------------- issue 26, item 1
@pytest.mark.parametrize(
    ("header", "kind"),
    [
        # units and words are whole tokens: "um" is not in "Volume", nor in "Cum"
        ("Volume In %", "differential"),
        ("Cum(%)", "passing"),
        ("Volume %", "differential"),
        ("Size (µm)", "size"),  # U+00B5 micro sign
        ("Size (μm)", "size"),  # U+03BC Greek mu
        ("Korngröße [mm]", "size"),
        # ISO 9276-1: Q3 is the cumulative curve, q3 the density
        ("Q3/%", "passing"),
        ("q3lg", "density_log"),
        ("q3*/1/um", "density_lin"),
        ("q3 lg /%", "density_log"),
        ("Undersize (%)", "passing"),
        ("Cum. >", "retained"),
        ("Channel", "channel"),
    ],
)
def test_headers_are_read_as_whole_words(header, kind):
    from cempack.psd.formats import column_kind

    assert column_kind(header) == kind


def test_every_layout_is_one_table_entry_that_feeds_detection_docs_and_the_cli(run_cli):
    from cempack.psd.formats import FORMATS, LAYOUTS, detect_format, layouts_markdown

    assert list(FORMATS) == [x.name for x in LAYOUTS]
    for x in LAYOUTS:  # each layout's own head is detected as that layout
        assert detect_format(x.head)[0] == x.name, x.name
    doc = (Path(__file__).parents[1] / "docs" / "psd_formats.md").read_text(encoding="utf-8")
    assert layouts_markdown() in doc  # docs/psd_formats.md is generated from the table
    code, out, _ = run_cli("psd", "--formats")
    assert code == 0 and all(x.name in out for x in LAYOUTS)


# ---------------------------------------------------------------------- issue 26, item 3
@pytest.mark.parametrize(
    "text",
    [
        # a plain table whose first size already has 1.6 % passing (as Beckman, CILAS and
        # Anton Paar exports do)
        "size_um,passing_pct\n2,1.6\n4,20\n8,60\n16,100\n",
        # a Horiba-like export with a first channel above 0
        "Diameter (um)\tq (%)\tUndersize (%)\n2.000\t1.600\t1.600\n4.000\t18.4\t20.0\n"
        "8.000\t40.0\t60.0\n16.00\t40.0\t100.0\n",
    ],
)
def test_material_below_the_smallest_size_is_kept_in_one_class_below(tmp_path, text, run_cli):
    """'The curve must start where nothing passes' was a refusal no flag got round."""
    from cempack.psd.formats import read_lab_file

    f = tmp_path / "export.txt"
    f.write_text(text, encoding="utf-8")
    psd = read_lab_file(f)
    # one class width below 2 um (the ratio of the first two sizes, 2): 1 um, at 0 %
    assert psd.sizes[0] == pytest.approx(1.0) and psd.passing[0] == 0.0
    assert psd.passing_at(2.0) == pytest.approx(0.016)
    # d50: log-linear between 4 um (20 %) and 8 um (60 %): 4 * 2**(30/40)
    assert psd.d50 == pytest.approx(4 * 2**0.75, rel=1e-9)
    assert "1.6 % below the smallest size 2 um" in psd.meta["below_lower_limit"]
    code, out, err = run_cli("psd", f)
    assert code == 0, err
    assert "note: 1.6 % below the smallest size 2 um" in " ".join(out.split())


# ---------------------------------------------------------------------- issue 26, item 6
def test_material_new_reads_a_file_with_the_flags_cempack_psd_takes(run_cli, tmp_path, monkeypatch):
    """material new took none of the column flags cempack psd suggests, so a file that
    needs a flag could never become a material."""
    import json

    monkeypatch.setenv("CEMPACK_MATERIALS", str(tmp_path / "mats"))
    f = tmp_path / "two_curves.csv"  # two cumulative columns: a flag must choose
    f.write_text("size_um,passing_a,passing_b\n1,0,0\n10,50,20\n100,100,100\n")
    code, _, err = run_cli("psd", f)
    assert code == 2 and "--passing-col" in err
    args = ["--passing-col", "passing_b"]
    code, out, err = run_cli("psd", f, *args, "--json")
    assert code == 0, err
    d50 = json.loads(out[out.index("{") :])["d50_um"]
    assert d50 == pytest.approx(10 * 10 ** (30 / 80))  # log-linear between 10 um (20 %) and 100
    code, out, err = run_cli(
        "material", "new", f, *args, "--name", "Filler B", "--role", "inert",
        "--density", "2.7", "--beta", "0.6", "--json",
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(out[out.index("{") :])["d50_um"] == pytest.approx(d50)
    from cempack.interfaces.cli.materials import PSD_FLAGS

    for cmd in (["psd"], ["material", "new"]):  # one set of flags, shown by both commands
        out = " ".join(run_cli(*cmd, "--help")[1].split())
        for name in PSD_FLAGS:
            assert "--" + name.replace("_", "-") in out, (cmd, name)


# ---------------------------------------------------------------------- issue 26, item 5
def test_the_instruments_own_d_values_are_checked_against_the_curve(run_cli, tmp_path):
    """The header's d10/d50/d90 were shown beside cempack's without comment, even 5-50 % off."""
    from cempack.psd.formats import read_instrument

    f = DATA / "mastersizer3000_vertical.csv"
    (rec,) = read_instrument(f).meta["instrument_statistics"]
    # the file's "Dx (50) (µm):,12.13" and the curve's d50 agree (within 0.04 %): no warning
    assert rec["quantile"] == 0.5 and rec["instrument_um"] == 12.13 and "warning" not in rec
    odd = tmp_path / "odd.csv"
    odd.write_text(f.read_text(encoding="utf-8").replace("12.13", "15.00"), encoding="utf-8")
    (rec,) = read_instrument(odd).meta["instrument_statistics"]
    assert rec["difference"] == pytest.approx(rec["curve_um"] / 15.0 - 1.0)
    assert (
        "differs from the d50 of the curve read" in rec["warning"] and "-19.2 %" in rec["warning"]
    )
    code, out, _ = run_cli("psd", odd)
    assert code == 0 and "warning: the file's Dx (50)" in " ".join(out.split())


# ---------------------------------------------------------------------- issue 26, item 4
SIEVES = DATA  # the sieve sheets lie beside the instrument exports


def test_an_en_933_1_sieve_analysis_reads_with_no_flag(run_cli):
    """A sieve analysis (sizes in mm coarse to fine, g retained, a Pan row, the washing
    loss) read only after editing the file by hand."""
    from cempack.psd.fits import characterise
    from cempack.psd.formats import read_instrument

    psd = read_instrument(SIEVES / "en933_sand_0_4.csv")
    assert psd.meta["format"] == "sieve"
    # by hand from the sheet (M1 = 1000 g): retained cumulative 38.5, 190.5, 391.9, 622.0,
    # 812.2, 922.5, 957.7 g on 4, 2, 1, 0.5, 0.25, 0.125, 0.063 mm
    for d_mm, retained in ((4, 38.5), (1, 391.9), (0.125, 922.5), (0.063, 957.7)):
        assert psd.passing_at(1000 * d_mm) == pytest.approx(1 - retained / 1000, abs=1e-12)
    # the fines by EN 933-1: (M1 - M2 + P) / M1 = (1000 - 962 + 4.1) / 1000
    assert psd.meta["fines"] == pytest.approx(0.0421)
    # d50 log-linear between 0.5 mm (37.80 %) and 1 mm (60.81 %)
    assert psd.d50 == pytest.approx(500 * 2 ** ((50 - 37.8) / (60.81 - 37.8)), rel=1e-9)
    # fineness modulus, EN 12620: (3.85 + 19.05 + 39.19 + 62.20 + 81.22 + 92.25) / 100
    fm = characterise(psd)["fineness_modulus"]
    assert fm["EN"] == pytest.approx(2.9776, abs=1e-9)
    code, out, err = run_cli("psd", SIEVES / "en933_sand_0_4.csv")
    assert code == 0, err
    assert "fineness modulus" in out and "2.98" in out


def test_a_sieve_sheet_of_masses_alone_fine_to_coarse_with_a_german_pan():
    from cempack.psd.formats import read_instrument

    psd = read_instrument(SIEVES / "gravel_2_8_fine_first.csv")
    # no M1: the total of the masses (500 g) is the dry mass; nothing passes 0.063 mm
    assert psd.meta["format"] == "sieve" and psd.meta["M1_g"] is None
    assert psd.passing_at(4000) == pytest.approx((45.5 + 3.0 + 1.5) / 500)
    # 240 g stay on the 8 mm sieve: 52 % passes it, all passes 11.2 mm
    assert psd.passing_at(8000) == pytest.approx(0.52) and psd.d_max == pytest.approx(11200)
    assert "below_lower_limit" not in psd.meta


def test_sieve_masses_that_do_not_add_up_are_refused():
    from cempack.errors import PSDError
    from cempack.psd.sieves import read_sieve_table

    text = (SIEVES / "en933_sand_0_4.csv").read_text(encoding="utf-8").replace("201.4", "301.4")
    with pytest.raises(PSDError, match="not 100 % within 1 %"):
        read_sieve_table(text)


# ---------------------------------------------------------------------- issue 26, item 2 (part)
@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-16-be"])
def test_a_utf_16_export_reads_as_its_utf_8_twin(tmp_path, encoding):
    """UTF-16 exports were refused as "NUL bytes" (issue 25, item 14, handed to this issue)."""
    src = DATA / "horiba_la960.txt"
    text = src.read_bytes().decode("cp1252")
    f = tmp_path / "horiba_utf16.txt"
    f.write_bytes(text.encode(encoding))  # "utf-16" writes a byte-order mark
    psd, ref = read_instrument(f), read_instrument(src)
    assert psd.meta["encoding"] == encoding and psd.meta["format"] == "horiba"
    np.testing.assert_array_equal(psd.sizes, ref.sizes)
    np.testing.assert_array_equal(psd.passing, ref.passing)


def test_a_header_wider_than_its_table_is_one_sentence(tmp_path):
    """Found by the fuzz test: a header naming a size column the rows do not have gave an
    IndexError instead of an error of cempack's."""
    from cempack.errors import PSDError

    f = tmp_path / "odd.csv"
    f.write_text("0.0,,um\n0.0,0.0\n0.0,0.0\n", encoding="utf-8")
    with pytest.raises(PSDError):
        read_instrument(f)
