"""The paper's study: its seven pastes, Tables 2-4, and their reproduction.

The data of Tables 2, 3 and 4 are shipped in ``cempack/data/paper_pastes.csv`` (values as
printed). :func:`reproduce_paste` recomputes each paste's mix design with
:mod:`cempack.mix.paste`; :func:`strength_regressions` recomputes the paper's regressions of
compressive strength on the 100-NN PC distance and on w/c (paper, section 8 and Figures 5 and 7:
R2 = 0.677 and 0.360; the rounded table gives slightly different values).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from ..mix.cpm import DEFAULT_K
from ..mix.paste import Paste, paste_from_solids, paste_from_wc
from ..simulation.population import D_MIN, DEFAULT_CLASSES_PER_DECADE
from ..simulation.spacing import K_NEIGHBOURS
from ..strength.regression import LinearFit, linear_fit
from .paper_dmin import D_MIN_SERIES

__all__ = [
    "PaperPaste",
    "paper_pastes",
    "reproduce_paste",
    "strength_regressions",
    "PAPER_R2",
    "PAPER_AIR",
    "PAPER_PC_DENSITY",
    "PAPER_MATERIAL_FILES",
]

#: R2 printed in the paper: strength vs simulated 100NN distance (Fig. 7) and vs w/c (Fig. 5).
PAPER_R2 = {"nn100_um": 0.677, "wc": 0.360}
#: Air content assumed in the mix design (paper, Tables 2-3: 1.5 %).
PAPER_AIR = 0.015
#: Density of the CEM I 52.5 R (paper, Table 1).
PAPER_PC_DENSITY = 3.22
#: File stems of the five materials of paper Table 1 under ``examples/materials``.
PAPER_MATERIAL_FILES = (
    "cem_i_52_5_r",
    "betocarb_hp_gu",
    "ksm_minerals_conf",
    "fueller_z",
    "quartz_flour_w3",
)


@dataclass(frozen=True)
class PaperPaste:
    """One row of the paper's Tables 2-4 (as printed)."""

    mix: str
    series: str
    pc_fraction: float
    volume_pc_dm3: float
    mass_pc_kg: float
    mass_water_kg: float
    wc: float
    fresh_density_kg_m3: float
    air_percent: float
    pd_exp: float
    cs_mpa: float
    nn100_um: float

    @property
    def in_series(self) -> set[int]:
        """The series (1: constant w/c, 2: constant water) this paste belongs to."""
        return {int(s) for s in self.series.split("+")}


def _data_file() -> Path:
    return Path(str(resources.files("cempack") / "data" / "paper_pastes.csv"))


def paper_pastes() -> list[PaperPaste]:
    """The seven pastes of the paper, in the order of Table 4."""
    with _data_file().open(newline="") as fh:
        rows = list(csv.DictReader(ln for ln in fh if not ln.startswith("#")))
    out = []
    for r in rows:
        kw = {k: (v if k in ("mix", "series") else float(v)) for k, v in r.items()}
        out.append(PaperPaste(**kw))
    return out


def reproduce_paste(p: PaperPaste, reference: PaperPaste | None = None) -> Paste:
    """Recompute a paste's mix design from the paper's rules.

    Series 1 (and M_C28_0.60) from PC fraction, w/c and 1.5 % air; series 2 with the solid
    volume and water of the series' reference paste (M_C28_0.60, the first of
    :func:`paper_pastes`) held fixed.

    Parameters
    ----------
    p : PaperPaste
        The paste.
    reference : PaperPaste, optional
        The series' reference paste (default M_C28_0.60).
    """
    if 1 in p.in_series:
        return paste_from_wc(p.pc_fraction, p.wc, PAPER_AIR, PAPER_PC_DENSITY)
    ref = reference or paper_pastes()[0]
    base = paste_from_wc(ref.pc_fraction, ref.wc, PAPER_AIR, PAPER_PC_DENSITY)
    return paste_from_solids(
        p.pc_fraction, base.volume_solids_dm3, base.mass_water_kg, PAPER_AIR, PAPER_PC_DENSITY
    )


def strength_regressions(pastes: list[PaperPaste] | None = None) -> dict[str, LinearFit]:
    """Regressions of compressive strength on the 100NN PC distance and on w/c (Table 4).

    Parameters
    ----------
    pastes : list of PaperPaste, optional
        Default: the paper's seven.
    """
    pastes = pastes or paper_pastes()
    cs = [p.cs_mpa for p in pastes]
    return {
        "nn100_um": linear_fit(
            [p.nn100_um for p in pastes], cs, "100NN PC distance [µm]", "compressive strength [MPa]"
        ),
        "wc": linear_fit([p.wc for p in pastes], cs, "w/c [-]", "compressive strength [MPa]"),
    }


