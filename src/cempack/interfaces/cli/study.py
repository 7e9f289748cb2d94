"""Studies and the app: ``paper``, ``itz``, ``optimize-pc``, ``serve``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from ..._defaults import D_MIN, K_NEIGHBOURS
from ...errors import CempackError
from ...limits import check_output_dir
from .common import (
    JsonOpt,
    KOpt,
    MemoryOpt,
    SeedOpt,
    ThreadsOpt,
    app,
    console,
    emit_json,
    err_console,
    status_lines,
    table,
    use_agg,
)


@app.command("paper")
def paper_cmd(
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/paper"),
    materials: Annotated[Path | None, typer.Option(help="Folder of material TOML files.")] = None,
    seeds: Annotated[
        int, typer.Option(min=1, max=100, help="Seeds per paste (seed-to-seed spread).")
    ] = 1,
    box: Annotated[
        float | None,
        typer.Option(help="Container edge in um (default: the paper's 2 x d_max = 1000)."),
    ] = None,
    no_simulation: Annotated[
        bool, typer.Option("--no-simulation", help="Only the analytic part.")
    ] = False,
    d_min: Annotated[
        float,
        typer.Option(
            "--d-min",
            help="PSD cut in um (the paper's 6); below 6 the report also shows the coarser "
            "cuts of 6, 3, 2, 1.",
        ),
    ] = D_MIN,
    no_series: Annotated[
        bool, typer.Option("--no-series", help="With --d-min: only the study's own cut.")
    ] = False,
    k: KOpt = K_NEIGHBOURS,
    structure: Annotated[
        bool, typer.Option("--structure", help="Also the structure measures of each packing.")
    ] = False,
    shuffles: Annotated[
        int, typer.Option(min=2, max=100, help="Label shuffles per packing (--structure).")
    ] = 5,
    itz: Annotated[
        bool, typer.Option("--itz", help="Also each paste's ITZ around an aggregate grain.")
    ] = False,
    json_: JsonOpt = False,
) -> None:
    """Reproduce the paper's study: mix design, CPM, packings, PC spacing, regressions."""
    from ...workflows.paper import run_study

    if seeds < 1:
        raise CempackError(f"--seeds must be >= 1, got {seeds}")
    if box is not None and not box > 0:
        raise CempackError(f"--box must be a positive container edge in um, got {box:g}")
    if not d_min > 0:
        raise CempackError(f"--d-min must be a positive PSD cut in um, got {d_min:g}")
    if box is not None and not d_min < box / 2:
        raise CempackError(
            f"--d-min {d_min:g} um leaves nothing to place in a {box:g} um box, which keeps "
            f"sizes up to {box / 2:g} um (half its edge)"
        )
    check_output_dir(out)
    use_agg()
    with status_lines("the paper's study", not json_) as say:

        def note(text: str) -> None:
            say(f"packing {text}")

        r = run_study(
            out,
            materials,
            box_edge=box,
            seeds=seeds,
            k=k,
            simulate=not no_simulation,
            progress=note,
            structure=shuffles if structure else 0,
            itz=itz,
            d_min=d_min,
            series=not no_series,
        )
    if json_:
        emit_json(r)
        return
    _print_study(r, out)


