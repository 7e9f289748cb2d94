"""Population (mix -> particle list) and the paper's PC labelling."""

from __future__ import annotations

import numpy as np
import pytest

from cempack.errors import CempackError
from cempack.mix.materials import Material, Mix
from cempack.psd import from_rrsb
from cempack.simulation.population import assign_labels, build_population


@pytest.fixture(scope="module")
def mix():
    pc = Material("PC", 3.22, "cement", from_rrsb(10, 1.0, 0.1, 100), beta=0.6)
    qz = Material("QZ", 2.69, "inert", from_rrsb(60, 1.1, 0.5, 300), beta=0.6)
    return Mix([pc, qz], [0.3, 0.7])


@pytest.mark.parametrize("diameters", ["representative", "continuous"])
def test_volumes_match_targets(mix, diameters):
    pd, d_min, L = 0.75, 6.0, 300.0
    pop = build_population(mix, pd, d_min=d_min, box_edge=L, diameters=diameters, seed=1)
    # target per material: PD x V x f_m x (volume share at or above d_min), computed here
    for k, (m, f) in enumerate(zip(mix.materials, mix.fractions, strict=True)):
        share = 1 - float(m.psd.passing_at(d_min))
        assert pop.target_volume[k] == pytest.approx(pd * L**3 * f * share, rel=1e-12)
    # realised volumes, recomputed from the particle list
    vol = np.pi / 6 * (2 * pop.radii) ** 3
    realised = np.bincount(pop.material_index, vol, minlength=2)
    np.testing.assert_allclose(realised, pop.realised_volume)
    np.testing.assert_allclose(realised, pop.target_volume, rtol=2e-3)
    # counts table agrees with the list; everything within [d_min, d_max]
    np.testing.assert_array_equal(
        np.bincount(pop.class_index * 2 + pop.material_index, minlength=pop.counts.size),
        pop.counts.ravel(),
    )
    assert np.all(2 * pop.radii >= d_min - 1e-9) and np.all(2 * pop.radii <= pop.d_max + 1e-9)
    assert np.all(np.diff(pop.radii) <= 0)
    for k in range(pop.counts.shape[0]):
        d = 2 * pop.radii[pop.class_index == k]
        assert np.all((d >= pop.edges[k + 1] - 1e-9) & (d <= pop.edges[k] + 1e-9))


def test_representative_rounding_residual_is_below_half_a_finest_particle(mix):
    pop = build_population(mix, 0.7, d_min=6.0, d_max=120.0, box_edge=250.0)
    v_finest = np.pi / 6 * (2 * pop.radii.min()) ** 3
    assert np.all(np.abs(pop.realised_volume - pop.target_volume) <= 0.5 * v_finest + 1e-6)


def test_continuous_diameters_follow_the_psd(mix):
    # by volume, the particles of a material reproduce its PSD truncated at d_min
    pop = build_population(mix, 0.7, d_min=6.0, box_edge=400.0, diameters="continuous")
    qz = mix.materials[1].psd.truncate(d_min=6.0).psd
    d = 2 * pop.radii[pop.material_index == 1]
    v = d**3
    for size in (15.0, 40.0, 90.0):
        assert v[d <= size].sum() / v.sum() == pytest.approx(float(qz.passing_at(size)), abs=0.02)


def test_default_box_is_twice_d_max(mix):
    pop = build_population(mix, 0.7, d_min=20.0)
    assert pop.box_edge == pytest.approx(2 * 300.0)


def test_labels_follow_counts_per_class():
    rng = np.random.default_rng(0)
    cls = rng.integers(0, 4, 500)
    counts = np.array(
        [[np.sum(cls == k) // 3, np.sum(cls == k) - np.sum(cls == k) // 3] for k in range(4)]
    )
    lab = assign_labels(cls, counts, seed=3)
    for k in range(4):
        np.testing.assert_array_equal(np.bincount(lab[cls == k], minlength=2), counts[k])
    # random among the particles of a class, reproducible by seed
    assert not np.array_equal(lab, assign_labels(cls, counts, seed=4))
    np.testing.assert_array_equal(lab, assign_labels(cls, counts, seed=3))
    # a class cut short keeps a subset
    part = assign_labels(cls[:100], counts, seed=1)
    assert part.size == 100
    with pytest.raises(CempackError, match="more particles"):
        assign_labels(np.zeros(10, dtype=int), [[2, 3]], seed=0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"packing_density": 1.0}, "packing_density"),
        ({"packing_density": 0.7, "d_min": 0.006}, "mm"),
        ({"packing_density": 0.7, "box_edge": 100.0}, "smaller than the largest"),
        ({"packing_density": 0.7, "diameters": "exact"}, "diameters"),
    ],
)
def test_bad_population_input(mix, kwargs, match):
    with pytest.raises(CempackError, match=match):
        build_population(mix, **kwargs)


def test_finite_size_warning_names_the_sparse_coarse_classes(paper_materials):
    # the paper's geometry (box = 2 d_max): the coarsest classes hold a handful of particles
    from cempack.mix.materials import Mix

    pc = next(m for m in paper_materials if m.is_cement)
    quartz = next(m for m in paper_materials if "Quartz" in m.name)
    mix = Mix([pc, quartz], [0.28, 0.72])
    pop = build_population(mix, 0.737)
    w = pop.finite_size()
    assert w is not None
    # recount independently from the particle list
    big = pop.radii * 2 >= w["d_from_um"]
    assert w["n_particles"] == int(big.sum())
    vol = pop.radii**3
    assert w["share_of_solids"] == pytest.approx(vol[big].sum() / vol.sum(), rel=0.02)
    assert f"{w['n_particles']} particles" in w["message"]
    # a box eight times the paper's volume samples the coarse classes far better
    wide = build_population(mix, 0.737, box_edge=4000.0, d_min=20.0)
    w2 = wide.finite_size()
    assert wide.n > 0 and (w2 is None or w2["share_of_solids"] < w["share_of_solids"] / 2)


def test_truncation_drop_or_renormalize(paper_materials):
    # renormalize: each material's particles scale by 1 / (share within the cuts), so the
    # population carries the full packing density; drop: PD x the share within the cuts
    from cempack.mix.materials import Mix

    pc = next(m for m in paper_materials if m.is_cement)
    quartz = next(m for m in paper_materials if "Quartz" in m.name)
    mix = Mix([pc, quartz], [0.28, 0.72])
    kw = {"box_edge": 300.0, "d_max": 150.0}
    drop = build_population(mix, 0.7, **kw)
    ren = build_population(mix, 0.7, truncation="renormalize", **kw)
    for k, m in enumerate(mix.materials):
        q = m.psd.passing_at([6.0, 150.0])
        kept = q[1] - q[0]
        assert ren.target_volume[k] == pytest.approx(drop.target_volume[k] / kept)
        assert ren.counts[:, k].sum() == pytest.approx(drop.counts[:, k].sum() / kept, rel=0.01)
    assert ren.target_fraction == pytest.approx(0.7)
    assert drop.target_fraction < 0.7
    assert ren.summary()["truncation"] == "renormalize"
    with pytest.raises(CempackError, match="truncation"):
        build_population(mix, 0.7, truncation="clip", **kw)