def default_materials_dir() -> Path:
    """The shipped example materials (also under ``examples/materials`` in the repository)."""
    return Path(str(resources.files("cempack") / "data" / "materials"))


def load_paper_materials(materials_dir: str | Path | None = None):
    """The five example materials of paper Table 1 (illustrative PSDs), PC first."""
    from ..io import load_material

    d = Path(materials_dir) if materials_dir is not None else default_materials_dir()
    return [load_material(d / f"{stem}.toml") for stem in PAPER_MATERIAL_FILES]


#: The paper's lattice of the centres (um, section 7).
LATTICE_UM = 1.0
#: Smallest diameter, in lattice steps, for which the study keeps the lattice: below it the
#: lattice is too coarse for the finest spheres (a 1 um lattice against 1 um spheres) and the
#: centres are continuous (docs/placement.md, "The lattice and fine cuts").
LATTICE_STEPS_PER_D_MIN = 3.0


def paper_pack_options(
    p: PaperPaste,
    *,
    seed: int = 0,
    box_edge: float | None = None,
    d_min: float = D_MIN,
    resolution: float | None | Literal["auto"] = "auto",
) -> dict[str, Any]:
    """The paper's placement for one paste (section 7), as the keys of a ``[pack]`` table
    (:meth:`cempack.simulation.PackOptions.from_dict`): PD from Table 4, d_min 6 um, a cube of
    2 x d_max, walls, 1 um lattice (continuous centres below a d_min of 3 um), largest first;
    stops (and says so) if the random placement
    jams.

    Parameters
    ----------
    p : PaperPaste
        The paste.
    seed : int
        Seed of the packing.
    box_edge : float, optional
        A smaller container (um) cuts the PSDs at ``box_edge / 2``, keeping the paper's
        ratio of container to largest particle (the cut volume is reported).
    d_min : float
        PSD cut (um).
    resolution : float, None or 'auto'
        Lattice of the centres (um), None for continuous positions; ``'auto'``: the paper's
        1 um where ``d_min`` is at least :data:`LATTICE_STEPS_PER_D_MIN` lattice steps,
        continuous below.

    Returns
    -------
    dict
    """
    if resolution == "auto":
        resolution = LATTICE_UM if d_min >= LATTICE_STEPS_PER_D_MIN * LATTICE_UM else None
    return {
        "packing_density": p.pd_exp,
        "d_min": d_min,
        "d_max": None if box_edge is None else box_edge / 2.0,
        "box_edge": box_edge,
        "boundary": "walls",
        "resolution": resolution,
        "diameters": "representative",
        "classes_per_decade": DEFAULT_CLASSES_PER_DECADE,
        "seed": seed,
        "on_jam": "stop",
    }


