"""PSD: model curves against closed forms, classes, truncation, blending, the file parser."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cempack.errors import PSDError
from cempack.psd import (
    PSD,
    blend,
    fit_lognormal,
    fit_rrsb,
    from_lognormal,
    from_rrsb,
    geometric_edges,
    parse_psd_table,
    read_psd,
)

from .conftest import EXAMPLES


def test_rrsb_d50_matches_closed_form():
    # RRSB: Q3 = 1 - exp(-(d/x')^n), so d50 = x' (ln 2)^(1/n); tails beyond range negligible
    psd = from_rrsb(12.0, 0.9, 1e-4, 5000.0, points=2000)
    assert psd.d50 == pytest.approx(12.0 * math.log(2) ** (1 / 0.9), rel=1e-4)


def test_lognormal_quantiles_match_closed_form():
    psd = from_lognormal(20.0, 0.7, 1e-3, 1e5, points=3000)
    # d84 = d50 exp(sigma) for a log-normal
    assert psd.d50 == pytest.approx(20.0, rel=1e-4)
    assert float(psd.quantile(0.841344746)) == pytest.approx(20 * math.exp(0.7), rel=1e-3)


@pytest.mark.parametrize(("x_prime", "n"), [(8.0, 0.8), (30.0, 1.3)])
def test_rrsb_fit_recovers_parameters(x_prime, n):
    psd = from_rrsb(x_prime, n, 1e-6, 1e4, points=300)
    fit = fit_rrsb(psd)
    assert fit.params["x_prime"] == pytest.approx(x_prime, rel=2e-3)
    assert fit.params["n"] == pytest.approx(n, rel=2e-3)
    assert fit.r2 > 0.9999 and fit.rmse < 1e-3


def test_lognormal_fit_recovers_parameters_and_rrsb_fit_is_worse():
    psd = from_lognormal(15.0, 0.9, 1e-2, 1e4, points=200)
    ln = fit_lognormal(psd)
    assert ln.params["d50"] == pytest.approx(15.0, rel=2e-3)
    assert ln.params["sigma"] == pytest.approx(0.9, rel=2e-3)
    assert fit_rrsb(psd).rmse > ln.rmse


def test_classes_cover_volume_and_use_geometric_mean():
    psd = from_rrsb(10, 1.0, 0.1, 100)
    edges = geometric_edges(1, 50, per_decade=5)
    cls = psd.classes(edges)
    assert cls.fraction.sum() + cls.below + cls.above == pytest.approx(1.0, abs=1e-12)
    assert cls.below == pytest.approx(float(psd.passing_at(1.0)))
    np.testing.assert_allclose(cls.diameter, np.sqrt(edges[:-1] * edges[1:]))
    # number fractions: n_k proportional to v_k / d_k^3
    nf = cls.number_fractions()
    ratio = nf / (cls.fraction / cls.diameter**3)
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-12)


def test_geometric_edges_end_exactly():
    e = geometric_edges(0.1, 500, per_decade=7)
    assert e[0] == 0.1 and e[-1] == pytest.approx(500)
    assert np.allclose(np.diff(np.log10(e)), np.log10(e[1] / e[0]))
    assert np.log10(e[1] / e[0]) <= 1 / 7 + 1e-12


def test_truncate_reports_removed_volume():
    psd = from_rrsb(10, 1.0, 0.1, 100)
    tr = psd.truncate(d_min=6.0)
    assert tr.removed_below == pytest.approx(float(psd.passing_at(6.0)))
    assert tr.removed_above == 0
    assert tr.psd.d_min == 6.0 and tr.psd.passing[0] == 0 and tr.psd.passing[-1] == 1
    # the kept curve is the original rescaled
    d = np.array([10.0, 20.0, 50.0])
    expect = (psd.passing_at(d) - tr.removed_below) / tr.kept
    np.testing.assert_allclose(tr.psd.passing_at(d), expect, rtol=1e-12)
    with pytest.raises(PSDError, match="no volume"):
        psd.truncate(d_min=200.0, d_max=300.0)


def test_blend_is_volume_weighted():
    a = from_rrsb(5, 1, 0.1, 50, name="a")
    b = from_rrsb(50, 1, 1, 500, name="b")
    m = blend([a, b], [0.3, 0.7])
    d = np.geomspace(0.2, 400, 17)
    np.testing.assert_allclose(m.passing_at(d), 0.3 * a.passing_at(d) + 0.7 * b.passing_at(d))
    with pytest.raises(PSDError, match="sum to"):
        blend([a, b], [0.3, 0.6])


def test_specific_surface_closed_forms():
    # a very narrow PSD around d: S = 6/d per um = 6e4/d cm2/cm3
    psd = PSD([10.0, 10.0001], [0, 1])
    assert psd.specific_surface() == pytest.approx(6e4 / 10.0, rel=1e-4)
    # log-uniform between a and b: S = 6 (1/a - 1/b) / ln(b/a) per um
    psd = PSD([1.0, 100.0], [0, 1])
    assert psd.specific_surface(density=2.0) == pytest.approx(
        6 * (1 - 0.01) / math.log(100) * 1e4 / 2.0
    )


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20), st.floats(0.001, 0.999))
def test_quantile_inverts_passing(increments, q):
    inc = np.array(increments) + 1e-3
    passing = np.concatenate([[0], np.cumsum(inc) / inc.sum()])
    sizes = np.geomspace(0.5, 800, passing.size)
    psd = PSD(sizes, passing)
    assert float(psd.passing_at(psd.quantile(q))) == pytest.approx(q, abs=1e-9)


@pytest.mark.parametrize(
    ("sizes", "passing", "match"),
    [
        ([1, 2, 2], [0, 0.5, 1], "not larger"),
        ([1, 2, 3], [0, 0.6, 0.5], "cannot decrease"),
        ([1, 2, 3], [0.1, 0.5, 1], "smallest size"),
        ([1, 2, 3], [0, 0.5, 0.9], "largest size"),
        ([1, float("nan"), 3], [0, 0.5, 1], "finite"),
        ([-1, 2, 3], [0, 0.5, 1], "> 0"),
    ],
)
def test_invalid_psd(sizes, passing, match):
    with pytest.raises(PSDError, match=match):
        PSD(sizes, passing)


# ---------------------------------------------------------------------- parser
def _render(sizes, values, delim, decimal, header_block, percent):
    fmt = (lambda v: f"{v:.10g}".replace(".", ",")) if decimal == "," else (lambda v: f"{v:.10g}")
    lines = []
    if header_block:
        lines += ["Instrument export", f"Sample{delim}test", "", f"size{delim}Q3"]
    scale = 100 if percent else 1
    for s, v in zip(sizes, values, strict=True):
        lines.append(f"{fmt(s)}{delim}{fmt(v * scale)}")
    return "\n".join(lines) + "\n"


curve = st.lists(st.floats(0.01, 1.0), min_size=2, max_size=30).map(
    lambda inc: np.concatenate([[0.0], np.cumsum(inc) / np.sum(inc)])
)


@settings(max_examples=80, deadline=None)
@given(
    curve,
    st.sampled_from([";", "\t", ","]),
    st.sampled_from([".", ","]),
    st.booleans(),
    st.booleans(),
)
def test_parser_round_trip(passing, delim, decimal, header_block, percent):
    if delim == "," and decimal == ",":
        delim = ";"
    sizes = np.geomspace(0.3, 700, passing.size)
    text = _render(sizes, passing, delim, decimal, header_block, percent)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        psd = parse_psd_table(text, decimal=decimal)
    np.testing.assert_allclose(psd.sizes, sizes, rtol=1e-9)
    np.testing.assert_allclose(psd.passing, passing, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(curve, st.data())
def test_parser_names_the_line_of_a_decreasing_value(passing, data):
    if passing.size < 4:
        return
    k = data.draw(st.integers(1, passing.size - 2))
    bad = passing.copy()
    bad[k] = passing[k - 1] - 0.5 * (passing[k] - passing[k - 1]) - 1e-3
    if bad[k] < 0:
        bad[k] = 0.0
        bad[k - 1] = 1e-3 if k - 1 > 0 else bad[k - 1]
        if k - 1 == 0:
            return
    sizes = np.geomspace(1, 100, passing.size)
    text = _render(sizes, bad, ";", ".", True, True)
    with pytest.raises(PSDError, match=r"line \d+: passing .* below the previous"):
        parse_psd_table(text, source="f.csv")


@settings(max_examples=100, deadline=None)
@given(st.text(alphabet=st.characters(codec="utf-8"), max_size=300))
def test_parser_never_raises_anything_but_psd_error(text):
    try:
        parse_psd_table(text)
    except PSDError:
        pass


def test_parser_errors_name_file_line_and_value():
    text = "size;Q3\n1;0\n2;abc\n3;100\n"
    with pytest.raises(PSDError, match=r"f\.csv, line 3: passing 'abc' is not a number"):
        parse_psd_table(text, source="f.csv")
    with pytest.raises(PSDError, match="above 100"):
        parse_psd_table("1;0\n2;50\n3;101\n", unit="percent")
    with pytest.raises(PSDError, match="not 100 %"):
        parse_psd_table("1;0\n2;50\n3;90\n")
    with pytest.raises(PSDError, match="mm"):
        parse_psd_table("0.001;0\n0.01;50\n0.1;100\n")
    with pytest.raises(PSDError, match="strictly increase"):
        parse_psd_table("1;0\n3;50\n2;100\n")


def test_parser_accepts_mm_descending_and_rounding():
    psd = parse_psd_table("0.5;100\n0.05;40\n0.001;0\n", size_unit="mm")
    np.testing.assert_allclose(psd.sizes, [1, 50, 500])
    assert psd.meta["reversed"]
    with pytest.warns(UserWarning, match="rescaled"):
        psd = parse_psd_table("1;0\n2;50\n3;99.8\n")
    assert psd.meta["rescaled_from"] == pytest.approx(0.998)


def test_parser_share_columns_and_names():
    text = "size,cum,share\n1,0,0\n2,30,30\n4,100,70\n"
    a = parse_psd_table(text, passing_col="cum")
    b = parse_psd_table(text, share_col="share")
    c = parse_psd_table("size,share\n1,30\n2,70\n4,0\n", share_col=1, share_bound="lower")
    for p in (b, c):
        np.testing.assert_allclose(p.passing, a.passing)
    with pytest.raises(PSDError, match="no column named 'Q3'"):
        parse_psd_table(text, passing_col="Q3")
    # a first share above 0 lies below the smallest size: kept in a class one class width
    # below (issue 26, item 3), not refused
    p = parse_psd_table("1,10\n2,90\n", share_col=1)
    np.testing.assert_allclose(p.sizes, [0.5, 1.0, 2.0])
    np.testing.assert_allclose(p.passing, [0.0, 0.1, 1.0])
    assert "10 % below the smallest size 1 um" in p.meta["below_lower_limit"]


def test_example_instrument_export_parses(tmp_path):
    f = EXAMPLES / "psd" / "laser_export_example.csv"
    by_share = read_psd(f, share_col=1, decimal=",")
    by_cum = read_psd(f, passing_col="Cumulative [%]", decimal=",")
    np.testing.assert_allclose(by_share.passing, by_cum.passing, atol=2e-4)
    assert 5 < by_cum.d50 < 12
    with pytest.raises(PSDError, match="no such file"):
        read_psd(tmp_path / "missing.csv")


def test_q3_density_plot_integrates_to_100_percent():
    import matplotlib

    matplotlib.use("Agg", force=False)  # the test process only; the library sets none
    import matplotlib.pyplot as plt

    from cempack.interfaces.plots import plot_density
    from cempack.psd import from_rrsb

    psd = from_rrsb(10.0, 1.0, 1.0, 100.0)
    ax = plot_density([psd])
    q = ax.lines[0].get_ydata()
    # 80 sizes evenly spaced in log10 d from 1 to 100: the sum of q x dlog telescopes to 100 %
    assert float(np.sum(q) * 2.0 / 79) == pytest.approx(100.0)
    plt.close(ax.figure)
