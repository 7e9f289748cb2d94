"""Compaction-test extrapolation and strength regressions."""

from __future__ import annotations

import numpy as np
import pytest

from cempack.errors import CempackError
from cempack.mix.compaction import fit_compaction, read_compaction
from cempack.strength import linear_fit
from cempack.workflows.paper import PAPER_R2, strength_regressions

from .conftest import EXAMPLES


def test_quadratic_extrapolation_recovers_a_known_parabola():
    p = np.array([2.0, 4.0, 10.0, 40.0])
    phi = 0.74 + 0.002 * p - 1e-5 * p**2
    vs = np.full(4, 50.0)
    vw = vs / phi - vs  # phi = Vs / (Vs + Vw)
    fit = fit_compaction(p, vs, vw)
    assert fit.packing_density_at_zero == pytest.approx(0.74, abs=1e-10)
    np.testing.assert_allclose(fit.coefficients, (0.74, 0.002, -1e-5), atol=1e-10)
    np.testing.assert_allclose(fit.packing_density, phi)


def test_compaction_errors():
    with pytest.raises(CempackError, match="three different pressures"):
        fit_compaction([2, 4, 4], [1, 1, 1], [0.3, 0.3, 0.3])
    with pytest.raises(CempackError, match="volume_water of test 2"):
        fit_compaction([2, 4, 10], [1, 1, 1], [0.3, -0.1, 0.3])
    with pytest.raises(CempackError, match="volume_solids of test 1"):
        fit_compaction([2, 4, 10], [0, 1, 1], [0.3, 0.3, 0.3])


def test_example_compaction_file():
    fit = read_compaction(EXAMPLES / "compaction_example.csv")
    assert fit.pressure_mpa.size == 4
    assert 0.6 < fit.packing_density_at_zero < fit.packing_density.max()


def test_linear_fit_matches_polyfit():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 10, 20)
    y = 3 - 2 * x + rng.normal(0, 0.5, 20)
    fit = linear_fit(x, y)
    slope, intercept = np.polyfit(x, y, 1)
    assert fit.slope == pytest.approx(slope) and fit.intercept == pytest.approx(intercept)
    r2 = 1 - np.sum((y - fit.predict(x)) ** 2) / np.sum((y - y.mean()) ** 2)
    assert fit.r2 == pytest.approx(r2)
    assert fit.inverse(fit.predict(4.0)) == pytest.approx(4.0)


def test_linear_fit_errors():
    with pytest.raises(CempackError, match="at least 3"):
        linear_fit([1, 2], [1, 2])
    with pytest.raises(CempackError, match="constant"):
        linear_fit([1, 1, 1], [1, 2, 3])
    with pytest.raises(CempackError, match="not a number"):
        linear_fit([1, 2, float("nan")], [1, 2, 3])


def test_paper_r2_from_table_4():
    # The paper prints R2 = 0.677 (strength vs 100NN distance, Fig. 7) and 0.360 (vs w/c,
    # Fig. 5). Recomputed from the rounded Table 4: 0.674 and 0.358.
    fits = strength_regressions()
    assert fits["nn100_um"].r2 == pytest.approx(PAPER_R2["nn100_um"], abs=0.005)
    assert fits["wc"].r2 == pytest.approx(PAPER_R2["wc"], abs=0.005)
    assert round(fits["nn100_um"].r2, 3) == 0.674
    assert round(fits["wc"].r2, 3) == 0.358
    # strength falls as the spacing grows (the paper's finding)
    assert fits["nn100_um"].slope < 0
