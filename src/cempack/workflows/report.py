"""Figures and the Markdown report of the paper's study (:func:`cempack.workflows.paper.run_study`).

The figures are drawn by :mod:`cempack.interfaces.plots`; the report quotes only numbers it
computed.
"""

from __future__ import annotations

from pathlib import Path

from ._summary import cell


def write_paper_figures(result, mats, pastes, fits, hist, out: Path, d_min: float) -> dict:
    """Grading curves, the Table 4 regressions and, with a simulation, figures like the
    paper's 6 (mean +- std per mix) and 7 (strength against simulated spacing)."""
    import matplotlib.pyplot as plt

    from ..interfaces.plots import (
        plot_density,
        plot_grading,
        plot_histograms,
        plot_mean_std,
        save_figure,
    )
    from ..psd import blend

    files = {}
    fig, (ax, ax_q) = plt.subplots(1, 2, figsize=(12, 4.5))
    plot_grading([m.psd for m in mats], ax=ax, d_min=d_min)
    mix28 = result["pastes"][0]["cpm"]["densest_filler_blend"]
    bl = blend([m.psd for m in mats], [mix28[m.name] for m in mats], name="densest PC28 blend")
    ax.semilogx(bl.sizes, 100 * bl.passing, "k--", lw=2, label=bl.name)
    ax.legend(fontsize=8)
    ax.set_title("Grading curves of the example materials (illustrative)", fontsize=9)
    plot_density([m.psd for m in mats] + [bl], ax=ax_q)
    ax_q.set_title("q3 densities of the same curves", fontsize=9)
    save_figure(fig, out / "grading_curves.png")
    files["grading"] = "grading_curves.png"

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key in zip(axes, ("nn100_um", "wc"), strict=True):
        x = [getattr(p, key) for p in pastes]
        fits[key].plot(x, [p.cs_mpa for p in pastes], ax=ax, labels=[p.mix for p in pastes])
        ax.set_title(
            f"paper's Table 4: R² = {fits[key].r2:.3f} (printed "
            f"{result['regressions'][key]['paper_r2']:.3f})",
            fontsize=9,
        )
    save_figure(fig, out / "regressions_table4.png")
    files["regressions_table4"] = "regressions_table4.png"

    if "simulated_nn_um" in fits:
        rows = result["pastes"]
        names = [r["mix"] for r in rows]
        ax = plot_mean_std(
            names,
            [r["simulation"]["mean_um"] for r in rows],
            [r["simulation"]["std_um"] for r in rows],
            reference=[p.nn100_um for p in pastes],
            reference_label="paper (Table 4)",
        )
        ax.set_title("Mean +- std of the 100-NN PC distance (cf. paper Fig. 6)", fontsize=9)
        save_figure(ax, out / "fig6_spacing.png")
        files["fig6"] = "fig6_spacing.png"

        f = fits["simulated_nn_um"]
        xs = [r["simulation"]["mean_um"] for r in rows]
        ax = f.plot(xs, [p.cs_mpa for p in pastes], labels=names)
        ax.set_title(
            f"Strength vs simulated spacing (cf. paper Fig. 7): R² = {f.r2:.3f}", fontsize=9
        )
        save_figure(ax, out / "fig7_strength_vs_spacing.png")
        files["fig7"] = "fig7_strength_vs_spacing.png"

        ax = plot_histograms(list(hist.values()), list(hist.keys()))
        ax.set_title("Distances to the 100 nearest PC neighbours, seed 0", fontsize=9)
        save_figure(ax, out / "spacing_histograms.png")
        files["histograms"] = "spacing_histograms.png"
    if "d_min_series" in result:
        from .paper_dmin import plot_series

        ax = plot_series(result["d_min_series"])
        ax.set_title("100-NN PC distance over its Poisson baseline, by PSD cut", fontsize=9)
        save_figure(ax, out / "d_min_series.png")
        files["d_min_series"] = "d_min_series.png"
    return files