def _print_study(r: dict, out: Path) -> None:
    """The seven-paste table and the one-line results of ``cempack paper``."""
    rows = []
    for p in r["pastes"]:
        sim = p.get("simulation", {})
        rows.append(
            [
                p["mix"],
                p["pc_fraction"],
                p["paper"]["pd_exp"],
                p["design"]["wc"],
                p["cpm"]["phi"],
                sim["runs"][0]["n_placed"] if sim else "-",
                sim.get("mean_um", "-") if sim else "-",
                sim.get("std_um", "-") if sim else "-",
                sim.get("poisson_baseline_um", "-") if sim else "-",
                p["paper"]["nn100_um"],
                p["paper"]["cs_mpa"],
            ]
        )
    table(
        "The paper's seven pastes",
        [
            "mix",
            "PC",
            "PD",
            "w/c",
            "CPM Phi",
            "N placed",
            "100NN mean",
            "std",
            "baseline",
            "paper",
            "CS MPa",
        ],
        rows,
    )
    for _key, f in r["regressions"].items():
        console.print(
            f"strength vs {escape(f['x_name'])}: R2 = {f['r2']:.3f} (paper {f['paper_r2']})"
        )
    if "structure" in r:
        for name, a in r["structure"]["strength"].items():
            part = a["partial_r_given_baseline"]
            console.print(
                f"{escape(name)}: R2 with strength {a['r2_strength']:.3f}, R2 on the Poisson "
                f"baseline {a['r2_on_baseline']:.3f}, partial r {part:+.2f}"
            )
    for e in sorted(r.get("d_min_series", []), key=lambda e: -e["d_min_um"]):
        ratios = [p["ratio_to_baseline"] for p in e["pastes"].values()]
        shown = [v for v in ratios if v is not None]
        r2 = e["r2_strength_on_spacing"]
        console.print(
            f"d_min {e['d_min_um']:g} \u00b5m: ratio to the Poisson baseline "
            + (f"{min(shown):.3f}-{max(shown):.3f}" if shown else "-")
            + (f", R2 with strength {r2:.3f}" if r2 is not None else ", incomplete")
        )
    for mix, e in r.get("itz", {}).get("pastes", {}).items():
        w = e["itz_width_of_mean_profile_um"]
        console.print(
            f"ITZ of {mix}: solid fraction back within 5 % at {w['solid_fraction']:.0f} \u00b5m, "
            f"PC share at {w['pc_share']:.0f} \u00b5m"
        )
    console.print(f"report: {out / 'report.md'}")


@app.command("itz")
def itz_cmd(
    config: Annotated[Path, typer.Argument(help="Run or packing TOML file ([pack], a mix).")],
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/itz"),
    seeds: Annotated[int, typer.Option(min=1, max=100, help="Packings (seed-to-seed spread).")] = 5,
    seed: SeedOpt = None,
    diameter: Annotated[
        float | None,
        typer.Option(help="One aggregate grain of this diameter (um) at the box centre."),
    ] = None,
    bin_um: Annotated[float, typer.Option("--bin-um", help="Shell thickness (um).")] = 2.0,
    depth_um: Annotated[
        float | None, typer.Option("--depth-um", help="Where the bulk starts (um).")
    ] = None,
    threads: ThreadsOpt = None,
    max_memory: MemoryOpt = None,
    json_: JsonOpt = False,
) -> None:
    """The paste's ITZ around an aggregate grain: profiles, width and first layer over seeds."""
    from ...workflows.itz import itz_setup, run_itz

    check_output_dir(out)
    itz_setup(config, seed, diameter)  # a config without an aggregate is refused here
    use_agg()
    with status_lines("packing around the aggregate", not json_) as say:
        st = run_itz(
            config, out, seeds=seeds, seed=seed, diameter=diameter, bin_um=bin_um,
            depth_um=depth_um, threads=threads, max_memory_gb=max_memory, progress=say,
        )  # fmt: skip
    if json_:
        emit_json(st.to_dict())
        return
    cols, rows = st.table()
    table(f"ITZ profiles over the bulk, {len(st.seeds)} seeds (mean +- sd)", cols, rows)
    for key, w in st.widths.items():
        console.print(
            f"ITZ width ({key.replace('_', ' ')}): {st.width_of_mean[key]:.1f} \u00b5m of the "
            f"mean profile; per seed {w['mean']:.1f} +- {w['sd']:.1f} \u00b5m ({w['n_finite']} "
            f"of {len(st.seeds)} return to the bulk)"
        )
    fl = {k: v["mean"] for k, v in st.first_layer.items()}
    console.print(
        f"first layer: {fl['grains_per_1000um2']:.3g} grains per 1000 \u00b5m2, PC share "
        f"{fl['pc_number_share']:.3f} against {fl['pc_number_share_bulk']:.3f} in the bulk"
    )
    console.print(f"wrote {out}")