def run_study(
    out_dir: str | Path,
    materials_dir: str | Path | None = None,
    *,
    K: float = DEFAULT_K,
    d_min: float = D_MIN,
    box_edge: float | None = None,
    seeds: int = 1,
    k: int = K_NEIGHBOURS,
    simulate: bool = True,
    progress=None,
    structure: int = 0,
    itz: bool = False,
    series: bool = True,
) -> dict:
    """Reproduce the paper's study with the example materials and write a report.

    For each of the seven pastes: the mix design recomputed (Tables 2-3) next to the printed
    one; the densest filler blend at the paste's PC fraction by the CPM (section 3), its
    packing density and the paper-defined cement spacing factor; and, with ``simulate``, the
    packing at the measured PD (Table 4) as the paper does (section 7), the PC labels and the
    mean and std of the distances from each PC particle to its ``k`` nearest PC neighbours,
    next to the Poisson baseline and the paper's value, for ``seeds`` seeds. Then the
    regressions of strength on simulated spacing and on w/c (Figures 5 and 7). With
    ``structure`` (a number of label shuffles, >= 2), also the structure measures of every
    packing, their excess over number density and the strength analysis of
    :mod:`cempack.workflows.paper_structure`. With ``itz``, also each paste's ITZ around an
    aggregate grain (:func:`cempack.workflows.itz.paper_itz`, ``seeds`` seeds, the periodic
    box of ``box_edge`` or :data:`~cempack.workflows.itz.PAPER_ITZ_BOX`). With ``series`` and a
    ``d_min`` below the paper's 6 um, also the simulation at each coarser cut of
    :data:`~cempack.workflows.paper_dmin.D_MIN_SERIES` (:mod:`cempack.workflows.paper_dmin`).

    Writes ``paper.json``, ``report.md`` and figures into ``out_dir``; returns paper.json's
    content. ``progress(text)`` is called as each paste starts.
    """
    import numpy as np

    from .._files import OutputFolder
    from .._version import __version__
    from ..io import write_json, write_text
    from ..simulation.pack_label_measure import versions

    t_start = time.perf_counter()
    stages = {"design_and_cpm": 0.0, "population": 0.0, "placement": 0.0, "labels": 0.0}
    stages.update(spacing=0.0, figures_and_report=0.0)
    pastes = paper_pastes()
    mats = load_paper_materials(materials_dir)
    rows = []
    hist = {}
    mixes = []  # the densest filler blend of each paste, by the CPM (for the ITZ study too)
    for p in pastes:
        t0 = time.perf_counter()
        row = _design_row(p, mats, K)
        stages["design_and_cpm"] += time.perf_counter() - t0
        if simulate:
            mix = paper_mix(p, mats, K)
            mixes.append(mix)
            runs, first = _simulate_paste(
                p, mix, (seeds, box_edge, d_min, k, structure), stages, progress
            )
            if first is not None:
                hist[p.mix] = first
            row["simulation"] = {"mix": mix.to_dict(), "runs": runs, **_seed_summary(runs)}
        rows.append(row)
    fits = strength_regressions(pastes)
    materials = _material_rows(mats, d_min)
    result = {
        "cempack_version": __version__,
        "versions": versions(),
        "K": K,
        "d_min_um": d_min,
        "box_edge_um": box_edge if box_edge is not None else 2 * max(m.psd.d_max for m in mats),
        "k": k,
        "seeds": seeds if simulate else 0,
        "materials": materials,
        "pastes": rows,
        "regressions": {key: dict(f.to_dict(), paper_r2=PAPER_R2[key]) for key, f in fits.items()},
        "notes": [
            "Material PSDs are illustrative RRSB curves, not the paper's measurements.",
            "Mix designs use rho_pc = 3.22 g/cm3 and 1.5 % air (paper Tables 1-3).",
        ],
    }
    sim_ok = simulate and all(r["simulation"]["complete"] for r in rows)
    if sim_ok:
        from ..strength.regression import linear_fit

        xs = np.array([r["simulation"]["mean_um"] for r in rows])
        cs = np.array([p.cs_mpa for p in pastes])
        f = linear_fit(xs, cs, "simulated 100NN PC distance [µm]", "compressive strength [MPa]")
        result["regressions"]["simulated_nn_um"] = dict(f.to_dict(), paper_r2=PAPER_R2["nn100_um"])
        fits["simulated_nn_um"] = f
        if structure:
            from .paper_structure import study_section

            result["structure"] = study_section(rows, [float(v) for v in cs])
    if simulate and series and d_min < D_MIN_SERIES[0]:
        t0 = time.perf_counter()
        how = (seeds, box_edge, d_min, k)
        result["d_min_series"] = _d_min_series(pastes, mixes, rows, mats, how, progress)
        stages["d_min_series"] = time.perf_counter() - t0
    if simulate and itz:
        t0 = time.perf_counter()
        result["itz"] = _paper_itz(pastes, mixes, seeds, box_edge, d_min, progress)
        stages["itz"] = time.perf_counter() - t0
    from .report import write_paper_figures, write_paper_report

    # paper.json, the figures and the report are one unit: swapped in whole when complete,
    # the earlier study in out_dir intact until then
    with OutputFolder(out_dir) as out:
        t0 = time.perf_counter()
        figs = write_paper_figures(result, mats, pastes, fits, hist, out, d_min)
        stages["figures_and_report"] = time.perf_counter() - t0
        stages["total"] = time.perf_counter() - t_start
        result["timings_s"] = stages  # per stage, summed over the pastes ("Where the time went")
        write_text(out / "report.md", write_paper_report(result, figs))
        write_json(out / "paper.json", result)
    return result


