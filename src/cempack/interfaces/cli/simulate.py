"""Simulation commands: ``pack``, ``run``, ``spacing``, ``sweep``."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from ..._defaults import K_MAX, K_NEIGHBOURS
from ...errors import CempackError
from ...limits import check_output_dir
from .common import (
    CsvOpt,
    JsonOpt,
    KOpt,
    MemoryOpt,
    SeedOpt,
    ThreadsOpt,
    app,
    console,
    emit_json,
    err_console,
    how_packed,
    print_estimate,
    progress_bar,
    table,
    use_agg,
    warn,
)


@app.command("run")
def run_cmd(
    config: Annotated[Path, typer.Argument(help="Run TOML file ([pack], a mix, [spacing]).")],
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/run"),
    seed: SeedOpt = None,
    k: Annotated[
        int | None, typer.Option(min=1, max=K_MAX, help="PC neighbours (overrides the file's).")
    ] = None,
    vtu: Annotated[bool, typer.Option("--vtu", help="Also write particles.vtu.")] = False,
    threads: ThreadsOpt = None,
    max_memory: MemoryOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Population, packing, labels, PC spacing, summary and figures in one go."""
    from ...io import load_run_config
    from ...simulation.pack_label_measure import PackOptions
    from ...workflows.pipeline import run

    check_output_dir(out)
    if not json_:
        spec, mix, _ = load_run_config(config)
        print_estimate(mix, PackOptions.from_spec(spec.pack).with_seed(seed), max_memory)
    use_agg()
    with progress_bar("placing", not json_) as cb:
        res = run(
            config,
            out,
            seed=seed,
            k=k,
            progress=cb,
            vtu=vtu,
            threads=threads,
            max_memory_gb=max_memory,
        )
    if json_:
        emit_json({**res.summary, "files": {n: str(p) for n, p in res.files.items()}})
        return
    sp = res.spacing
    console.print(
        f"{res.summary['n_placed']:,} particles, solid fraction "
        f"{res.summary['realised_solid_fraction']:.4f}; {sp.n:,} PC particles"
    )
    console.print(
        f"{sp.k}-NN PC distance: mean {sp.mean:.3f} \u00b5m, std {sp.std:.3f} \u00b5m "
        f"(spread of per-particle means {sp.spread:.3f}); Poisson baseline "
        f"{sp.baseline:.3f} \u00b5m (ratio {sp.ratio_to_baseline:.3f})"
    )
    if sp.guarded is not None:
        console.print(
            f"guard zone: {sp.n_guarded:,} particles kept, mean "
            f"{sp.guarded['mean_um']:.3f} \u00b5m, std {sp.guarded['std_um']:.3f} \u00b5m"
        )
    warn(res.summary)
    console.print(f"wrote {out}")


