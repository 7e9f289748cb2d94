"""The ``cempack`` command line (typer). A thin layer over the library.

Every subcommand takes ``--json`` to print a machine-readable result on stdout; bad input
ends with one sentence on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import signal
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .._defaults import K_NEIGHBOURS
from ..errors import CempackError
from ..limits import check_output_dir

app = typer.Typer(
    name="cempack",
    help="Packing density, paste design and PC spacing for concrete mixes with less cement.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
if not console.is_terminal:  # logs and make run: wide enough for the paper's table
    console.width = 160
err_console = Console(stderr=True)

JsonOpt = Annotated[bool, typer.Option("--json", help="Print a JSON result on stdout.")]
ThreadsOpt = Annotated[
    int | None,
    typer.Option(
        min=1,
        help=(
            "Threads for the placement (default: NUMBA_NUM_THREADS or all cores, less "
            "those other processes keep busy)."
        ),
    ),
]
SeedOpt = Annotated[
    int | None,
    typer.Option(min=0, max=2**63 - 1, help="Seed, 0 to 2**63 - 1 (overrides the file's)."),
]
MemoryOpt = Annotated[
    float | None,
    typer.Option(
        "--max-memory",
        min=0.001,
        help="Memory budget in GB (default: CEMPACK_MAX_MEMORY_GB, else 80 percent of the "
        "memory available).",
    ),
]


def _version(value: bool) -> None:
    if value:
        from .._version import __version__

        typer.echo(f"cempack {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """cempack: packing densities, pastes, particle packings and PC spacing of cement mixes."""


def _use_agg() -> None:
    """Figures from the command line go to files: the Agg backend (the library never chooses
    one, so that notebooks keep theirs)."""
    import matplotlib

    matplotlib.use("Agg")


def _emit_json(data: Any) -> None:
    from ..io import to_json

    sys.stdout.write(to_json(data) + "\n")


CsvOpt = Annotated[
    Path | None, typer.Option("--csv", help="Also write the table as CSV to this file.")
]


def _table(
    title: str,
    columns: list[str],
    rows: list[list[Any]],
    csv: Path | None = None,
    show: bool = True,
) -> None:
    """A rich table; every text is escaped, so that ``[µm]`` is shown, not taken as markup.
    ``csv``: also written there (to a temporary name, then renamed into place)."""
    if csv is not None:
        import csv as _csv
        import io

        from ..io import write_text

        check_output_dir(csv.parent)
        buf = io.StringIO()
        w = _csv.writer(buf)
        w.writerow(columns)
        for r in rows:
            w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in r])
        write_text(csv, buf.getvalue())
    if not show:
        return
    t = Table(title=escape(title))
    for c in columns:
        just = (
            "right" if c not in ("material", "mix", "quantity", "constituent", "role") else "left"
        )
        t.add_column(escape(c), justify=just)
    for r in rows:
        t.add_row(*[escape(f"{v:.4g}" if isinstance(v, float) else str(v)) for v in r])
    console.print(t)


def _save_plot(ax: Any, plot: Path) -> Path:
    """Save a figure where ``--plot`` says (``.png`` added to a name without a suffix) and
    return the path written."""
    from .plots import save_figure

    if plot.is_dir():
        raise CempackError(f"--plot {str(plot)!r} is a folder; give an image file name (.png)")
    if not plot.suffix:
        plot = plot.with_name(plot.name + ".png")
    if plot.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise CempackError(f"--plot {str(plot)!r}: the image must be .png, .svg or .pdf")
    check_output_dir(plot.parent)
    return save_figure(ax, plot)


@app.command("psd")
def psd_cmd(
    file: Annotated[
        Path, typer.Argument(help="A laser-diffraction export or a CSV/TSV table of a PSD.")
    ],
    fmt: Annotated[
        str | None,
        typer.Option(
            "--format",
            help="Layout of the export (detected if not given): mastersizer, "
            "mastersizer-wide, horiba, sympatec, microtrac, beckman, spreadsheet.",
        ),
    ] = None,
    preview: Annotated[
        bool, typer.Option("--preview", help="Show what was detected and the curve read.")
    ] = False,
    size_col: Annotated[
        str | None, typer.Option(help="Size column: index from 0 or header name.")
    ] = None,
    passing_col: Annotated[
        str | None, typer.Option(help="Cumulative passing column (index or name).")
    ] = None,
    share_col: Annotated[
        str | None, typer.Option(help="Per-class volume share column (index or name).")
    ] = None,
    retained_col: Annotated[
        str | None, typer.Option(help="Cumulative retained (oversize) column (index or name).")
    ] = None,
    density_col: Annotated[
        str | None,
        typer.Option(
            help="q3 density column (index or name), per log of size unless its header says per um."
        ),
    ] = None,
    unit: Annotated[str, typer.Option(help="auto, percent or fraction.")] = "auto",
    share_bound: Annotated[
        str, typer.Option(help="upper or lower class bound of a share row.")
    ] = "upper",
    decimal: Annotated[str | None, typer.Option(help="Decimal mark: . or ,")] = None,
    delimiter: Annotated[str | None, typer.Option(help="Column separator (auto).")] = None,
    size_unit: Annotated[str | None, typer.Option(help="um or mm.")] = None,
    d_min: Annotated[float | None, typer.Option(help="Report truncation at d_min (um).")] = None,
    density: Annotated[float | None, typer.Option(help="Density g/cm3 for cm2/g.")] = None,
    plot: Annotated[Path | None, typer.Option(help="Write the grading curve to this PNG.")] = None,
    csv_: CsvOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Characterise a PSD file: d10/d50/d90, specific surface, RRSB and log-normal fits.

    Exports of the common laser-diffraction instruments are read as they are, their layout
    detected; column flags read any other table."""
    from ..psd import fit_lognormal, fit_rrsb, read_psd
    from ..psd.formats import read_instrument

    def col(v: str | None) -> int | str | None:
        return int(v) if v is not None and v.isdigit() else v

    flags = (size_col, passing_col, share_col, decimal, delimiter, size_unit)
    if retained_col is not None or density_col is not None:
        from ..psd.formats import _kind

        which = retained_col if retained_col is not None else density_col
        kind = "retained" if retained_col is not None else None
        if kind is None:
            kind = "density_lin" if _kind(str(which)) == "density_lin" else "density_log"
        psd = read_instrument(file, fmt, value_col=col(which), value_kind=kind)
    elif any(f is not None for f in flags) and fmt is None:
        psd = read_psd(
            file,
            size_col=col(size_col) if size_col is not None else 0,
            passing_col=col(passing_col),
            share_col=col(share_col),
            unit=unit,
            share_bound=share_bound,
            decimal=decimal or ".",
            delimiter=delimiter,
            size_unit=size_unit or "um",
        )
    else:
        psd = read_instrument(file, fmt)
    if preview:
        _preview(psd, json_)
        return
    fits = {f.model: f for f in (fit_rrsb(psd), fit_lognormal(psd))}
    res: dict[str, Any] = {
        "file": str(file),
        "d10_um": psd.d10,
        "d50_um": psd.d50,
        "d90_um": psd.d90,
        "d_lo_um": psd.d_min,
        "d_hi_um": psd.d_max,
        "specific_surface_cm2_cm3": psd.specific_surface(),
        "fits": {k: {"params": f.params, "rmse": f.rmse, "r2": f.r2} for k, f in fits.items()},
        "meta": psd.meta,
    }
    if density is not None:
        res["specific_surface_cm2_g"] = psd.specific_surface(density)
    if d_min is not None:
        tr = psd.truncate(d_min=d_min)
        res["truncation"] = {"d_min_um": d_min, "removed_below": tr.removed_below, "kept": tr.kept}
    if plot is not None:
        _use_agg()
        ax = psd.plot(d_min=d_min)
        res["plot"] = str(_save_plot(ax, plot))
    rows = [
        ["d10 [\u00b5m]", psd.d10],
        ["d50 [\u00b5m]", psd.d50],
        ["d90 [\u00b5m]", psd.d90],
        ["specific surface, spheres [cm2/cm3]", res["specific_surface_cm2_cm3"]],
    ]
    if density is not None:
        rows.append(["specific surface, spheres [cm2/g]", res["specific_surface_cm2_g"]])
    rows.append(
        [
            "RRSB x' [\u00b5m], n (R2)",
            f"{fits['rrsb'].params['x_prime']:.3g}, {fits['rrsb'].params['n']:.3g} "
            f"({fits['rrsb'].r2:.4f})",
        ]
    )
    rows.append(
        [
            "log-normal d50 [\u00b5m], sigma (R2)",
            f"{fits['lognormal'].params['d50']:.3g}, "
            f"{fits['lognormal'].params['sigma']:.3g} ({fits['lognormal'].r2:.4f})",
        ]
    )
    if d_min is not None:
        rows.append([f"volume below d_min = {d_min:g} \u00b5m", res["truncation"]["removed_below"]])
    _table(f"PSD {file.name}", ["quantity", "value"], rows, csv=csv_, show=not json_)
    if json_:
        _emit_json(res)


