"""The paper's study: its seven pastes, Tables 2-4, and their reproduction.

The data of Tables 2, 3 and 4 are shipped in ``cempack/data/paper_pastes.csv`` (values as
printed). :func:`reproduce_paste` recomputes each paste's mix design with
:mod:`cempack.paste`; :func:`strength_regressions` recomputes the paper's regressions of
compressive strength on the 100-NN PC distance and on w/c (paper, section 8 and Figures 5 and 7:
R2 = 0.677 and 0.360; the rounded table gives slightly different values).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .paste import Paste, paste_from_solids, paste_from_wc
from .stats import LinearFit, linear_fit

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
    """
    if 1 in p.in_series:
        return paste_from_wc(p.pc_fraction, p.wc, PAPER_AIR, PAPER_PC_DENSITY)
    ref = reference or paper_pastes()[0]
    base = paste_from_wc(ref.pc_fraction, ref.wc, PAPER_AIR, PAPER_PC_DENSITY)
    return paste_from_solids(
        p.pc_fraction, base.volume_solids_dm3, base.mass_water_kg, PAPER_AIR, PAPER_PC_DENSITY
    )


def strength_regressions(pastes: list[PaperPaste] | None = None) -> dict[str, LinearFit]:
    """Regressions of compressive strength on the 100NN PC distance and on w/c (Table 4)."""
    pastes = pastes or paper_pastes()
    cs = [p.cs_mpa for p in pastes]
    return {
        "nn100_um": linear_fit(
            [p.nn100_um for p in pastes], cs, "100NN PC distance [um]", "compressive strength [MPa]"
        ),
        "wc": linear_fit([p.wc for p in pastes], cs, "w/c [-]", "compressive strength [MPa]"),
    }


def default_materials_dir() -> Path:
    """The shipped example materials (also under ``examples/materials`` in the repository)."""
    return Path(str(resources.files("cempack") / "data" / "materials"))


def load_paper_materials(materials_dir: str | Path | None = None):
    """The five example materials of paper Table 1 (illustrative PSDs), PC first."""
    from .io import load_material

    d = Path(materials_dir) if materials_dir is not None else default_materials_dir()
    return [load_material(d / f"{stem}.toml") for stem in PAPER_MATERIAL_FILES]