@app.command("spacing")
def spacing_cmd(
    folder: Annotated[Path, typer.Argument(help="Folder written by cempack pack.")],
    k: KOpt = K_NEIGHBOURS,
    surface: Annotated[bool, typer.Option("--surface", help="Surface gaps d - r_i - r_j.")] = False,
    allow_jammed: Annotated[
        bool,
        typer.Option(
            "--allow-jammed", help="Measure a jammed (incomplete) packing too, flagged as such."
        ),
    ] = False,
    structure: Annotated[
        bool,
        typer.Option(
            "--structure",
            help="Also the structure measures: surface gaps, contact distances, PC clusters, "
            "each with its Poisson reference and a label shuffle (docs/spacing.md).",
        ),
    ] = False,
    shuffles: Annotated[int, typer.Option(help="Label shuffles of --structure.")] = 5,
    wall_profiles: Annotated[
        bool,
        typer.Option(
            "--wall-profiles",
            help="Also solid fraction, PC share and PC number density against the distance "
            "from the walls, with the width of the zone they differ from the bulk in.",
        ),
    ] = False,
    bin_um: Annotated[float, typer.Option(help="Slab thickness of --wall-profiles, um.")] = 2.0,
    csv_: CsvOpt = None,
    json_: JsonOpt = False,
) -> None:
    """k-NN PC spacing of an existing packing; adds a spacing section to its summary.json."""
    from ...simulation import folder as pf

    sections = {"spacing": pf.spacing_section(k, surface)}
    if structure:
        sections["structure"] = pf.structure_section(shuffles)
    if wall_profiles:
        sections["wall_profiles"] = pf.wall_profiles_section(bin_um)
    done = pf.measure_files(folder, allow_jammed=allow_jammed, **sections)
    sp, st, wp = done["spacing"], done.get("structure"), done.get("wall_profiles")
    rows = [
        ["mean (all distances pooled) [\u00b5m]", sp["mean_um"]],
        ["std [\u00b5m]", sp["std_um"]],
        ["spread of per-particle means [\u00b5m]", sp["spread_um"]],
        ["Poisson baseline [\u00b5m]", sp["poisson_baseline_um"]],
        ["ratio to baseline", sp["ratio_to_baseline"]],
        ["PC particles", sp["n_particles"]],
    ]
    if sp["guarded"] is not None:
        rows += [
            ["guarded mean [\u00b5m]", sp["guarded"]["mean_um"]],
            ["guarded particles", sp["n_guarded"]],
        ]
    title = f"{sp['k']}-NN PC spacing ({sp['kind']}, {sp['boundary']})"
    table(title, ["quantity", "value"], rows, csv=csv_, show=not json_)
    if json_:
        extra = {k: v for k, v in (("structure", st), ("wall_profiles", wp)) if v is not None}
        emit_json({**sp, **extra})
        return
    if wp is not None:
        _print_wall_profiles(wp)
    if st is not None:
        from ...simulation.spacing.structure import StructureResult

        keep = StructureResult.__dataclass_fields__
        cols, srows = StructureResult(**{k: v for k, v in st.items() if k in keep}).table()
        table(
            f"structure measures ({st['n_pc']} PC grains {st['guard_um']:g} um or more from "
            f"the walls, {st['shuffles']} label shuffles)",
            cols,
            srows,
        )
        by = st.get("gaps_by_class", [])
        table(
            "PC surface gaps by size class (mean, and for Poisson centres) [\u00b5m]",
            ["diameter", "PC grains", "to PC", "Poisson", "to any grain", "Poisson"],
            [[f"{c['diameter_um'][0]:.3g}-{c['diameter_um'][1]:.3g}", c["n"], c["pc_gap_mean_um"],
              c["pc_gap_poisson_um"], c["any_gap_mean_um"], c["any_gap_poisson_um"]] for c in by],
        )  # fmt: skip
        for note in st["notes"]:
            err_console.print(f"[yellow]note:[/yellow] {escape(note)}", soft_wrap=True)


def _print_wall_profiles(wp: dict[str, Any]) -> None:
    from ...simulation.spacing.profiles import SurfaceProfiles

    keep = SurfaceProfiles.__dataclass_fields__
    cols, rows = SurfaceProfiles(**{k: v for k, v in wp.items() if k in keep}).table()
    table(f"against the distance from the walls ({wp['n_points']:,} random points)", cols, rows)
    w = wp["itz_width_um"]

    def say(v: float) -> str:
        return f"{v:g} um" if v == v else f"no return within {wp['depth_um']:g} um"

    console.print(
        "width of the zone off the bulk by more than 5 %: "
        + ", ".join(f"{k.replace('_', ' ')} {say(v)}" for k, v in w.items())
    )


#: From this many packings on, a sweep says how many it plans before planning them (about
#: 2 ms each: a second or more).
PLAN_NOTICE_TASKS = 500