def _preview(psd: Any, json_: bool) -> None:
    """What ``cempack psd --preview`` shows: the layout detected, the columns used, the
    header metadata and the curve read."""
    m = psd.meta
    info = {
        "name": psd.name,
        "format": m.get("format", "table"),
        "clues": m.get("clues", []),
        "encoding": m.get("encoding"),
        "size_column": m.get("size_column"),
        "value_column": m.get("value_column"),
        "value_kind": m.get("value_kind"),
        "header": m.get("header", {}),
        "notes": [m[k] for k in ("below_lower_limit", "trimmed") if k in m]
        + ([f"{m['replicates']} replicates averaged"] if m.get("replicates_averaged") else []),
        "sizes_um": psd.sizes.tolist(),
        "passing_percent": (100 * psd.passing).tolist(),
    }
    if json_:
        _emit_json(info)
        return
    console.print(
        f"{escape(str(info['format']))} ({escape(', '.join(map(str, info['clues'])))}); "
        f"encoding {info['encoding']}; sizes from {escape(str(info['size_column']))!s}, "
        f"{info['value_kind']} from {escape(str(info['value_column']))}"
    )
    for k, v in info["header"].items():
        console.print(f"  {escape(str(k))}: {escape(str(v))}")
    for note in info["notes"]:
        console.print(f"  note: {escape(note)}")
    _table(
        f"{psd.name}: the curve read",
        ["size [\u00b5m]", "passing [%]"],
        [[s, p] for s, p in zip(info["sizes_um"], info["passing_percent"], strict=True)],
    )