@app.command("optimize-pc")
def optimize_pc_cmd(
    config: Annotated[Path, typer.Argument(help="TOML file with an [optimize_pc] table.")],
    out: Annotated[Path, typer.Option(help="Folder for the verification runs.")] = Path(
        "out/optimize_pc"
    ),
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="Verification engine: 'serial' (default), tcp://HOST:PORT, or 'local' for a "
            "LocalCluster."
        ),
    ] = "serial",
    no_verify: Annotated[
        bool, typer.Option("--no-verify", help="Only the analytic screen.")
    ] = False,
    json_: JsonOpt = False,
) -> None:
    """The blend with the least PC that meets a strength or spacing target, verified by
    simulation."""
    from ...strength.efficiency import load_optimize_pc, optimize_pc, optimize_pc_verified

    spec, mats, files = load_optimize_pc(config)
    history: list[dict] = []
    if no_verify or spec.verify == 0:
        opt = optimize_pc(spec, mats)
    else:
        engine = None if scheduler == "local" else scheduler
        check_output_dir(out)
        with status_lines("verifying by simulation", not json_):
            opt, history = optimize_pc_verified(spec, mats, files, out, engine)
    verification = opt.verification
    res = {**opt.to_dict(), "rounds": history}
    if json_:
        emit_json(res)
        return
    blend_txt = ", ".join(f"{k} {v:.2f}" for k, v in res["blend"].items() if v > 0)
    console.print(f"least PC: [bold]{opt.pc_fraction:.2f}[/bold] ({blend_txt})")
    console.print(
        f"packing density {opt.packing_density:.4f}; predicted {spec.k}-NN PC "
        f"spacing {opt.predicted_spacing_um:.2f} \u00b5m"
        + (
            f"; predicted strength {opt.predicted_strength_mpa:.1f} MPa"
            if opt.predicted_strength_mpa is not None
            else ""
        )
    )
    rel = res.get("strength_relation")
    if rel is not None:
        cal = rel["calibration"]
        where = (
            f"cement {cal['cement']}, PC fraction {cal['pc_fraction'][0]:.2f}-"
            f"{cal['pc_fraction'][1]:.2f}, predicted spacing {cal['spacing_um'][0]:.1f}-"
            f"{cal['spacing_um'][1]:.1f} \u00b5m, strength {cal['strength_mpa'][0]:.1f}-"
            f"{cal['strength_mpa'][1]:.1f} MPa"
            if "cement" in cal
            else "range not known"
        )
        console.print(f"strength relation calibrated on {escape(cal['data'])}: {escape(where)}")
        for reason in opt.candidates[0].get("extrapolation", []):
            err_console.print(
                f"[yellow]extrapolation:[/yellow] {escape(reason)}; the predicted strength "
                "is outside what the relation was fitted to",
                soft_wrap=True,
            )
    for v in verification:
        c = opt.candidates[v["candidate"]]
        if "simulated_spacing_um" not in v:
            why = "; ".join(v.get("errors", [])) or "no seed gave a result"
            console.print(f"candidate {v['candidate']}: simulation failed: {escape(why)}")
            continue
        txt = (
            f"candidate {v['candidate']} (PC {c['pc_fraction']:.2f}): simulated spacing "
            f"{v['simulated_spacing_um']:.2f} \u00b5m over {v['seeds_ok']} seeds (predicted "
            f"{c['predicted_spacing_um']:.2f})"
        )
        if "strength_from_simulated_spacing_mpa" in v:
            txt += f", strength {v['strength_from_simulated_spacing_mpa']:.1f} MPa"
        console.print(txt + (" - meets the target" if v["meets_target"] else " - misses it"))
    if len(history) > 1:
        console.print(
            "recalibrated the spacing prediction from the simulations: "
            + "; ".join(
                f"round {h['round']}: ratio {h['ratio_to_baseline']:.4f}, PC {h['pc_fraction']:.2f}"
                for h in history
            )
        )


@app.command("serve")
def serve_cmd(
    host: Annotated[
        str, typer.Option(help="Address to listen on (not loopback: a token is needed).")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="TCP port.")] = 8000,
    project: Annotated[
        Path, typer.Option(help="Project folder: materials, mixes, batch sheets, runs.")
    ] = Path("cempack-project"),
    token: Annotated[
        str | None,
        typer.Option(help="Access token (default: random when not on loopback)."),
    ] = None,
) -> None:
    """The workflow in a browser: import exports, materials, blends, batch sheets,
    packings and the paper's study (needs the 'app' extra; docs/app.md)."""
    from ..app import serve

    serve(host=host, port=port, project=project, token=token)