@app.command("sweep")
def sweep_cmd(
    sweep_file: Annotated[Path, typer.Argument(help="Sweep TOML file.")],
    out: Annotated[Path, typer.Option(help="Output folder (re-running resumes).")] = Path(
        "out/sweep"
    ),
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="tcp://HOST:PORT of a Dask scheduler, or 'serial' (default: LocalCluster; "
            "also DASK_SCHEDULER_ADDRESS)."
        ),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(min=1, help="LocalCluster worker processes (default: all cores).")
    ] = None,
    csv_: Annotated[
        Path | None,
        typer.Option("--csv", help="Also copy the results table (results.csv) to this file."),
    ] = None,
    json_: JsonOpt = False,
) -> None:
    """Many packings on a Dask cluster: one task per packing, results.parquet and
    results.csv, resumable."""
    from ...workflows.sweep import load_sweep, run_sweep

    spec, base = load_sweep(sweep_file)
    check_output_dir(out)

    def stop(signum, frame):  # a terminated sweep saves what it has, like Ctrl-C
        raise KeyboardInterrupt

    old_term = signal.signal(signal.SIGTERM, stop)
    try:
        if not json_ and spec.n_tasks() >= PLAN_NOTICE_TASKS:  # planning loads every config
            err_console.print(f"planning {spec.n_tasks():,} packings", highlight=False)
        with progress_bar("sweep", not json_, unit="packings") as cb:
            res = run_sweep(spec, base, out, scheduler=scheduler, n_workers=workers, progress=cb)
    finally:
        signal.signal(signal.SIGTERM, old_term)
    if csv_ is not None:
        from ...io import write_text

        check_output_dir(csv_.parent)
        write_text(csv_, (Path(res.results).parent / "results.csv").read_text(encoding="utf-8"))
    if json_:
        emit_json(res.to_dict())
    else:
        console.print(
            f"{res.n_tasks} tasks: {res.n_skipped} already done, "
            f"{res.n_run} run, {res.n_ok} ok, {res.n_failed} failed; "
            f"results: {res.results}"
        )
        if res.missing:
            console.print(
                f"[yellow]missing:[/yellow] {len(res.missing)} tasks "
                f"({', '.join(res.missing[:5])}...); run again to resume"
            )
    if res.interrupted:
        sys.exit(130)
    if res.n_failed and res.n_ok == 0 and res.n_skipped == 0:  # nothing came of it
        raise CempackError(
            f"every task of the sweep failed ({res.n_failed}); the first: {_first_error(res)}"
        )


def _first_error(res: Any) -> str:
    """The error recorded for the first failed task of a sweep's results."""
    import pyarrow.parquet as pq

    rows = pq.read_table(res.results, columns=["task_id", "error"]).to_pylist()
    errors = {r["task_id"]: r["error"] for r in rows}
    return str(errors.get(res.failed[0], "unknown")) if res.failed else "unknown"


@app.command("pack")
def pack_cmd(
    config: Annotated[Path, typer.Argument(help="Packing TOML file ([pack] and a mix).")],
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/pack"),
    seed: SeedOpt = None,
    vtu: Annotated[bool, typer.Option("--vtu", help="Also write particles.vtu.")] = False,
    csv: Annotated[bool, typer.Option("--csv", help="Also write particles.csv.")] = False,
    threads: ThreadsOpt = None,
    max_memory: MemoryOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Pack a mix: population, largest-first placement, PC labels; writes particles + summary."""
    from ...io import load_pack_config
    from ...simulation import PackOptions, simulate, write_packing_folder
    from ...workflows.pipeline import resolved_pack

    spec, mix, raw = load_pack_config(config)
    check_output_dir(out)
    opts = PackOptions.from_spec(spec).with_seed(seed)
    if not json_:
        print_estimate(mix, opts, max_memory)
    with progress_bar("placing", not json_) as cb:
        run = simulate(mix, opts, progress=cb, threads=threads, max_memory_gb=max_memory)
    resolved = dict(raw, pack=resolved_pack(spec, run))
    summary = run.summary(resolved)
    paths = write_packing_folder(run, out, vtu=vtu, csv=csv, config=resolved, summary=summary)
    if json_:
        emit_json({**summary, "files": {k: str(v) for k, v in paths.items()}})
        return
    rows = [
        [
            m["material"],
            m["n_requested"],
            m["n_placed"],
            m["requested_volume_fraction"],
            m["realised_placed_fraction"],
            100 * m["psd_share_removed_below_d_min"],
        ]
        for m in summary["materials"]
    ]
    table(
        f"{mix.name}: {summary['n_placed']:,} particles in a {summary['box_edge_um']:g} \u00b5m "
        f"box ({summary['boundary']})",
        [
            "material",
            "N requested",
            "N placed",
            "fraction requested",
            "fraction placed",
            f"cut below {summary['d_min_um']:g} \u00b5m [%]",
        ],
        rows,
    )
    console.print(
        f"solid fraction {summary['realised_solid_fraction']:.4f} of "
        f"{summary['requested_solid_fraction']:.4f} requested; {how_packed(summary['attempts'])}; "
        f"{summary['timings_s']['total']:.1f} s"
    )
    if summary["jammed"]:
        console.print(f"[yellow]jammed:[/yellow] {escape(summary['jam']['message'])}")
    warn(summary)
    console.print(f"wrote {', '.join(str(p) for p in paths.values())}")