material_app = typer.Typer(
    help="Material files: make one from a PSD export, list those you have.",
    no_args_is_help=True,
)
app.add_typer(material_app, name="material")


@material_app.command("new")
def material_new_cmd(
    psd_file: Annotated[Path, typer.Argument(help="PSD export (any layout `cempack psd` reads).")],
    name: Annotated[str, typer.Option(help="Name of the material, e.g. 'CEM I 52.5 R'.")],
    role: Annotated[
        str,
        typer.Option(help="cement, inert, slag, fly_ash, silica_fume or limestone."),
    ],
    density: Annotated[float, typer.Option(help="Particle density in g/cm3.")],
    beta: Annotated[
        float | None, typer.Option(help="Residual packing density of the CPM (0..1).")
    ] = None,
    packing_density: Annotated[
        float | None,
        typer.Option(help="Measured packing density of the powder alone (0..1), with --K."),
    ] = None,
    k: Annotated[
        str | None,
        typer.Option("--K", help="Compaction index of that test: a number or a process."),
    ] = None,
    k_value: Annotated[
        float | None, typer.Option(help="k-value in the binder (default by role).")
    ] = None,
    fmt: Annotated[
        str | None, typer.Option("--format", help="Layout of the export (detected).")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(help="Material file to write (default: NAME.toml in the materials folder)."),
    ] = None,
    json_: JsonOpt = False,
) -> None:
    """Make a material file from a measured PSD (kept inline) and the material's data."""
    import re

    from ..io import material_document, user_materials_dir, write_toml
    from ..psd.formats import read_instrument

    if beta is None and packing_density is None:
        raise CempackError(
            "give the CPM's --beta, or a measured --packing-density with the --K of its test"
        )
    psd = read_instrument(psd_file, fmt)
    head = psd.meta.get("header", {})
    where = ", ".join(f"{k}: {v}" for k, v in list(head.items())[:3])
    note = f"PSD from {psd_file.name} ({psd.meta['format']}{'; ' + where if where else ''})"
    flags = {
        "material.density": "--density",
        "material.role": "--role",
        "material.name": "--name",
        "material.k_value": "--k-value",
        "material.packing.beta": "--beta",
        "material.packing.measured": "--packing-density",
        "material.packing.K": "--K",
        "material.packing": "--beta / --packing-density",
    }
    try:
        doc = material_document(
            psd,
            name=name,
            role=role,
            density=density,
            beta=beta,
            packing_density=packing_density,
            K=k,
            k_value=k_value,
            note=note,
        )
    except CempackError as exc:  # name the option, not the file key
        msg = str(exc).replace("the new material: ", "")
        for key, flag in sorted(flags.items(), key=lambda kv: -len(kv[0])):
            msg = msg.replace(f"field '{key}'", flag)
        raise CempackError(msg) from None
    if out is None:
        stem = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").lower() or "material"
        out = user_materials_dir() / f"{stem}.toml"
    check_output_dir(out.parent)
    path = write_toml(out, doc)
    res = {"file": str(path), "name": name, "role": role, "d50_um": psd.d50, "note": note}
    if json_:
        _emit_json(res)
        return
    console.print(f"wrote {escape(str(path))}: {escape(name)} ({role}), d50 {psd.d50:.3g} \u00b5m")


@material_app.command("list")
def material_list_cmd(
    folder: Annotated[
        Path | None,
        typer.Option(help="Folder to list (default: CEMPACK_MATERIALS or the user folder)."),
    ] = None,
    examples: Annotated[
        bool, typer.Option("--examples", help="Also the paper's example materials.")
    ] = False,
    json_: JsonOpt = False,
) -> None:
    """The material files in the materials folder (and the shipped examples)."""
    from ..io import load_material, user_materials_dir
    from ..workflows.paper import default_materials_dir

    folders = [folder or user_materials_dir()] + ([default_materials_dir()] if examples else [])
    rows: list[dict[str, Any]] = []
    for d in folders:
        for f in sorted(d.glob("*.toml")) if d.is_dir() else []:
            try:
                m = load_material(f)
            except CempackError as exc:
                rows.append({"file": str(f), "error": str(exc)})
                continue
            rows.append(
                {
                    "file": str(f),
                    "name": m.name,
                    "role": m.role,
                    "density_g_cm3": m.density,
                    "k_value": m.k,
                    "d50_um": m.psd.d50,
                    "d_max_um": m.psd.d_max,
                }
            )
    if json_:
        _emit_json({"folders": [str(d) for d in folders], "materials": rows})
        return
    if not rows:
        console.print(
            f"no material files in {escape(', '.join(str(d) for d in folders))}; make one with "
            "`cempack material new PSD_FILE --name ... --role ... --density ...`"
        )
        return
    _table(
        f"materials in {', '.join(str(d) for d in folders)}",
        ["material", "role", "density [g/cm3]", "k", "d50 [\u00b5m]", "file"],
        [
            [r["name"], r["role"], r["density_g_cm3"], r["k_value"], r["d50_um"], r["file"]]
            if "error" not in r
            else [Path(r["file"]).name, "-", "-", "-", "-", "unreadable: " + r["error"]]
            for r in rows
        ],
    )