def _d_min_series(pastes, mixes, rows, mats, how, progress):
    """The d_min series of the study (:mod:`cempack.workflows.paper_dmin`): the study's own
    cut from its ``rows``, each coarser cut of the series simulated for every paste with the
    same seeds. ``how = (seeds, box_edge, d_min, k)``."""
    from collections import defaultdict

    from .paper_dmin import cut_entry, series_cuts

    seeds, box_edge, d_min, k = how
    cs = [p.cs_mpa for p in pastes]
    out = [cut_entry(d_min, rows, cs, _material_rows(mats, d_min))]
    for cut in series_cuts(d_min):

        def note(text, cut=cut):
            if progress is not None:
                progress(f"{text}, d_min {cut:g} um")

        sims = []
        for p, mix in zip(pastes, mixes, strict=True):
            runs, _ = _simulate_paste(
                p, mix, (seeds, box_edge, cut, k, 0), defaultdict(float), note
            )
            sims.append({"mix": p.mix, "simulation": {"runs": runs, **_seed_summary(runs)}})
        out.append(cut_entry(cut, sims, cs, _material_rows(mats, cut)))
    return out


def _paper_itz(pastes, mixes, seeds, box_edge, d_min, progress):
    """paper.json's ``itz``: each paste (with the mix the study packed) around an aggregate
    grain (:func:`cempack.workflows.itz.paper_itz`)."""
    from .itz import paper_itz

    keys = [paper_pack_options(p, d_min=d_min) for p in pastes]
    return paper_itz(pastes, mixes, keys, seeds=seeds, box_edge=box_edge, progress=progress)


def _design_row(p, mats, K):
    """One paste's row of paper.json without the simulation: the mix design recomputed
    (Tables 2-3) beside the printed one, and the CPM-densest filler blend at its PC fraction
    (section 3) with the paper-defined cement spacing factor."""
    from ..mix.optimize import maximize_packing
    from ..mix.paste import cement_spacing_factor_paper

    design = reproduce_paste(p)
    best = maximize_packing(mats, K, fixed={0: p.pc_fraction})
    return {
        "mix": p.mix,
        "series": p.series,
        "pc_fraction": p.pc_fraction,
        "paper": {
            "volume_pc_dm3": p.volume_pc_dm3,
            "mass_pc_kg": p.mass_pc_kg,
            "mass_water_kg": p.mass_water_kg,
            "wc": p.wc,
            "pd_exp": p.pd_exp,
            "cs_mpa": p.cs_mpa,
            "nn100_um": p.nn100_um,
            "air_percent": p.air_percent,
        },
        "design": design.to_dict(),
        "cpm": {
            "K": K,
            "densest_filler_blend": best.to_dict()["fractions"],
            "phi": best.phi,
            "gamma": best.gamma,
            "csf_paper_definition": cement_spacing_factor_paper(
                design.volume_pc_dm3 / 1000.0, best.phi
            ),
        },
    }


def _material_rows(mats, d_min):
    """The materials of paper.json: their PSD statistics, the share above d_min and beta."""
    edges = _edges(mats)
    return [
        {
            "name": m.name,
            "role": m.role,
            "density": m.density,
            "d10_um": m.psd.d10,
            "d50_um": m.psd.d50,
            "d90_um": m.psd.d90,
            "d_max_um": m.psd.d_max,
            "specific_surface_cm2_g": m.psd.specific_surface(m.density),
            "volume_share_above_d_min": 1.0 - float(m.psd.passing_at(d_min)),
            "beta": m.beta_for(edges),
            "note": m.note,
        }
        for m in mats
    ]


def _simulate_paste(p, mix, how, stages, progress):
    """The paper's packing of one paste for each seed (section 7), measured unless jammed:
    the entries of paper.json's ``runs`` and the spacing of seed 0 (for the histogram).
    ``how = (seeds, box_edge, d_min, k, structure)``; ``structure``: label shuffles of the
    structure measures (0: none)."""
    from ..simulation.pack_label_measure import MeasureOptions, PackOptions, simulate

    seeds, box_edge, d_min, k, structure = how

    runs, first = [], None
    for s in range(seeds):
        if progress is not None:
            progress(f"{p.mix}, seed {s}")
        opts = PackOptions.from_dict(paper_pack_options(p, seed=s, box_edge=box_edge, d_min=d_min))
        # never report spacing from an incomplete packing
        packed = simulate(mix, opts, MeasureOptions(k=k, jammed="skip"))
        for key in ("population", "placement", "labels", "spacing"):
            stages[key] += packed.timings.get(key, 0.0)
        pk = packed.packing
        entry = {
            "seed": s,
            "n_requested": packed.population.n,
            "n_placed": pk.n,
            "n_pc": int(packed.is_pc.sum()),
            "requested_solid_fraction": packed.population.target_fraction,
            "realised_solid_fraction": pk.packing_fraction,
            "box_edge_um": pk.box_edge,
            "resolution_um": pk.resolution,
            "jammed": pk.jammed,
            "jam": pk.jam,
            "finite_size": packed.population.finite_size(),
            "seconds": packed.timings["total"],
        }
        if packed.spacing is not None:
            entry["spacing"] = packed.spacing.to_dict()
            if s == 0:
                first = packed.spacing
            if structure:
                from .paper_structure import seed_entry

                t0 = time.perf_counter()
                entry["structure"] = seed_entry(packed, structure, s)
                stages["structure"] = stages.get("structure", 0.0) + time.perf_counter() - t0
        runs.append(entry)
    return runs, first