def run_study(
    out_dir: str | Path,
    materials_dir: str | Path | None = None,
    K: float = 9.0,
    d_min: float = 6.0,
) -> dict:
    """Reproduce the analytic part of the paper's study and write a report.

    For each of the seven pastes: the mix design recomputed (Tables 2-3) next to the printed
    one; the densest blend of the four fillers at the paste's PC fraction by the CPM
    (section 3) with its packing density and the paper-defined cement spacing factor; and the
    regressions of strength on the 100NN distance and on w/c (Figures 5 and 7).

    Writes ``paper.json``, ``report.md``, ``grading_curves.png`` and ``regressions.png`` into
    ``out_dir`` and returns the content of ``paper.json``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import __version__
    from .io import write_json
    from .optimize import maximize_packing
    from .paste import cement_spacing_factor_paper
    from .psd import plot_grading

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pastes = paper_pastes()
    mats = load_paper_materials(materials_dir)
    rows = []
    for p in pastes:
        design = reproduce_paste(p)
        best = maximize_packing(mats, K, fixed={0: p.pc_fraction})
        rows.append(
            {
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
        )
    fits = strength_regressions(pastes)
    materials = []
    edges = _edges(mats)
    for m in mats:
        materials.append(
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
        )
    result = {
        "cempack_version": __version__,
        "K": K,
        "d_min_um": d_min,
        "materials": materials,
        "pastes": rows,
        "regressions": {k: dict(f.to_dict(), paper_r2=PAPER_R2[k]) for k, f in fits.items()},
        "notes": [
            "Material PSDs are illustrative RRSB curves, not the paper's measurements.",
            "Mix designs use rho_pc = 3.22 g/cm3 and 1.5 % air (paper Tables 1-3).",
        ],
    }
    write_json(out / "paper.json", result)

    ax = plot_grading([m.psd for m in mats], d_min=d_min)
    mix28 = rows[0]["cpm"]["densest_filler_blend"]
    from .psd import blend

    bl = blend([m.psd for m in mats], [mix28[m.name] for m in mats], name="densest PC28 blend")
    ax.semilogx(bl.sizes, 100 * bl.passing, "k--", lw=2, label=bl.name)
    ax.legend(fontsize=8)
    ax.set_title("Grading curves of the example materials (illustrative)")
    ax.figure.tight_layout()
    ax.figure.savefig(out / "grading_curves.png", dpi=120)
    plt.close(ax.figure)

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key in zip(axes, ("nn100_um", "wc"), strict=True):
        x = [getattr(p, key) for p in pastes]
        fits[key].plot(x, [p.cs_mpa for p in pastes], ax=ax, labels=[p.mix for p in pastes])
        ax.set_title(f"R² = {fits[key].r2:.3f} (paper: {PAPER_R2[key]:.3f})")
    fig.tight_layout()
    fig.savefig(out / "regressions.png", dpi=120)
    plt.close(fig)

    (out / "report.md").write_text(_report(result))
    return result


def _edges(mats):
    from .materials import Mix

    return Mix(mats, [1.0 / len(mats)] * len(mats)).edges()


def _report(r: dict) -> str:
    lines = [
        "# cempack: reproduction of the paper's study",
        "",
        "Random dense packing of continuous distributions of spherical particles - use of",
        "particle packing model and discrete-particle-method to predict particle spacing factors.",
        "",
        f"cempack {r['cempack_version']}. Material PSDs are illustrative (see the materials",
        "table), so packing densities are those of the example materials, not of the paper's.",
        "",
        "## Mix design per m3 (paper Tables 2-3, recomputed)",
        "",
        "| mix | series | PC frac | V_pc dm3 (paper) | m_pc kg (paper) | m_w kg (paper) "
        "| w/c (paper) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in r["pastes"]:
        d, p = row["design"], row["paper"]
        lines.append(
            f"| {row['mix']} | {row['series']} | {row['pc_fraction']:.2f} "
            f"| {d['volume_pc_dm3']:.2f} ({p['volume_pc_dm3']:.2f}) "
            f"| {d['mass_pc_kg']:.2f} ({p['mass_pc_kg']:.2f}) "
            f"| {d['mass_water_kg']:.2f} ({p['mass_water_kg']:.2f}) "
            f"| {d['wc']:.3f} ({p['wc']:.3f}) |"
        )
    lines += [
        "",
        f"## CPM packing density (K = {r['K']:g}) of the densest filler blend per PC fraction",
        "",
        "| mix | PC frac | densest filler blend | gamma | Phi | CSF (paper def.) "
        "| PD measured (paper) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in r["pastes"]:
        c = row["cpm"]
        blend_txt = ", ".join(
            f"{k.split()[0]} {v:.2f}"
            for k, v in c["densest_filler_blend"].items()
            if v > 0.005 and k != "CEM I 52.5 R"
        )
        lines.append(
            f"| {row['mix']} | {row['pc_fraction']:.2f} | {blend_txt} | {c['gamma']:.4f} "
            f"| {c['phi']:.4f} | {c['csf_paper_definition']:.4f} | {row['paper']['pd_exp']:.3f} |"
        )
    lines += [
        "",
        "CSF (paper def.) is the PC volume fraction of the paste divided by the packing "
        "density, the sentence the paper uses for Fennis's cement spacing factor; it is not "
        "Fennis's CIPM-based CSF.",
        "",
        "## Strength regressions (paper Table 4, Figures 5 and 7)",
        "",
        "| x | slope | intercept | R2 | R2 in the paper |",
        "|---|---|---|---|---|",
    ]
    for _k, f in r["regressions"].items():
        lines.append(
            f"| {f['x_name']} | {f['slope']:.3f} +- {f['slope_stderr']:.3f} "
            f"| {f['intercept']:.2f} | {f['r2']:.3f} | {f['paper_r2']:.3f} |"
        )
    lines += [
        "",
        "The R2 values recomputed from the rounded Table 4 differ slightly from the printed ones.",
        "",
        "## Materials (illustrative PSDs)",
        "",
        "| material | role | density | d10 | d50 | d90 | d_max um | S (spheres) cm2/g | beta "
        "| share >= d_min |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in r["materials"]:
        lines.append(
            f"| {m['name']} | {m['role']} | {m['density']:.2f} | {m['d10_um']:.2f} "
            f"| {m['d50_um']:.2f} | {m['d90_um']:.2f} | {m['d_max_um']:.0f} "
            f"| {m['specific_surface_cm2_g']:.0f} | {m['beta']:.4f} "
            f"| {m['volume_share_above_d_min']:.3f} |"
        )
    lines += [
        "",
        "![grading curves](grading_curves.png)",
        "",
        "![regressions](regressions.png)",
        "",
    ]
    return "\n".join(lines)


def paper_mix(p: PaperPaste, materials=None, K: float = 9.0, decimals: int = 3):
    """The solid blend used for a paste: its PC fraction, and the filler blend of maximum CPM
    packing density at that PC fraction (the paper does not give its filler split).

    Fractions are rounded to ``decimals`` (the largest filler absorbs the rounding).
    """
    import numpy as np

    from .materials import Mix
    from .optimize import maximize_packing

    mats = materials if materials is not None else load_paper_materials()
    best = maximize_packing(mats, K, fixed={0: p.pc_fraction})
    f = np.round(best.fractions, decimals)
    f[0] = p.pc_fraction
    k = 1 + int(np.argmax(f[1:]))
    f[k] = round(1.0 - f.sum() + f[k], decimals)
    keep = [0] + [i for i in range(1, len(mats)) if f[i] > 0]
    return Mix([mats[i] for i in keep], [float(f[i]) for i in keep], name=p.mix)


def paper_pack_toml(p: PaperPaste, mix, material_dir: str = "../materials") -> str:
    """Text of ``examples/paper/<mix>.toml`` for one paste."""
    stems = {name: stem for stem, name in load_paper_materials_by_stem().items()}
    lines = [
        f"# Paste {p.mix} of the paper (series {p.series}): solid PC fraction {p.pc_fraction:g}",
        f"# (Tables 2-3), packing density {p.pd_exp:g} (Table 4, measured after Lowke et al.).",
        "# Filler blend: the densest by the CPM (K = 9) at this PC fraction among the example",
        "# materials (the paper does not give its split); made by cempack.paper.paper_mix.",
        "# The container, d_min and placement are the paper's (section 7).",
        "[pack]",
        f"packing_density = {p.pd_exp:g}",
        "d_min = 6.0                  # um, PSDs cut below",
        'boundary = "walls"          # each centre at least its radius from every wall',
        "resolution = 1.0             # um lattice for the centres",
        'diameters = "representative"',
        "classes_per_decade = 10",
        "seed = 0",
        'on_jam = "stop"              # report how far the random placement gets',
        "",
        "[mix]",
        f'name = "{p.mix}"',
    ]
    for m, f in zip(mix.materials, mix.fractions, strict=True):
        lines += [
            "",
            "[[mix.components]]",
            f'material = "{material_dir}/{stems[m.name]}.toml"',
            f"fraction = {f:g}",
        ]
    return "\n".join(lines) + "\n"


def load_paper_materials_by_stem() -> dict[str, str]:
    """{file stem: material name} of the shipped example materials."""
    mats = load_paper_materials()
    return {stem: m.name for stem, m in zip(PAPER_MATERIAL_FILES, mats, strict=True)}