@app.command("batch")
def batch_cmd(
    mix_file: Annotated[Path, typer.Argument(help="Mix TOML file (or a run config with [mix]).")],
    wc: Annotated[
        float | None, typer.Option("--wc", help="Water/cement ratio by mass (all water).")
    ] = None,
    water: Annotated[
        float | None,
        typer.Option("--water", help="Or the total water in kg per m3 of paste (instead of --wc)."),
    ] = None,
    air: Annotated[
        float, typer.Option(help="Air, volume fraction of the paste (0.02 = 2 %).")
    ] = 0.0,
    sp: Annotated[
        float, typer.Option("--sp", help="Superplasticiser, % by mass of Portland cement.")
    ] = 0.0,
    sp_solids: Annotated[
        float, typer.Option(help="Solids share of the superplasticiser (0..1).")
    ] = 0.3,
    sp_density: Annotated[
        float, typer.Option(help="Density of the superplasticiser, g/cm3.")
    ] = 1.06,
    volume: Annotated[
        float, typer.Option(help="Mixer batch volume in litres (a column of its own).")
    ] = 1000.0,
    k: Annotated[
        str | None,
        typer.Option("--K", help="Compaction index of the CPM check (number or process)."),
    ] = None,
    csv: Annotated[Path | None, typer.Option("--csv", help="Also write the sheet as CSV.")] = None,
    xlsx: Annotated[
        Path | None, typer.Option("--xlsx", help="Also write the sheet as an Excel workbook.")
    ] = None,
    json_: JsonOpt = False,
) -> None:
    """Batch sheet: kg per m3 of paste of every constituent and of water, w/c, w/b, fresh
    density, and the solid fraction against the CPM packing density."""
    from ..io import load_mix
    from ..mix.batch import batch_sheet, wc_for_water
    from ..mix.cpm import compaction_index_for

    if (wc is None) == (water is None):
        raise CempackError("give either --wc or --water (the total water per m3), not both")
    mix, K = load_mix(mix_file)
    K = K if k is None else compaction_index_for(k)
    if water is not None:
        wc = wc_for_water(
            mix, water, air, sp_percent=sp, sp_solids=sp_solids, sp_density=sp_density
        )
    sheet = batch_sheet(
        mix,
        wc,
        air,
        sp_percent=sp,
        sp_solids=sp_solids,
        sp_density=sp_density,
        batch_litres=volume,
        K=K,
    )
    files = {}
    for path, writer in ((csv, sheet.write_csv), (xlsx, sheet.write_xlsx)):
        if path is not None:
            check_output_dir(path.parent)
            files[path.suffix.lstrip(".") or "file"] = str(writer(path))
    if json_:
        _emit_json({**sheet.to_dict(), "files": files})
        return
    cols, rows = sheet.table()
    _table(f"{mix.name}: batch per m3 of paste", cols, rows)
    console.print(
        f"w/c {sheet.wc:.3f}, w/b {sheet.wb:.3f} (k-values), fresh density "
        f"{sheet.fresh_density_kg_m3:.0f} kg/m3; solid fraction {sheet.solid_fraction:.3f} "
        f"against the CPM packing density {sheet.cpm_packing_density:.3f} (K = {K:g}), excess "
        f"water {sheet.excess_water_dm3:.0f} dm3/m3"
    )
    for w in sheet.warnings:
        err_console.print(f"[yellow]warning:[/yellow] {escape(w)}", soft_wrap=True)
    for f in files.values():
        console.print(f"wrote {escape(f)}")


@app.command("cpm")
def cpm_cmd(
    mix_file: Annotated[Path, typer.Argument(help="Mix TOML file.")],
    k: Annotated[
        str | None,
        typer.Option(
            "--K",
            help="Compaction index: a number or the placing process: pouring (4.1), rodding "
            "(4.5), vibration (4.75), wet packing or vicat (6.7), vibration+compression (9). "
            "Default: the mix file's.",
        ),
    ] = None,
    csv_: CsvOpt = None,
    json_: JsonOpt = False,
) -> None:
    """CPM packing density of a mix (de Larrard's Compressible Packing Model)."""
    from ..io import load_mix
    from ..mix.cpm import compaction_index_for

    mix, K = load_mix(mix_file)
    K = K if k is None else compaction_index_for(k)
    r = mix.cpm(K)
    cls = mix.classes()
    res = {
        "mix": mix.to_dict(),
        "K": K,
        "gamma": r.gamma,
        "phi": r.phi,
        "dominant_class_um": float(r.d[r.dominant]),
        "n_classes": int(r.d.size),
        "beta": {m.name: m.beta_for(cls.edges) for m in mix.materials},
    }
    _table(
        f"{mix.name}: materials",
        ["material", "fraction", "beta", "d50 [\u00b5m]"],
        [
            [m.name, f, res["beta"][m.name], m.psd.d50]
            for m, f in zip(mix.materials, mix.fractions, strict=True)
        ],
        csv=csv_,
        show=not json_,
    )
    if json_:
        _emit_json(res)
        return
    console.print(
        f"virtual packing density gamma = {r.gamma:.4f}, "
        f"packing density Phi (K = {K:g}) = [bold]{r.phi:.4f}[/bold]"
    )


