"""Materials, mixes and their files."""

from __future__ import annotations

import numpy as np
import pytest

from cempack.errors import CempackError, ConfigError
from cempack.io import load_material, load_mix
from cempack.mix.materials import Material, Mix
from cempack.psd import from_rrsb

from .conftest import EXAMPLES


def test_example_materials_match_paper_table_1(paper_materials):
    # densities from the paper, Table 1
    expect = {
        "CEM I 52.5 R": 3.22,
        "Betocarb HP-GU": 2.84,
        "KSM Minerals Conf": 2.85,
        "Fueller Z": 2.81,
        "Quartz flour W3": 2.69,
    }
    assert {m.name: m.density for m in paper_materials} == expect
    assert [m.role for m in paper_materials].count("cement") == 1
    assert max(m.psd.d_max for m in paper_materials) == pytest.approx(500)  # container 2 x 500
    for m in paper_materials:
        assert "llustrative" in m.note


def test_calibrated_beta_reproduces_measured_packing(paper_materials):
    for m in paper_materials:
        mix = Mix([m], [1.0], classes_per_decade=7)
        assert mix.packing_density(m.packing_K) == pytest.approx(m.packing_density, abs=1e-9)


def test_mix_validation():
    psd = from_rrsb(10, 1, 0.5, 100)
    a = Material("a", 3.1, "cement", psd, beta=0.6)
    b = Material("b", 2.7, "inert", psd, beta=0.6)
    with pytest.raises(CempackError, match="sum to 0.9"):
        Mix([a, b], [0.3, 0.6])
    with pytest.raises(CempackError, match="28 % is 0.28"):
        Mix([a, b], [28, -27])
    with pytest.raises(CempackError, match="appears twice"):
        Mix([a, a], [0.5, 0.5])
    with pytest.raises(CempackError, match="g/cm3"):
        Material("c", 3220, "cement", psd, beta=0.6)
    with pytest.raises(CempackError, match="either beta"):
        Material("c", 3.2, "cement", psd)


def test_mix_splitting_a_material_changes_nothing():
    psd = from_rrsb(10, 1, 0.5, 100)
    a = Material("a", 3.1, "cement", psd, beta=0.6)
    a2 = Material("a2", 3.1, "cement", psd, beta=0.6)
    b = Material("b", 2.7, "inert", from_rrsb(60, 1, 1, 500), beta=0.65)
    one = Mix([a, b], [0.4, 0.6]).packing_density()
    two = Mix([a, a2, b], [0.1, 0.3, 0.6]).packing_density()
    assert one == pytest.approx(two, rel=1e-12)


def test_load_example_mix():
    mix, K = load_mix(EXAMPLES / "mixes" / "pc28_five_materials.toml")
    assert K == 9.0 and mix.pc_fraction == pytest.approx(0.28)
    phi = mix.packing_density(K)
    assert 0.5 < phi < mix.cpm(K).gamma < 1
    cls = mix.classes()
    assert cls.y.sum() == pytest.approx(1)
    np.testing.assert_allclose(np.bincount(cls.material, cls.y), mix.fractions)


def _write(tmp_path, text, name="m.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = """
[material]
name = "x"
density = 2.7
role = "inert"
[material.packing]
beta = 0.6
[material.psd]
model = "rrsb"
x_prime = 10
n = 1
d_lo = 0.1
d_hi = 100
"""


def test_material_file_errors_name_the_field(tmp_path):
    assert load_material(_write(tmp_path, GOOD)).name == "x"
    cases = [
        (GOOD.replace("density = 2.7", "densty = 2.7"), "unknown field 'material.densty'"),
        (GOOD.replace('role = "inert"', 'role = "filler"'), "material.role"),
        (GOOD.replace("beta = 0.6", "beta = 1.2"), "material.packing.beta"),
        (GOOD.replace("x_prime = 10", ""), "needs x_prime and n"),
        (GOOD.replace("density = 2.7", "density = nan"), "material.density"),
        ("[material\n", "not valid TOML"),
    ]
    for text, match in cases:
        with pytest.raises(ConfigError, match=match):
            load_material(_write(tmp_path, text))


def test_mix_file_unknown_material(tmp_path):
    p = _write(
        tmp_path, '[mix]\n[[mix.components]]\nmaterial = "nope"\nfraction = 1.0\n', "mix.toml"
    )
    with pytest.raises(ConfigError, match=r"mix\.components\[0\]\.material: no material file"):
        load_mix(p)