def _seed_summary(runs: list[dict]) -> dict:
    import numpy as np

    done = [r for r in runs if "spacing" in r]
    if len(done) < len(runs):
        return {"complete": False}
    means = np.array([r["spacing"]["mean_um"] for r in done])
    stds = np.array([r["spacing"]["std_um"] for r in done])
    return {
        "complete": True,
        "mean_um": float(means.mean()),
        "std_um": float(stds.mean()),
        "seed_to_seed_std_um": float(means.std(ddof=1)) if means.size > 1 else None,
        "guarded_mean_um": float(np.mean([r["spacing"]["guarded"]["mean_um"] for r in done])),
        "poisson_baseline_um": float(np.mean([r["spacing"]["poisson_baseline_um"] for r in done])),
        "ratio_to_baseline": float(np.mean([r["spacing"]["ratio_to_baseline"] for r in done])),
    }


def _edges(mats):
    from ..mix.materials import Mix

    return Mix(mats, [1.0 / len(mats)] * len(mats)).edges()


def paper_mix(p: PaperPaste, materials=None, K: float = DEFAULT_K, decimals: int = 3):
    """The solid blend used for a paste: its PC fraction, and the filler blend of maximum CPM
    packing density at that PC fraction (the paper does not give its filler split).

    Fractions are rounded to ``decimals`` (the largest filler absorbs the rounding).
    """
    import numpy as np

    from ..mix.materials import Mix
    from ..mix.optimize import maximize_packing

    mats = materials if materials is not None else load_paper_materials()
    best = maximize_packing(mats, K, fixed={0: p.pc_fraction})
    f = np.round(best.fractions, decimals)
    f[0] = p.pc_fraction
    k = 1 + int(np.argmax(f[1:]))
    f[k] = round(1.0 - f.sum() + f[k], decimals)
    keep = [0] + [i for i in range(1, len(mats)) if f[i] > 0]
    return Mix([mats[i] for i in keep], [float(f[i]) for i in keep], name=p.mix)


def paper_pack_toml(p: PaperPaste, mix, material_dir: str = "../materials") -> str:
    """Text of ``examples/paper/<mix>.toml`` for one paste (TOML written by tomli-w).

    Parameters
    ----------
    p : PaperPaste
        The paste.
    mix : Mix
        Its solid blend (:func:`paper_mix`).
    material_dir : str
        Folder of the material files, relative to the config.

    Returns
    -------
    str
    """
    import tomli_w

    stems = {name: stem for stem, name in load_paper_materials_by_stem().items()}
    header = [
        f"# Paste {p.mix} of the paper (series {p.series}): solid PC fraction {p.pc_fraction:g}",
        f"# (Tables 2-3), packing density {p.pd_exp:g} (Table 4, measured after Lowke et al.).",
        "# Filler blend: the densest by the CPM (K = 9) at this PC fraction among the example",
        "# materials (the paper does not give its split); made by",
        "# cempack.workflows.paper.paper_mix.",
        "# The container, d_min and placement are the paper's (section 7): walls, centres on",
        "# a 1 um lattice, PSDs cut below 6 um; on_jam = 'stop' reports how far it gets.",
        "# Keys: docs/configuration.md.",
    ]
    opts = paper_pack_options(p)
    pack = {k: v for k, v in opts.items() if v is not None}
    data = {
        "pack": pack,
        "mix": {
            "name": p.mix,
            "components": [
                {"material": f"{material_dir}/{stems[m.name]}.toml", "fraction": float(f)}
                for m, f in zip(mix.materials, mix.fractions, strict=True)
            ],
        },
    }
    return "\n".join(header) + "\n" + tomli_w.dumps(data)


def load_paper_materials_by_stem() -> dict[str, str]:
    """{file stem: material name} of the shipped example materials."""
    mats = load_paper_materials()
    return {stem: m.name for stem, m in zip(PAPER_MATERIAL_FILES, mats, strict=True)}