@app.command("optimize")
def optimize_cmd(
    config: Annotated[Path, typer.Argument(help="Optimisation TOML file.")],
    top: Annotated[int | None, typer.Option(help="Rows to show (default: file's).")] = None,
    plot: Annotated[
        Path | None,
        typer.Option(
            help="PNG: the packing-density map (2-3 free), or with --target the "
            "blend against the target."
        ),
    ] = None,
    target: Annotated[
        str | None,
        typer.Option(help="Also the blend closest to a target grading: fuller, aa or modified-aa."),
    ] = None,
    q: Annotated[
        float | None, typer.Option(help="Distribution modulus q of aa and modified-aa.")
    ] = None,
    target_d_min: Annotated[
        float | None, typer.Option(help="D_min of the target (um; default: finest size).")
    ] = None,
    target_d_max: Annotated[
        float | None, typer.Option(help="D_max of the target (um; default: coarsest size).")
    ] = None,
    save_mix: Annotated[
        Path | None,
        typer.Option(
            help="Write the chosen blend (target-closest with --target, else the "
            "densest) as a mix file for cpm, batch, pack and run."
        ),
    ] = None,
    csv_: CsvOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Every blend on a simplex grid by CPM packing density, densest first; with --target,
    also the blend closest to a target grading curve, side by side."""
    import time

    from ..io import load_optimize
    from ..mix.optimize import combination_grid, maximize_packing

    spec, mats = load_optimize(config)
    lower = [m.min for m in spec.materials]
    upper = [m.max for m in spec.materials]
    fixed = {i: m.fixed for i, m in enumerate(spec.materials) if m.fixed is not None}
    t0 = time.perf_counter()
    grid = combination_grid(
        mats,
        spec.step,
        spec.K,
        lower=lower,
        upper=upper,
        fixed=fixed,
        classes_per_decade=spec.classes_per_decade,
    )
    seconds = time.perf_counter() - t0
    n_top = top or spec.top
    res: dict[str, Any] = {
        "K": spec.K,
        "step": spec.step,
        "n_blends": int(grid.phi.size),
        "seconds": seconds,
        "top": grid.table(n_top),
    }
    if spec.refine:
        res["refined"] = maximize_packing(
            mats,
            spec.K,
            lower=lower,
            upper=upper,
            fixed=fixed,
            classes_per_decade=spec.classes_per_decade,
        ).to_dict()
    fit = None
    if target is not None:
        from ..mix.grading import closest_blend
        from ..mix.materials import Mix

        fit = closest_blend(
            mats, grid.fractions, target, q=q, d_min=target_d_min, d_max=target_d_max
        )
        densest = closest_blend(
            mats, grid.fractions[:1], target, q=q, d_min=target_d_min, d_max=target_d_max
        )
        phi_fit = Mix(mats, list(fit.fractions), classes_per_decade=spec.classes_per_decade)
        res["target"] = {
            **fit.to_dict(),
            "phi": phi_fit.packing_density(spec.K),
            "densest_deviation_rms_percent_points": 100.0 * densest.deviation,
        }
    if plot is not None:
        _use_agg()
        ax = fit.plot() if fit is not None else grid.plot()
        res["plot"] = str(_save_plot(ax, plot))
    if save_mix is not None:
        chosen = fit.fractions if fit is not None else grid.fractions[0]
        res["mix_file"] = str(
            _write_mix(save_mix, config, spec, chosen, "target" if fit else "densest")
        )
    names = grid.names
    _table(
        f"{grid.phi.size:,} blends in {seconds:.2f} s (K = {spec.K:g}), densest first",
        [*names, "gamma", "Phi"],
        [[row[n] for n in names] + [row["gamma"], row["phi"]] for row in res["top"]],
        csv=csv_,
        show=not json_,
    )
    if json_:
        _emit_json(res)
        return
    if spec.refine:
        r = res["refined"]
        console.print(
            "refined (SLSQP): "
            + ", ".join(f"{k} {v:.3f}" for k, v in r["fractions"].items())
            + f" -> Phi = {r['phi']:.4f}"
        )
    if fit is not None:
        t = res["target"]
        best = res["top"][0]
        _table(
            f"CPM-densest and {fit.target_name}-closest blends",
            ["material", "CPM-densest", "closest to target"],
            [[n, best[n], t["fractions"][n]] for n in names]
            + [
                ["Phi (CPM)", best["phi"], t["phi"]],
                [
                    "RMS deviation [% points]",
                    t["densest_deviation_rms_percent_points"],
                    t["deviation_rms_percent_points"],
                ],
            ],
        )
    for key in ("plot", "mix_file"):
        if key in res:
            console.print(f"wrote {escape(res[key])}")


def _write_mix(out: Path, config: Path, spec: Any, fractions: Any, which: str) -> Path:
    """A mix file of a blend of an optimisation's materials (:func:`cempack.io.write_mix_file`)."""
    from ..io import resolve_material_path, write_mix_file

    check_output_dir(out.parent)
    paths = [
        resolve_material_path(m.material, config.parent, f"optimize.materials[{i}]")
        for i, m in enumerate(spec.materials)
    ]
    return write_mix_file(
        out,
        list(zip(paths, fractions, strict=True)),
        name=f"{config.stem} ({which})",
        K=spec.K,
        classes_per_decade=spec.classes_per_decade,
    )


@app.command("paste")
def paste_cmd(
    pc_fraction: Annotated[float, typer.Option(help="Solid PC fraction by volume (0..1).")],
    wc: Annotated[float | None, typer.Option(help="w/c ratio (series 1 style).")] = None,
    solids_volume: Annotated[float | None, typer.Option(help="Solid volume dm3/m3.")] = None,
    water: Annotated[float | None, typer.Option(help="Water kg/m3 (with --solids-volume).")] = None,
    air: Annotated[float | None, typer.Option(help="Air content (fraction, paper 0.015).")] = None,
    pc_density: Annotated[float, typer.Option(help="Cement density g/cm3.")] = 3.22,
    csv_: CsvOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Paste design per m3: volumes and masses of PC and water, w/c (paper Tables 2-3)."""
    from ..mix.paste import paste_from_solids, paste_from_wc

    if wc is not None and (solids_volume is not None or water is not None):
        raise CempackError("give either --wc or --solids-volume with --water, not both")
    if wc is not None:
        p = paste_from_wc(pc_fraction, wc, 0.015 if air is None else air, pc_density)
    elif solids_volume is not None and water is not None:
        p = paste_from_solids(pc_fraction, solids_volume, water, air, pc_density)
    else:
        raise CempackError("give --wc, or both --solids-volume and --water")
    d = p.to_dict()
    _table(
        "paste per m3",
        ["quantity", "value"],
        [[k, v] for k, v in d.items() if not isinstance(v, dict)],
        csv=csv_,
        show=not json_,
    )
    if json_:
        _emit_json(d)


@app.command("pd-exp")
def pd_exp_cmd(
    data: Annotated[Path, typer.Argument(help="CSV: pressure_mpa, volume_solids, volume_water.")],
    plot: Annotated[Path | None, typer.Option(help="Write the fit to this PNG.")] = None,
    json_: JsonOpt = False,
) -> None:
    """Experimental packing density from a compaction test (Lowke et al.; paper section 4)."""
    from ..mix.compaction import read_compaction

    fit = read_compaction(data)
    res = fit.to_dict()
    if plot is not None:
        _use_agg()
        ax = fit.plot()
        ax.figure.savefig(plot, dpi=120, bbox_inches="tight")
    if json_:
        _emit_json(res)
        return
    _table(
        "packing density per pressure",
        ["pressure [MPa]", "packing density"],
        [[p["pressure_mpa"], p["packing_density"]] for p in res["points"]],
    )
    console.print(
        f"quadratic fit R2 = {fit.r2:.4f}; packing density at zero pressure = "
        f"[bold]{fit.packing_density_at_zero:.4f}[/bold]"
    )


@app.command("fit")
def fit_cmd(
    data: Annotated[Path, typer.Argument(help="CSV with a header.")],
    x: Annotated[str, typer.Option(help="Column of the metric (e.g. nn100_um, wc).")],
    y: Annotated[str, typer.Option(help="Column of the strength (e.g. cs_mpa).")],
    plot: Annotated[Path | None, typer.Option(help="Write the fit to this PNG.")] = None,
    json_: JsonOpt = False,
) -> None:
    """Linear regression of strength on a metric, with R2 and standard errors."""
    from ..io import numeric_column, read_table
    from ..strength.regression import linear_fit

    table = read_table(data)
    xs = numeric_column(table, x, str(data))
    ys = numeric_column(table, y, str(data))
    fit = linear_fit(xs, ys, x, y)
    if plot is not None:
        _use_agg()
        ax = fit.plot(xs, ys)
        ax.figure.savefig(plot, dpi=120, bbox_inches="tight")
    if json_:
        _emit_json(fit.to_dict())
        return
    console.print(
        f"{y} = {fit.intercept:.4g} (+- {fit.intercept_stderr:.2g}) + {fit.slope:.4g} "
        f"(+- {fit.slope_stderr:.2g}) x {x};  R2 = [bold]{fit.r2:.4f}[/bold], n = {fit.n}, "
        f"p = {fit.p_value:.3g}"
    )


@app.command("paper")
def paper_cmd(
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/paper"),
    materials: Annotated[Path | None, typer.Option(help="Folder of material TOML files.")] = None,
    seeds: Annotated[int, typer.Option(help="Seeds per paste (seed-to-seed spread).")] = 1,
    box: Annotated[
        float | None,
        typer.Option(help="Container edge in um (default: the paper's 2 x d_max = 1000)."),
    ] = None,
    no_simulation: Annotated[
        bool, typer.Option("--no-simulation", help="Only the analytic part.")
    ] = False,
    k: Annotated[int, typer.Option(min=1, help="PC neighbours per PC particle.")] = K_NEIGHBOURS,
    json_: JsonOpt = False,
) -> None:
    """Reproduce the paper's study: mix design, CPM, packings, PC spacing, regressions."""
    from ..workflows.paper import run_study

    if seeds < 1:
        raise CempackError(f"--seeds must be >= 1, got {seeds}")
    if box is not None and not box > 0:
        raise CempackError(f"--box must be a positive container edge in um, got {box:g}")
    check_output_dir(out)
    _use_agg()
    status = console.status("the paper's study", spinner="dots") if not json_ else _null()
    with status as st:

        def note(text: str) -> None:
            if st is not None:
                st.update(f"packing {text}")

        r = run_study(
            out,
            materials,
            box_edge=box,
            seeds=seeds,
            k=k,
            simulate=not no_simulation,
            progress=note,
        )
    if json_:
        _emit_json(r)
        return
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
    _table(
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
    console.print(f"report: {out / 'report.md'}")


@app.command("run")
def run_cmd(
    config: Annotated[Path, typer.Argument(help="Run TOML file ([pack], a mix, [spacing]).")],
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("out/run"),
    seed: SeedOpt = None,
    k: Annotated[
        int | None, typer.Option(min=1, help="PC neighbours (overrides the file's).")
    ] = None,
    vtu: Annotated[bool, typer.Option("--vtu", help="Also write particles.vtu.")] = False,
    threads: ThreadsOpt = None,
    max_memory: MemoryOpt = None,
    json_: JsonOpt = False,
) -> None:
    """Population, packing, labels, PC spacing, summary and figures in one go."""
    from ..io import load_run_config
    from ..simulation.pack_label_measure import PackOptions
    from ..workflows.pipeline import run

    check_output_dir(out)
    if not json_:
        spec, mix, _ = load_run_config(config)
        _estimate(mix, PackOptions.from_spec(spec.pack).with_seed(seed), max_memory)
    _use_agg()
    with _progress_bar("placing", not json_) as cb:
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
        _emit_json({**res.summary, "files": {n: str(p) for n, p in res.files.items()}})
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
    _warn(res.summary)
    console.print(f"wrote {out}")


@app.command("spacing")
def spacing_cmd(
    folder: Annotated[Path, typer.Argument(help="Folder written by cempack pack.")],
    k: Annotated[int, typer.Option(min=1, help="PC neighbours per PC particle.")] = K_NEIGHBOURS,
    surface: Annotated[bool, typer.Option("--surface", help="Surface gaps d - r_i - r_j.")] = False,
    allow_jammed: Annotated[
        bool,
        typer.Option(
            "--allow-jammed", help="Measure a jammed (incomplete) packing too, flagged as such."
        ),
    ] = False,
    csv_: CsvOpt = None,
    json_: JsonOpt = False,
) -> None:
    """k-NN PC spacing of an existing packing; adds a spacing section to its summary.json."""
    from ..simulation.folder import spacing_of_files

    sp = spacing_of_files(folder, k, surface, allow_jammed=allow_jammed)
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
    _table(title, ["quantity", "value"], rows, csv=csv_, show=not json_)
    if json_:
        _emit_json(sp)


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
    from ..workflows.sweep import load_sweep, run_sweep

    spec, base = load_sweep(sweep_file)
    check_output_dir(out)

    def stop(signum, frame):  # a terminated sweep saves what it has, like Ctrl-C
        raise KeyboardInterrupt

    old_term = signal.signal(signal.SIGTERM, stop)
    try:
        with _progress_bar("tasks", not json_) as cb:
            res = run_sweep(spec, base, out, scheduler=scheduler, n_workers=workers, progress=cb)
    finally:
        signal.signal(signal.SIGTERM, old_term)
    if csv_ is not None:
        from ..io import write_text

        check_output_dir(csv_.parent)
        write_text(csv_, (Path(res.results).parent / "results.csv").read_text(encoding="utf-8"))
    if json_:
        _emit_json(res.to_dict())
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
    from ..strength.efficiency import load_optimize_pc, optimize_pc, optimize_pc_verified

    spec, mats, files = load_optimize_pc(config)
    history: list[dict] = []
    if no_verify or spec.verify == 0:
        opt = optimize_pc(spec, mats)
    else:
        engine = None if scheduler == "local" else scheduler
        check_output_dir(out)
        with console.status("verifying by simulation") if not json_ else _null():
            opt, history = optimize_pc_verified(spec, mats, files, out, engine)
    verification = opt.verification
    res = {**opt.to_dict(), "rounds": history}
    if json_:
        _emit_json(res)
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
            f"{cal['pc_fraction'][1]:.2f}, spacing {cal['spacing_um'][0]:.1f}-"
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
            console.print(f"candidate {v['candidate']}: simulation failed")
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
    from .app import serve

    serve(host=host, port=port, project=project, token=token)


@contextmanager
def _progress_bar(label: str, enabled: bool):
    """A rich progress bar with ETA; yields a callback(n_done, n_total) or None.

    The callback also has ``.dense(fraction, max_overlap)``, which the dense packing calls
    with the solid fraction of its best overlap-free state and the largest overlap.
    """
    if not enabled:
        yield None
        return
    from rich.progress import (
        BarColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} particles"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=1)

        class _Callback:
            def __call__(self, done: int, total: int) -> None:
                bar.update(task, completed=done, total=total)

            def dense(self, fraction: float, max_overlap: float) -> None:
                bar.update(
                    task,
                    description=f"dense packing: solid fraction {fraction:.4f}, "
                    f"largest overlap {max_overlap:.1e} of contact",
                )

        yield _Callback()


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
    from ..io import load_pack_config
    from ..simulation import PackOptions, simulate, write_packing_folder
    from ..workflows.pipeline import resolved_pack

    spec, mix, raw = load_pack_config(config)
    check_output_dir(out)
    opts = PackOptions.from_spec(spec).with_seed(seed)
    if not json_:
        _estimate(mix, opts, max_memory)
    with _progress_bar("placing", not json_) as cb:
        run = simulate(mix, opts, progress=cb, threads=threads, max_memory_gb=max_memory)
    resolved = dict(raw, pack=resolved_pack(spec, run))
    summary = run.summary(resolved)
    paths = write_packing_folder(run, out, vtu=vtu, csv=csv, config=resolved, summary=summary)
    if json_:
        _emit_json({**summary, "files": {k: str(v) for k, v in paths.items()}})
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
    _table(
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
        f"{summary['requested_solid_fraction']:.4f} requested; {_how(summary['attempts'])}; "
        f"{summary['timings_s']['total']:.1f} s"
    )
    if summary["jammed"]:
        console.print(f"[yellow]jammed:[/yellow] {escape(summary['jam']['message'])}")
    _warn(summary)
    console.print(f"wrote {', '.join(str(p) for p in paths.values())}")


def _warn(summary: dict) -> None:
    """The summary's warnings, one per line, on stderr."""
    for w in summary.get("warnings", []):
        err_console.print(f"[yellow]warning:[/yellow] {escape(w)}", soft_wrap=True)


def _estimate(mix: Any, opts: Any, max_memory: float | None) -> None:
    """Before a packing: particles per material, memory and a rough time (refused above the
    memory budget before anything is printed)."""
    from ..simulation.pack_label_measure import estimate

    e = estimate(mix, opts, max_memory)
    per = ", ".join(f"{name} {c:,.0f}" for name, c in e["per_material"].items())
    err_console.print(
        f"about {e['n_particles']:,.0f} particles ({escape(per)}), {e['bytes'] / 1e9:.2g} GB of "
        f"memory, roughly {e['seconds']:.0f} s at {e['rate']:,.0f} particles per second on 2 "
        "cores (longer near jamming)",
        highlight=False,
        soft_wrap=True,
    )


def _how(stats: dict) -> str:
    """One phrase on how the placement went (random placement or dense algorithm)."""
    alg = stats.get("algorithm", "rsa")
    if "attempts_per_sphere" in stats:
        return f"{alg}, {stats['attempts_per_sphere']:.1f} attempts per particle"
    return (
        f"{alg}: {stats['placed_by_random_placement']:,} by random placement, "
        f"{stats['placed_by_dense']:,} by the dense algorithm ({stats['steps']:,} FIRE steps)"
    )


class _null:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *a: Any) -> None:
        return None


def main() -> None:
    """Entry point: run the app, turning cempack errors into one line and exit code 2."""
    # the usage error class of the click typer runs on (typer may vendor its own click)
    usage_error = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
    try:
        if "--json" in sys.argv[1:]:  # usage errors too as JSON on stdout
            try:
                rv = app(standalone_mode=False)
            except usage_error as exc:
                _fail(exc.format_message())
            except typer.Abort:
                raise KeyboardInterrupt from None
            if isinstance(rv, int) and rv:
                sys.exit(rv)
        else:
            app()
    except CempackError as exc:
        _fail(str(exc))
    except FileNotFoundError as exc:
        _fail(f"no such file: {exc.filename}")
    except OSError as exc:  # a disk that fills up, a folder that vanished under us
        where = f" ({exc.filename})" if exc.filename else ""
        _fail(f"{exc.strerror or exc}{where}")
    except KeyboardInterrupt:
        err_console.print("interrupted")
        sys.exit(130)


def _fail(message: str) -> None:
    """One line on stderr (or a JSON object on stdout under ``--json``), exit code 2."""
    if "--json" in sys.argv[1:]:
        sys.stdout.write(json.dumps({"error": message}) + "\n")
    else:
        err_console.print(f"[red]error:[/red] {escape(message)}", highlight=False, soft_wrap=True)
    sys.exit(2)


if __name__ == "__main__":  # pragma: no cover
    main()