def _simulation_section(r: dict) -> list[str]:
    """The report's section on the packing simulation and the k-NN PC spacing (paper,
    section 7): one table row per paste, and a note where the container holds few coarse
    particles."""
    lines = [
        f"## Packing simulation (paper section 7) and {r['k']}-NN PC spacing",
        "",
        f"Each paste at its measured PD (Table 4), PSDs cut at d_min = {r['d_min_um']:g} um, "
        f"a {r['box_edge_um']:g} um cube with walls, centres on a 1 um lattice, largest "
        f"first, PC labels drawn per size class; {r['seeds']} seed(s). Distances are "
        "centre to centre; *mean* and *std* pool all N x k distances (the paper's "
        "figures); *guarded* keeps only PC particles farther from every wall than their "
        "k-th neighbour; *baseline* is the Poisson mean at the same PC number density.",
        "",
        "| mix | N placed / requested | solid fraction | PC particles | mean +- std um "
        "| seed-to-seed std | guarded mean | baseline | ratio | paper um | CS MPa |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in r["pastes"]:
        sim = row["simulation"]
        run0 = sim["runs"][0]
        if not sim["complete"]:
            lines.append(
                f"| {row['mix']} | {run0['n_placed']:,} / {run0['n_requested']:,} | "
                f"{run0['realised_solid_fraction']:.4f} of "
                f"{run0['requested_solid_fraction']:.4f} | - | jammed: "
                f"{(run0['jam'] or {}).get('message', 'incomplete')} | | | | | "
                f"{row['paper']['nn100_um']:.2f} | {row['paper']['cs_mpa']:.2f} |"
            )
            continue
        lines.append(
            f"| {row['mix']} | {run0['n_placed']:,} / {run0['n_requested']:,} "
            f"| {run0['realised_solid_fraction']:.4f} | {run0['n_pc']:,} "
            f"| {sim['mean_um']:.2f} +- {sim['std_um']:.2f} "
            f"| {cell(sim['seed_to_seed_std_um'], '.3f')} | {sim['guarded_mean_um']:.2f} "
            f"| {sim['poisson_baseline_um']:.2f} | {sim['ratio_to_baseline']:.3f} "
            f"| {row['paper']['nn100_um']:.2f} | {row['paper']['cs_mpa']:.2f} |"
        )
    lines.append("")
    lines += _solid_fraction_note(r)
    sparse = [
        (row["mix"], row["simulation"]["runs"][0].get("finite_size"))
        for row in r["pastes"]
        if row["simulation"]["runs"][0].get("finite_size")
    ]
    if sparse:
        lines += [
            "**Finite size.** In this container the coarsest size classes hold few "
            "particles (fewer than 20 per class): "
            + "; ".join(
                f"{mix}: {w['n_particles']} particles of {w['d_from_um']:.0f}-"
                f"{w['d_to_um']:.0f} um carry {100 * w['share_of_solids']:.1f} % of the solids"
                for mix, w in sparse
            )
            + ". Their share is only as good as the rounding to whole particles, and so few "
            "coarse spheres do not pack like a large sample. The paper's box of 2 x d_max "
            "is in this regime whatever its size (`--box` keeps the ratio); a config with "
            "`box_edge` several times `d_max` samples them better.",
            "",
        ]
    return lines


def _solid_fraction_note(r: dict) -> list[str]:
    """Why the solid fraction in the packing is below the paste's PD: the volume of each PSD
    below d_min (and above d_max) is left out, not packed at a lower density."""
    parts = []
    for row in r["pastes"]:
        run0, pd = row["simulation"]["runs"][0], row["paper"]["pd_exp"]
        want = run0["requested_solid_fraction"]
        parts.append(
            f"{row['mix']}: PD {pd:.3f}, {want:.3f} requested ({1 - want / pd:.0%} left out)"
        )
    return [
        "**Solid fraction against PD.** The packing is asked for PD x the share of the "
        f"solids within the cuts, because each PSD's volume below d_min = {r['d_min_um']:g} um "
        "is left out, not shrunk into the coarser classes (docs/placement.md, truncation "
        f"'drop'): {'; '.join(parts)}. A solid fraction below the PD therefore says how much "
        "of the paste the simulation leaves out; it is not a failure to pack, and the PC "
        "spacing is that of the particles above d_min only.",
        "",
    ]


def write_paper_report(r: dict, figs: dict) -> str:
    """The Markdown report of the study."""
    lines = [
        "# cempack: reproduction of the paper's study",
        "",
        "*Random dense packing of continuous distributions of spherical particles - use of",
        "particle packing model and discrete-particle-method to predict particle spacing",
        "factors.*",
        "",
        f"cempack {r['cempack_version']}. The material PSDs are illustrative RRSB curves (the",
        "paper's measured curves are only in its figures), so packing densities and distances",
        "are those of the example materials, not of the paper's.",
        "",
        "## Mix design per m3 (paper Tables 2-3, recomputed; printed values in brackets)",
        "",
        "| mix | series | PC frac | V_pc dm3 | m_pc kg | m_w kg | w/c |",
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
    cements = {m["name"] for m in r["materials"] if m["role"] == "cement"}
    for row in r["pastes"]:
        c = row["cpm"]
        blend_txt = ", ".join(
            f"{k} {v:.3f}"
            for k, v in c["densest_filler_blend"].items()
            if v > 0.0005 and k not in cements
        )
        lines.append(
            f"| {row['mix']} | {row['pc_fraction']:.2f} | {blend_txt} | {c['gamma']:.4f} "
            f"| {c['phi']:.4f} | {c['csf_paper_definition']:.4f} | {row['paper']['pd_exp']:.3f} |"
        )
    lines += [
        "",
        "CSF (paper def.) is the PC volume fraction of the paste divided by the packing "
        "density, the sentence the paper uses for Fennis's cement spacing factor; it is not "
        "Fennis's CIPM-based CSF. The CPM packing density of the dry blend is lower than the "
        "paste PD measured in the compaction test (which the packing simulation uses).",
        "",
    ]
    if r["seeds"]:
        lines += _simulation_section(r)
    if "timings_s" in r:
        t = r["timings_s"]
        lines += [
            "## Where the time went",
            "",
            "| stage | seconds |",
            "|---|---|",
            *[f"| {k.replace('_', ' ')} | {v:.1f} |" for k, v in t.items() if k != "total"],
            f"| **total** (with start-up of the study) | **{t['total']:.1f}** |",
            "",
        ]
    lines += [
        "## Strength regressions",
        "",
        "| x | slope | intercept | R2 | R2 in the paper |",
        "|---|---|---|---|---|",
    ]
    for key, f in r["regressions"].items():
        src = "simulated here" if key == "simulated_nn_um" else "paper Table 4"
        lines.append(
            f"| {f['x_name']} ({src}) | {f['slope']:.3f} +- {f['slope_stderr']:.3f} "
            f"| {f['intercept']:.2f} | {f['r2']:.3f} | {f['paper_r2']:.3f} |"
        )
    table4 = [r["regressions"][key] for key in ("nn100_um", "wc")]
    lines += [
        "",
        "The R2 values recomputed from the rounded Table 4 differ slightly from the printed "
        f"ones ({table4[0]['r2']:.3f} and {table4[1]['r2']:.3f} against "
        f"{table4[0]['paper_r2']:.3f} and {table4[1]['paper_r2']:.3f}).",
        "",
    ]
    if "simulated_nn_um" in r["regressions"]:
        lines += _discussion(r)
    if "d_min_series" in r:
        from .paper_dmin import report_lines as d_min_lines

        lines += d_min_lines(r["d_min_series"])
    if "structure" in r:
        from .paper_structure import report_lines

        lines += report_lines(r["structure"])
    if "itz" in r:
        from .itz import paper_itz_lines

        lines += paper_itz_lines(r["itz"])
    lines += [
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
    lines.append("")
    for name in figs.values():
        lines += [f"![{name}]({name})", ""]
    return "\n".join(lines)


def _discussion(r: dict) -> list[str]:
    rows = r["pastes"]
    sim = [row["simulation"]["mean_um"] for row in rows]
    paper = [row["paper"]["nn100_um"] for row in rows]
    order_sim = sorted(range(len(rows)), key=lambda i: sim[i])
    order_paper = sorted(range(len(rows)), key=lambda i: paper[i])
    ratio = sum(s / p for s, p in zip(sim, paper, strict=True)) / len(rows)
    f = r["regressions"]["simulated_nn_um"]
    return [
        "## Discussion",
        "",
        f"- Absolute distances: the simulated means are on average {ratio:.2f} times the "
        "paper's. The mean k-NN distance is set mostly by the PC number density above d_min "
        "(ratio to the Poisson baseline close to 1), and that density depends on the cement's "
        "fine fraction, which the illustrative cement curve does not share with the paper's "
        "measured one.",
        "- Trends: ordered by simulated spacing the mixes are "
        + ", ".join(rows[i]["mix"] for i in order_sim)
        + "; by the paper's: "
        + ", ".join(rows[i]["mix"] for i in order_paper)
        + ". "
        "Spacing grows as the PC fraction falls and, at equal PC fraction, as the PD falls "
        "(the PC volume per container volume is PC fraction x PD).",
        f"- Strength against simulated spacing: R2 = {f['r2']:.3f} (slope {f['slope']:.2f} "
        f"MPa/um), against the paper's {f['paper_r2']:.3f}.",
        "",
    ]
