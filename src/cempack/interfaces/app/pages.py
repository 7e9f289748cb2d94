"""The pages of ``cempack serve`` (NiceGUI): a thin layer over the library.

Each page reads the project folder (:class:`cempack.interfaces.app.project.Project`) when it is
opened
and calls the same functions as the CLI; the long computations run as jobs in processes of
their own (:mod:`cempack.interfaces.app.jobs`). Elements a test or a user script looks for carry a
``data-testid``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from nicegui import app, run, ui

from ...errors import CempackError
from . import jobs
from .project import MAX_UPLOAD_BYTES, Project

__all__ = ["PAGES", "mount"]

#: The project the server was started on (set by :func:`cempack.interfaces.app.serve`).
PROJECT: Project | None = None
#: Pages in the order of the workflow: (path, title, one line of what it is for).
PAGES = [
    ("/import", "Import", "laser-diffraction exports in, materials out"),
    ("/materials", "Materials", "your library: density, role, beta, k-value"),
    ("/blend", "Blend", "CPM-densest and target-curve blends, saved as mixes"),
    ("/batch", "Batch sheet", "kg per m3, w/c and w/b, xlsx and csv"),
    ("/packing", "Packing", "simulate a packing, see the PC spacing"),
    ("/study", "Study", "the paper's reproduction and sweeps"),
]
#: Default particle densities (g/cm3) offered per role (a starting value, always editable).
DENSITY_BY_ROLE = {
    "cement": 3.15,
    "inert": 2.65,
    "slag": 2.90,
    "fly_ash": 2.30,
    "silica_fume": 2.20,
    "limestone": 2.71,
}
UM = "\u00b5m"


def _p() -> Project:
    if PROJECT is None:  # pragma: no cover - serve() sets it
        raise RuntimeError(
            "cempack.interfaces.app.pages.PROJECT is not set; start with cempack serve"
        )
    return PROJECT


def _tid(element: Any, name: str) -> Any:
    """Give an element a ``data-testid``."""
    return element.props(f"data-testid={name}")


def _frame(title: str) -> None:
    """Header with the workflow's pages, and the page title."""
    ui.page_title(f"cempack - {title}")
    with ui.header().classes("items-center bg-blue-grey-9 q-py-xs"):
        ui.link("cempack", "/").classes("text-white text-h6 no-underline q-mr-lg")
        for path, name, _ in PAGES:
            cls = "text-white no-underline q-mx-sm" + (" text-bold" if name == title else "")
            ui.link(name, path).classes(cls)
    ui.label(title).classes("text-h5 q-mt-sm")


def _error(message: str, where: Any = None) -> None:
    """A message on the page (red) and a notification."""
    ui.notify(message, type="negative", multi_line=True, timeout=8000)
    if where is not None:
        with where:
            _tid(ui.label(message).classes("text-negative"), "error")


def _num(value: Any, digits: int = 4) -> str:
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.{digits}g}"
    return str(value)


def _table(columns: list[str], rows: list[list[Any]], testid: str, digits: int = 4) -> Any:
    cols = [
        {"name": f"c{i}", "label": c, "field": f"c{i}", "align": "left"}
        for i, c in enumerate(columns)
    ]
    data = [{f"c{i}": _num(v, digits) for i, v in enumerate(r)} for r in rows]
    t = ui.table(columns=cols, rows=data).props("dense flat bordered hide-pagination")
    t.props(f':pagination="{{rowsPerPage: {max(len(rows), 1)}}}"')
    return _tid(t, testid)


def _curve_figure(traces: list[dict], title: str, ytitle: str, log_y: bool = False) -> dict:
    return {
        "data": traces,
        "layout": {
            "title": {"text": title, "font": {"size": 13}},
            "xaxis": {"type": "log", "title": f"size [{UM}]"},
            "yaxis": {"title": ytitle, **({"type": "log"} if log_y else {})},
            "margin": {"l": 55, "r": 10, "t": 35, "b": 45},
            "legend": {"orientation": "h", "y": -0.3},
            "height": 330,
        },
    }


def _mix_select(mixes: list[dict], testid: str) -> Any:
    """A choice of the project's mixes, the newest file name last and chosen."""
    sel = ui.select({r["stem"]: r["name"] for r in mixes}, value=mixes[-1]["stem"], label="mix")
    return _tid(sel.classes("w-72"), testid)


# ---------------------------------------------------------------------- home
@ui.page("/")
def home_page() -> None:
    """What the app is for, the steps, and what the project holds."""
    _frame("Start")
    p = _p()
    ui.markdown(
        "cempack computes how densely the grains of a paste pack (de Larrard's Compressible "
        "Packing Model), simulates the packing and measures how far apart the cement grains "
        "end up. Work through the pages from left to right:"
    )
    for i, (path, name, what) in enumerate(PAGES, start=1):
        with ui.row().classes("items-center"):
            ui.label(f"{i}.")
            ui.link(name, path)
            ui.label(f"- {what}")
    n_m, n_x = len(p.materials()), len(p.mixes())
    n_r = len(jobs.list_jobs(p))
    _tid(
        ui.label(
            f"Project folder {p.root.name}: {n_m} materials, {n_x} mixes, {n_r} runs."
        ).tooltip(str(p.root)),
        "project",
    ).classes("q-mt-md text-grey-8")


# ---------------------------------------------------------------------- import
def _preview_rows(psd: Any) -> list[list[Any]]:
    m = psd.meta
    rows = [
        [
            "layout detected",
            f"{m.get('format', 'table')} ({', '.join(map(str, m.get('clues', [])))})",
        ],
        ["encoding", m.get("encoding")],
        ["sizes from column", m.get("size_column")],
        [f"{m.get('value_kind')} from column", m.get("value_column")],
    ]
    rows += [[str(k), str(v)] for k, v in m.get("header", {}).items()]
    rows += [["note", m[k]] for k in ("below_lower_limit", "trimmed") if k in m]
    if m.get("replicates_averaged"):
        rows.append(["note", f"{m['replicates']} replicates averaged"])
    return rows


def _psd_figures(psd: Any) -> tuple[dict, dict, Any]:
    """Cumulative curve with its RRSB fit, and q3 per decade."""
    from ...psd import fit_rrsb

    fit = fit_rrsb(psd)
    model = fit.psd(float(psd.sizes[0]), float(psd.sizes[-1]), 80)
    cum = _curve_figure(
        [
            {
                "x": psd.sizes.tolist(),
                "y": (100 * psd.passing).tolist(),
                "name": "measured",
                "mode": "lines+markers",
                "marker": {"size": 4},
            },
            {
                "x": model.sizes.tolist(),
                "y": (100 * model.passing).tolist(),
                "name": f"RRSB x' {fit.params['x_prime']:.3g} {UM}, n {fit.params['n']:.3g} "
                f"(R2 {fit.r2:.4f})",
                "mode": "lines",
                "line": {"dash": "dash"},
            },
        ],
        "cumulative passing Q3",
        "passing [%]",
    )
    c, q = psd.density_log()
    cm, qm = model.density_log()
    dens = _curve_figure(
        [
            {
                "x": c.tolist(),
                "y": q.tolist(),
                "name": "measured",
                "mode": "lines",
                "line": {"shape": "hvh"},
            },
            {
                "x": cm.tolist(),
                "y": qm.tolist(),
                "name": "RRSB",
                "mode": "lines",
                "line": {"dash": "dash"},
            },
        ],
        "density q3 per decade",
        "q3lg [1/decade]",
    )
    return cum, dens, fit


def _material_form(psd: Any, source: str, where: Any) -> None:
    """Name, role, density and beta (or a measured packing density and its K); save."""
    from ...io import material_document
    from ...mix.cpm import COMPACTION_INDEX
    from ...mix.materials import ROLES

    head = psd.meta.get("header", {})
    guess = next((str(v) for k, v in head.items() if "name" in str(k).lower()), "")
    with ui.row().classes("items-end"):
        name = _tid(ui.input("material name", value=guess or Path(source).stem), "mat-name")
        role = _tid(ui.select(list(ROLES), value="inert", label="role"), "mat-role")
        density = _tid(ui.number("density [g/cm3]", value=DENSITY_BY_ROLE["inert"]), "mat-density")
        role.on_value_change(lambda e: density.set_value(DENSITY_BY_ROLE.get(e.value, 2.65)))
    with ui.row().classes("items-end"):
        how = _tid(
            ui.toggle({"beta": "beta given", "measured": "measured packing density"}, value="beta"),
            "mat-beta-how",
        )
        beta = _tid(ui.number("beta (CPM)", value=0.6), "mat-beta")
        measured = _tid(ui.number("packing density measured", value=None), "mat-measured")
        K = _tid(ui.select(list(COMPACTION_INDEX), value="wet packing", label="test (K)"), "mat-K")
        kval = _tid(ui.number("k-value (empty: by role)", value=None), "mat-kvalue")
        measured.bind_visibility_from(how, "value", value="measured")
        K.bind_visibility_from(how, "value", value="measured")
        beta.bind_visibility_from(how, "value", value="beta")
    msg = ui.column()

    def save() -> None:
        msg.clear()
        try:
            given = how.value == "beta"
            doc = material_document(
                psd,
                name=(name.value or "").strip(),
                role=role.value,
                density=density.value,
                beta=beta.value if given else None,
                packing_density=None if given else measured.value,
                K=None if given else K.value,
                k_value=kval.value,
                note=f"PSD from {Path(source).name} ({psd.meta.get('format', 'table')}), "
                "imported in cempack serve",
            )
            path = _p().save_material(doc)
        except CempackError as exc:
            _error(str(exc), msg)
            return
        with msg:
            _tid(ui.label(f"saved as materials/{path.name}").classes("text-positive"), "saved")
        ui.notify(f"saved {doc['material']['name']}", type="positive")

    _tid(ui.button("Save as material", on_click=save), "mat-save")


def _upload_card(path: Path, where: Any) -> None:
    """What was read from one export: layout, columns, curves, and the material form."""
    from ...psd.formats import FORMATS

    with where, _tid(ui.card().classes("w-full"), f"upload-{path.name}"):
        ui.label(path.name).classes("text-subtitle1 text-bold")
        opts = {"auto": "detect the layout", **{k: f"{k}: {v}" for k, v in FORMATS.items()}}
        _tid(
            ui.select(
                opts,
                value="auto",
                label="layout (fix the detection if needed)",
                on_change=lambda e: show(e.value),
            ).classes("w-96"),
            "format",
        )
        body = ui.column().classes("w-full")

        def show(fmt: str) -> None:
            body.clear()
            with body:
                try:
                    psd = _p().read_upload(path, fmt)
                except CempackError as exc:
                    _error(f"{path.name}: {exc}", body)
                    return
                with ui.row().classes("w-full no-wrap"):
                    with ui.column():
                        _table(["", ""], _preview_rows(psd), "preview")
                        _table(
                            ["d10", "d50", "d90", "d_max"],
                            [[psd.d10, psd.d50, psd.d90, psd.d_max]],
                            "d50",
                        )
                    cum, dens, _ = _psd_figures(psd)
                    ui.plotly(cum).classes("w-96")
                    ui.plotly(dens).classes("w-96")
                _material_form(psd, path.name, body)

        show("auto")


@ui.page("/import")
def import_page() -> None:
    """Drop exports; each is parsed and shown, then saved as a material."""
    _frame("Import")
    ui.markdown(
        "Drop laser-diffraction exports (Malvern Mastersizer, Horiba, Sympatec, Microtrac, "
        "Beckman Coulter) or a spreadsheet table of size and passing. Each is read as "
        "`cempack psd` reads it; check the layout and curve, then save it as a material. "
        f"Files larger than {MAX_UPLOAD_BYTES // 2**20} MiB are refused."
    )

    async def on_upload(e: Any) -> None:
        data = await e.file.read()
        path = None
        try:
            path = _p().save_upload(e.file.name, data)
            _p().read_upload(path)
        except CempackError as exc:
            if path is not None:  # kept only once it reads
                path.unlink(missing_ok=True)
            _error(f"{e.file.name}: {exc}", messages)
            return
        _upload_card(path, cards)

    def rejected() -> None:
        _error(
            f"a file was refused: larger than {MAX_UPLOAD_BYTES // 2**20} MiB (instrument "
            "exports are kilobytes)",
            messages,
        )

    _tid(
        ui.upload(
            label="instrument exports",
            multiple=True,
            auto_upload=True,
            max_file_size=MAX_UPLOAD_BYTES,
            on_upload=on_upload,
            on_rejected=rejected,
        ).classes("w-96"),
        "upload",
    )
    messages = ui.column()
    cards = ui.column().classes("w-full")


# ---------------------------------------------------------------------- materials
@ui.page("/materials")
def materials_page() -> None:
    """The project's material files, edited and deleted in place."""
    _frame("Materials")
    from ...mix.materials import ROLES

    @ui.refreshable
    def listing() -> None:
        rows = _p().materials()
        if not rows:
            ui.label("No materials yet: import an export first.")
            ui.link("Import", "/import")
            return
        for r in rows:
            with _tid(ui.card().classes("w-full"), f"material-{r['stem']}"):
                if "error" in r:
                    ui.label(f"{r['file']}: unreadable: {r['error']}").classes("text-negative")
                    continue
                with ui.row().classes("items-center w-full"):
                    ui.label(r["name"]).classes("text-bold w-48")
                    ui.label(f"{r['role']}, {r['density_g_cm3']:g} g/cm3, k {r['k_value']:g}")
                    ui.label(r["beta_source"])
                    ui.label(f"d50 {r['d50_um']:.3g} {UM}, d_max {r['d_max_um']:.3g} {UM}")
                    ui.space()
                    _tid(ui.button("Edit", on_click=lambda r=r: edit(r)).props("flat"), "edit")
                    _tid(
                        ui.button("Delete", on_click=lambda r=r: delete(r)).props(
                            "flat color=negative"
                        ),
                        "delete",
                    )

    def _apply(change: Any, msg: Any, dlg: Any) -> None:
        """Make a change to the library; its error on the dialog, else close and re-list."""
        try:
            change()
        except CempackError as exc:
            _error(str(exc), msg)
            return
        dlg.close()
        listing.refresh()

    def edit(r: dict) -> None:
        doc = _p().material_doc(r["stem"])
        m = doc["material"]
        with ui.dialog() as dlg, ui.card():
            ui.label(f"Edit {r['file']}").classes("text-bold")
            name = _tid(ui.input("name", value=m["name"]), "edit-name")
            role = _tid(ui.select(list(ROLES), value=m["role"], label="role"), "edit-role")
            dens = _tid(ui.number("density [g/cm3]", value=m["density"]), "edit-density")
            pk = m.get("packing", {})
            beta = _tid(
                ui.number("beta (empty: use the measured value)", value=pk.get("beta")), "edit-beta"
            )
            kval = _tid(
                ui.number("k-value (empty: by role)", value=m.get("k_value")), "edit-kvalue"
            )
            msg = ui.column()

            def save() -> None:
                msg.clear()
                new = {**m, "name": name.value, "role": role.value, "density": dens.value}
                packing = dict(pk)
                if beta.value is not None:
                    packing = {"beta": beta.value}
                new["packing"] = packing
                new.pop("k_value", None)
                if kval.value is not None:
                    new["k_value"] = kval.value
                _apply(
                    lambda: _p().save_material({**doc, "material": new}, replace=r["stem"]),
                    msg,
                    dlg,
                )

            with ui.row():
                _tid(ui.button("Save", on_click=save), "edit-save")
                ui.button("Cancel", on_click=dlg.close).props("flat")
        dlg.open()

    def delete(r: dict) -> None:
        with ui.dialog() as dlg, ui.card():
            ui.label(f"Delete {r['name']} ({r['file']})?")
            msg = ui.column()

            def yes() -> None:
                _apply(lambda: _p().delete_material(r["stem"]), msg, dlg)

            with ui.row():
                _tid(ui.button("Delete", on_click=yes).props("color=negative"), "delete-yes")
                ui.button("Keep", on_click=dlg.close).props("flat")
        dlg.open()

    listing()


# ---------------------------------------------------------------------- blend
def _blend_compute(
    stems: list[str],
    bounds: dict[str, tuple],
    pc: float | None,
    step: float,
    K: float,
    target: str | None,
    q: float | None,
) -> dict[str, Any]:
    """The CPM grid search and the target fit (in a worker thread)."""
    from ...io import load_material
    from ...mix.grading import closest_blend
    from ...mix.materials import Mix
    from ...mix.optimize import combination_grid
    from ...psd import blend

    mats = [load_material(_p().material_path(s)) for s in stems]
    lower = [bounds[s][0] for s in stems]
    upper = [bounds[s][1] for s in stems]
    fixed = {i: pc for i, m in enumerate(mats) if m.role == "cement"} if pc is not None else {}
    if pc is not None and not fixed:
        raise CempackError("a PC share is set but no chosen material has the role 'cement'")
    grid = combination_grid(mats, step, K, lower=lower, upper=upper, fixed=fixed)
    if grid.phi.size == 0:
        raise CempackError("no blend on the grid meets the bounds")
    out: dict[str, Any] = {"grid": grid, "mats": mats, "stems": stems}
    if target:
        fit = closest_blend(mats, grid.fractions, target, q=q)
        out["fit"] = fit
        out["fit_phi"] = Mix(mats, list(fit.fractions)).packing_density(K)
        out["curve"] = (fit.sizes, fit.passing, fit.target, fit.target_name)
    else:
        b = blend([m.psd for m in mats], list(grid.fractions[0]))
        out["curve"] = (b.sizes, b.passing, None, None)
    return out


@ui.page("/blend")
def blend_page() -> None:
    """CPM-densest and target-closest blends of chosen materials."""
    _frame("Blend")
    from ...mix.cpm import COMPACTION_INDEX

    mats = [r for r in _p().materials() if "error" not in r]
    if len(mats) < 2:
        ui.label("Blending needs at least two materials: import exports first.")
        ui.link("Import", "/import")
        return
    names = {r["stem"]: f"{r['name']} ({r['role']})" for r in mats}
    with ui.row().classes("items-end"):
        chosen = _tid(
            ui.select(names, value=list(names)[:4], multiple=True, label="materials").classes(
                "w-96"
            ),
            "blend-materials",
        )
        pc = _tid(ui.number("PC share fixed at (empty: free)", value=0.25), "blend-pc")
        step = _tid(ui.number("grid step", value=0.01), "blend-step")
        K = _tid(
            ui.select(
                list(COMPACTION_INDEX), value="vibration+compression", label="compaction (K)"
            ),
            "blend-K",
        )
        target = _tid(
            ui.select(
                {
                    "": "none",
                    "fuller": "Fuller",
                    "aa": "Andreasen",
                    "modified-aa": "modified Andreasen",
                },
                value="",
                label="target curve",
            ),
            "blend-target",
        )
        q = _tid(ui.number("q", value=0.25), "blend-q")
    bounds_box = ui.row()
    bounds: dict[str, tuple[Any, Any]] = {}

    def draw_bounds() -> None:
        bounds_box.clear()
        bounds.clear()
        with bounds_box:
            for s in chosen.value or []:
                with ui.column().classes("q-pa-xs"):
                    ui.label(names[s]).classes("text-caption")
                    lo = _tid(ui.number("min", value=0.0).classes("w-24"), f"min-{s}")
                    hi = _tid(ui.number("max", value=1.0).classes("w-24"), f"max-{s}")
                    bounds[s] = (lo, hi)

    chosen.on_value_change(lambda _: draw_bounds())
    draw_bounds()
    find_btn = _tid(ui.button("Find blends"), "blend-find")
    msg = ui.column()
    results = ui.column().classes("w-full")

    async def find() -> None:
        msg.clear()
        results.clear()
        stems = list(chosen.value or [])
        if len(stems) < 2:
            _error("choose at least two materials", msg)
            return
        try:
            b = {s: (bounds[s][0].value, bounds[s][1].value) for s in stems}
            from ...mix.cpm import compaction_index_for

            Kv = compaction_index_for(K.value)
            with msg:
                spinner = ui.spinner()
            r = await run.io_bound(
                _blend_compute, stems, b, pc.value, step.value, Kv, target.value or None, q.value
            )
        except CempackError as exc:
            msg.clear()
            _error(str(exc), msg)
            return
        spinner.delete()
        _blend_results(r, results, Kv)

    find_btn.on_click(find)


def _blend_results(r: dict[str, Any], where: Any, K: float) -> None:
    grid, mats, stems = r["grid"], r["mats"], r["stems"]
    nm = [m.name for m in mats]
    with where:
        ui.label(f"{grid.phi.size:,} blends on the grid (K = {K:g}); the densest first")
        top = grid.table(10)
        _table(
            [*nm, "gamma", "Phi"],
            [[t[n] for n in nm] + [t["gamma"], t["phi"]] for t in top],
            "blend-top",
        )
        best = dict(zip(stems, grid.fractions[0].tolist(), strict=True))
        chosen = {"densest": best}
        _tid(
            ui.label(
                "CPM-densest: "
                + ", ".join(f"{n} {f:.3f}" for n, f in zip(nm, grid.fractions[0], strict=True))
                + f"; Phi {grid.phi[0]:.4f}"
            ),
            "densest",
        ).classes("text-bold")
        if "fit" in r:
            fit = r["fit"]
            chosen["target"] = dict(zip(stems, fit.fractions.tolist(), strict=True))
            _tid(
                ui.label(
                    f"closest to {fit.target_name}: "
                    + ", ".join(f"{n} {f:.3f}" for n, f in zip(nm, fit.fractions, strict=True))
                    + f"; Phi {r['fit_phi']:.4f}; RMS deviation {100 * fit.deviation:.2f} "
                    "% points"
                ),
                "closest",
            )
        with ui.row().classes("w-full no-wrap"):
            sizes, passing, tgt, tname = r["curve"]
            traces = [
                {
                    "x": sizes.tolist(),
                    "y": (100 * passing).tolist(),
                    "mode": "lines",
                    "name": "target-closest blend" if tgt is not None else "densest blend",
                }
            ]
            if tgt is not None:
                traces.append(
                    {
                        "x": sizes.tolist(),
                        "y": (100 * tgt).tolist(),
                        "mode": "lines",
                        "name": tname,
                        "line": {"dash": "dash"},
                    }
                )
            ui.plotly(_curve_figure(traces, "the blend's curve", "passing [%]")).classes("w-1/2")
            if len(mats) == 3:
                F = grid.fractions
                ui.plotly(
                    {
                        "data": [
                            {
                                "type": "scatterternary",
                                "mode": "markers",
                                "a": F[:, 0].tolist(),
                                "b": F[:, 1].tolist(),
                                "c": F[:, 2].tolist(),
                                "marker": {
                                    "color": grid.phi.tolist(),
                                    "colorscale": "Viridis",
                                    "size": 6,
                                    "colorbar": {"title": "Phi"},
                                },
                                "text": [f"Phi {p:.4f}" for p in grid.phi],
                            }
                        ],
                        "layout": {
                            "ternary": {
                                "aaxis": {"title": nm[0]},
                                "baxis": {"title": nm[1]},
                                "caxis": {"title": nm[2]},
                            },
                            "title": {"text": "CPM packing density", "font": {"size": 13}},
                            "height": 360,
                            "margin": {"l": 40, "r": 40, "t": 50, "b": 30},
                        },
                    }
                ).classes("w-1/2")
            elif len(mats) == 2:
                ui.plotly(
                    _curve_figure(
                        [
                            {
                                "x": grid.fractions[:, 1].tolist(),
                                "y": grid.phi.tolist(),
                                "mode": "markers",
                                "name": "Phi",
                            }
                        ],
                        "CPM packing density",
                        "Phi",
                    )
                    | {"layout": {"xaxis": {"title": f"share of {nm[1]}"}, "height": 330}}
                ).classes("w-1/2")
        with ui.row().classes("items-end"):
            name = _tid(ui.input("mix name", value=""), "mix-name")
            which = _tid(
                ui.select({k: f"the {k} blend" for k in chosen}, value="densest", label="save"),
                "mix-which",
            )
            out = ui.column()

            def save() -> None:
                out.clear()
                try:
                    path = _p().save_mix(
                        (name.value or "").strip(),
                        list(chosen[which.value].items()),
                        K=K,
                        classes_per_decade=10,
                    )
                except CempackError as exc:
                    _error(str(exc), out)
                    return
                with out:
                    _tid(
                        ui.label(f"saved as mixes/{path.name}").classes("text-positive"),
                        "mix-saved",
                    )

            _tid(ui.button("Save as mix", on_click=save), "mix-save")


# ---------------------------------------------------------------------- batch
@ui.page("/batch")
def batch_page() -> None:
    """The batch sheet of a mix (``cempack batch``), downloadable as xlsx and csv."""
    _frame("Batch sheet")
    from ...mix.cpm import COMPACTION_INDEX

    mixes = [r for r in _p().mixes() if "error" not in r]
    if not mixes:
        ui.label("No mixes yet: make one on the Blend page.")
        ui.link("Blend", "/blend")
        return
    with ui.row().classes("items-end"):
        mix = _mix_select(mixes, "batch-mix")
        by = _tid(ui.toggle({"wc": "by w/c", "water": "by water"}, value="wc"), "batch-by")
        wc = _tid(ui.number("w/c", value=0.45), "batch-wc")
        water = _tid(ui.number("water [kg/m3]", value=None), "batch-water")
        wc.bind_visibility_from(by, "value", value="wc")
        water.bind_visibility_from(by, "value", value="water")
        air = _tid(ui.number("air (fraction of the paste)", value=0.02), "batch-air")
        sp = _tid(ui.number("superplasticiser [% of PC]", value=0.0), "batch-sp")
        vol = _tid(ui.number("batch volume [L]", value=20.0), "batch-volume")
        K = _tid(
            ui.select(
                ["(the mix's)", *COMPACTION_INDEX], value="(the mix's)", label="K of the CPM check"
            ),
            "batch-K",
        )
    go = _tid(ui.button("Compute batch sheet"), "batch-go")
    out = ui.column().classes("w-full")

    def compute() -> None:
        from ...io import load_mix
        from ...mix.batch import batch_sheet, wc_for_water
        from ...mix.cpm import compaction_index_for

        out.clear()
        try:
            path = _p().mix_path(mix.value)
            m, Km = load_mix(path)
            Kv = Km if K.value == "(the mix's)" else compaction_index_for(K.value)
            w_c = wc.value
            if by.value == "water":
                w_c = wc_for_water(m, water.value, air.value, sp_percent=sp.value)
            sheet = batch_sheet(
                m, w_c, air.value, sp_percent=sp.value, batch_litres=vol.value, K=Kv
            )
        except (CempackError, TypeError) as exc:
            _error(str(exc) if isinstance(exc, CempackError) else "fill in every field", out)
            return
        with out:
            cols, rows = sheet.table()
            _table(cols, rows, "batch-table", digits=5)
            _tid(
                ui.label(
                    f"w/c {sheet.wc:.3f}, w/b {sheet.wb:.3f} (k-values), fresh density "
                    f"{sheet.fresh_density_kg_m3:.0f} kg/m3; solid fraction "
                    f"{sheet.solid_fraction:.3f} against the CPM packing density "
                    f"{sheet.cpm_packing_density:.3f} "
                    f"(K = {Kv:g}); excess water {sheet.excess_water_dm3:.0f} dm3/m3"
                ),
                "batch-ratios",
            )
            for w in sheet.warnings:
                _tid(ui.label(f"warning: {w}").classes("text-orange-9"), "batch-warning")
            stem = f"{mix.value}_wc{sheet.wc:.3f}_air{air.value:g}_sp{sp.value:g}"
            folder = _p().folder("batches")

            def download(kind: str) -> None:
                f = folder / f"{stem}.{kind}"
                (sheet.write_xlsx if kind == "xlsx" else sheet.write_csv)(f)
                ui.download.file(f)

            with ui.row():
                _tid(ui.button("Download xlsx", on_click=lambda: download("xlsx")), "dl-xlsx")
                _tid(ui.button("Download csv", on_click=lambda: download("csv")), "dl-csv")

    go.on_click(compute)


# ---------------------------------------------------------------------- packing
def _job_panel(jid: str, where: Any, render_result: Any) -> None:
    """Progress of a job, polled from its files; cancel; its result once done."""
    folder = _p().folder("runs") / jid
    with where:
        head = _tid(ui.label(""), "job-status")
        bar = _tid(ui.linear_progress(value=0, show_value=False).classes("w-96"), "job-bar")
        cancel_btn = _tid(
            ui.button("Cancel", on_click=lambda: jobs.cancel(folder)).props("color=negative flat"),
            "job-cancel",
        )
        body = ui.column().classes("w-full")
    shown = {"done": False}

    def poll() -> None:
        try:
            s = jobs.status(folder)
        except CempackError as exc:
            head.set_text(str(exc))
            timer.deactivate()
            return
        prog = s.get("progress", {})
        total = prog.get("total") or 0
        frac = (prog.get("done", 0) / total) if total else 0.0
        note = prog.get("text", "") if s["status"] == "running" else s.get("message", "")
        head.set_text(f"{jid}: {s['status']}" + (f" - {note}" if note != s["status"] else ""))
        bar.set_value(frac if s["status"] == "running" else 1.0)
        cancel_btn.set_visibility(s["status"] == "running")
        if s["status"] != "running":
            timer.deactivate()
            bar.set_visibility(False)
            if s["status"] == "done" and not shown["done"]:
                shown["done"] = True
                with body:
                    render_result(s, folder)

    timer = ui.timer(0.5, poll)
    poll()


def _pack_result(s: dict[str, Any], folder: Path) -> None:
    import json

    r = s["result"]
    sp = r["spacing"]
    ui.label(
        f"{r['mix']}: {r['n_placed']:,} particles placed of {r['n_requested']:,}, solid fraction "
        f"{r['realised_solid_fraction']:.4f} of {r['requested_solid_fraction']:.4f}"
        + (" (jammed: not every particle fitted)" if r["jammed"] else "")
    )
    for w in r.get("warnings", []):
        ui.label(f"warning: {w}").classes("text-orange-9")
    rows = [
        [f"mean of the {sp['k']} nearest PC distances [{UM}]", sp["mean_um"]],
        [f"std [{UM}]", sp["std_um"]],
        [f"spread of per-particle means [{UM}]", sp["spread_um"]],
        [f"Poisson baseline (same number density) [{UM}]", sp["poisson_baseline_um"]],
        ["ratio to the baseline", sp["ratio_to_baseline"]],
        ["PC particles", sp["n_particles"]],
    ]
    if sp.get("guarded"):
        rows.append([f"guard-zone mean [{UM}]", sp["guarded"]["mean_um"]])
    _table(["PC spacing", "value"], rows, "spacing-table", digits=5)
    _tid(ui.label(f"{sp['mean_um']:.6g}"), "spacing-mean").classes("hidden")
    with ui.row().classes("w-full no-wrap"):
        h = sp["histogram"]
        e = h["bin_edges_um"]
        centres = [(a + b) / 2 for a, b in zip(e[:-1], e[1:], strict=True)]
        ui.plotly(
            {
                "data": [
                    {
                        "type": "bar",
                        "x": centres,
                        "y": h["counts"],
                        "name": "simulated",
                        "marker": {"color": "#37474f"},
                    }
                ],
                "layout": {
                    "title": {"text": f"{sp['k']}-NN PC distances", "font": {"size": 13}},
                    "xaxis": {"title": f"distance [{UM}]"},
                    "yaxis": {"title": "count"},
                    "shapes": [
                        {
                            "type": "line",
                            "x0": sp["poisson_baseline_um"],
                            "x1": sp["poisson_baseline_um"],
                            "y0": 0,
                            "y1": 1,
                            "yref": "paper",
                            "line": {"color": "red", "dash": "dash"},
                        }
                    ],
                    "annotations": [
                        {
                            "x": sp["poisson_baseline_um"],
                            "y": 1,
                            "yref": "paper",
                            "text": "Poisson mean",
                            "showarrow": False,
                            "font": {"color": "red"},
                        }
                    ],
                    "height": 380,
                    "margin": {"l": 55, "r": 10, "t": 35, "b": 45},
                    "bargap": 0,
                },
            }
        ).classes("w-1/2")
        slab = json.loads((folder / "slab.json").read_text(encoding="utf-8"))
        L = slab["box_edge_um"]
        scale = 420.0 / L  # marker diameter in pixels for a plot about 420 px wide

        def trace(pc: bool) -> dict:
            idx = [i for i, v in enumerate(slab["is_pc"]) if v == pc]
            return {
                "type": "scatter3d",
                "mode": "markers",
                "name": "PC" if pc else "filler",
                "x": [slab["x"][i] for i in idx],
                "y": [slab["y"][i] for i in idx],
                "z": [slab["z"][i] for i in idx],
                "marker": {
                    "size": [max(2 * slab["r"][i] * scale, 1.5) for i in idx],
                    "color": "#c62828" if pc else "#90a4ae",
                    "opacity": 0.9,
                    "line": {"width": 0},
                },
            }

        z0, z1 = slab["z_range_um"]
        ui.plotly(
            {
                "data": [trace(False), trace(True)],
                "layout": {
                    "title": {
                        "text": f"slab z {z0:.0f}-{z1:.0f} {UM} ({len(slab['r']):,} of "
                        f"{slab['n_in_slab']:,} particles, the largest)",
                        "font": {"size": 13},
                    },
                    "scene": {
                        "aspectmode": "manual",
                        "aspectratio": {"x": 1, "y": 1, "z": 0.25},
                        "xaxis": {"range": [0, L]},
                        "yaxis": {"range": [0, L]},
                        "zaxis": {"range": [z0, z1]},
                    },
                    "height": 420,
                    "margin": {"l": 0, "r": 0, "t": 35, "b": 0},
                },
            }
        ).classes("w-1/2")
    where = ui.label(f"files: runs/{folder.name}/packing in the project folder")
    where.classes("text-caption text-grey-8").tooltip(str(folder / "packing"))


@ui.page("/packing")
def packing_page(job: str | None = None) -> None:
    """Estimate, run in the background (cancel, re-attach), then the spacing and a 3-D view."""
    _frame("Packing")
    p = _p()
    mixes = [r for r in p.mixes() if "error" not in r]
    panel = ui.column().classes("w-full")
    if job:
        _job_panel(job, panel, _pack_result)
    if not mixes:
        ui.label("No mixes yet: make one on the Blend page.")
        return
    with ui.row().classes("items-end"):
        mix = _mix_select(mixes, "pack-mix")
        pd = _tid(ui.number("solid fraction of the paste", value=0.60), "pack-pd")
        box = _tid(ui.number(f"box edge [{UM}]", value=200.0), "pack-box")
        dmin = _tid(ui.number(f"d_min [{UM}]", value=6.0), "pack-dmin")
        alg = _tid(ui.select(_algorithm_names(), value="auto", label="placement"), "pack-alg")
        seed = _tid(ui.number("seed", value=0, format="%d"), "pack-seed")
        k = _tid(ui.number("PC neighbours k", value=100, format="%d"), "pack-k")
    est = _tid(ui.label(""), "pack-estimate")
    msg = ui.column()

    def params() -> dict[str, Any]:
        if None in (pd.value, box.value, dmin.value, seed.value, k.value):
            raise CempackError("fill in every field")
        for name, v in (("seed", seed.value), ("k", k.value)):
            if float(v) != int(v):
                raise CempackError(f"{name} must be a whole number, got {v:g}")
        return {
            "mix": str(p.mix_path(mix.value).relative_to(p.root)),
            "packing_density": float(pd.value),
            "box_edge": float(box.value),
            "d_min": float(dmin.value),
            "algorithm": alg.value,
            "seed": int(seed.value),
            "k": int(k.value),
            "boundary": "walls",
        }

    def estimate() -> dict[str, Any] | None:
        from ...io import load_mix
        from ...simulation import estimate as estimate_packing
        from .jobs import pack_options

        msg.clear()
        try:
            prm = params()
            m, _ = load_mix(p.root / prm["mix"])
            e = estimate_packing(m, pack_options(prm))
        except CempackError as exc:
            est.set_text("")
            _error(str(exc), msg)
            return None
        per = ", ".join(f"{n} {c:,.0f}" for n, c in e["per_material"].items())
        est.set_text(
            f"about {e['n_particles']:,.0f} particles ({per}), "
            f"{e['bytes'] / 1e9:.2g} GB of memory, roughly {e['seconds']:.0f} s"
        )
        return prm

    for el in (mix, pd, box, dmin, alg):
        el.on_value_change(lambda _: estimate())
    estimate()

    def start() -> None:
        prm = estimate()
        if prm is None:
            return
        try:
            jid = jobs.start(p, "pack", prm)
        except CempackError as exc:
            _error(str(exc), msg)
            return
        ui.navigate.to(f"/packing?job={jid}")

    _tid(ui.button("Run packing", on_click=start), "pack-run")

    ui.label("Runs").classes("text-h6 q-mt-md")

    @ui.refreshable
    def runs() -> None:
        for s in jobs.list_jobs(p, "pack")[:20]:
            prm = s.get("params", {})
            with ui.row().classes("items-center"):
                ui.link(s["id"], f"/packing?job={s['id']}")
                ui.label(
                    f"{Path(prm.get('mix', '?')).stem}, box {prm.get('box_edge', 0):g} "
                    f"{UM}, seed {prm.get('seed')}: {s['status']}"
                )

    runs()
    ui.timer(2.0, runs.refresh)


# ---------------------------------------------------------------------- study
def _study_result(s: dict[str, Any], folder: Path) -> None:
    r = s["result"]
    for f in r["regressions"].values():
        ui.label(f"strength vs {f['x_name']}: R2 = {f['r2']:.3f} (paper {f['paper_r2']})")
    report = folder / r["report"]
    text = report.read_text(encoding="utf-8")
    base = f"/runs/{folder.name}/{Path(r['report']).parent.as_posix()}"
    import re

    text = re.sub(r"\]\((?!https?:)([^)]+\.png)\)", lambda m: f"]({base}/{m.group(1)})", text)
    # code-friendly: mix names such as M_C28_0.60 are not emphasis
    ui.add_css(
        ".report h1 {font-size: 1.9rem; line-height: 2.3rem} "
        ".report h2 {font-size: 1.45rem; line-height: 1.9rem}"
    )
    md = ui.markdown(text, extras=["fenced-code-blocks", "tables", "code-friendly"])
    _tid(md.classes("w-full report"), "report")


def _sweep_result(s: dict[str, Any], folder: Path) -> None:
    import csv

    r = s["result"]
    ui.label(f"{r['n_tasks']} packings: {r['n_ok']} ok, {r['n_failed']} failed")
    with open(folder / r["results_csv"], encoding="utf-8", newline="") as fh:
        rows = list(csv.reader(fh))
    if rows:
        keep = [
            c
            for c in (
                "mix",
                "seed",
                "box_edge",
                "n_placed",
                "spacing_mean_um",
                "spacing_std_um",
                "spacing_poisson_baseline_um",
            )
            if c in rows[0]
        ]
        idx = [rows[0].index(c) for c in keep]
        body = [[_cell(row[i]) for i in idx] for row in rows[1:]]
        _table(keep, body, "sweep-table")


def _cell(v: str) -> Any:
    try:
        return float(v)
    except ValueError:
        return v


@ui.page("/study")
def study_page(job: str | None = None) -> None:
    """The paper's reproduction (``cempack paper``) and seed sweeps on a local Dask cluster."""
    _frame("Study")
    from ...workflows.paper import paper_pastes

    p = _p()
    panel = ui.column().classes("w-full")
    if job:
        kind = job.split("-", 1)[0]
        _job_panel(job, panel, _study_result if kind == "study" else _sweep_result)
    ui.label("The paper's study").classes("text-h6")
    ui.markdown(
        "Seven pastes: mix design, CPM, packings at the measured packing density, "
        "100-NN PC spacing and the strength regressions. The paper's container is "
        f"1000 {UM} (about two minutes); a smaller one is quicker."
    )
    with ui.row().classes("items-end"):
        sim = _tid(ui.checkbox("simulate the packings", value=True), "study-sim")
        box = _tid(ui.number(f"box edge [{UM}] (empty: the paper's)", value=None), "study-box")
        seeds = _tid(ui.number("seeds", value=1, format="%d"), "study-seeds")
    msg = ui.column()

    def go(kind: str, prm: dict[str, Any]) -> None:
        try:
            jid = jobs.start(p, kind, prm)
        except CempackError as exc:
            _error(str(exc), msg)
            return
        ui.navigate.to(f"/study?job={jid}")

    _tid(
        ui.button(
            "Run the study",
            on_click=lambda: go(
                "study",
                {
                    "simulate": bool(sim.value),
                    "box_edge": box.value,
                    "seeds": int(seeds.value or 1),
                },
            ),
        ),
        "study-run",
    )
    ui.label("Sweep: seeds of the paper's pastes on a local Dask cluster").classes(
        "text-h6 q-mt-md"
    )
    names = [x.mix for x in paper_pastes()]
    with ui.row().classes("items-end"):
        pastes = _tid(
            ui.select(names, value=names[:2], multiple=True, label="pastes").classes("w-96"),
            "sweep-pastes",
        )
        sseeds = _tid(ui.number("seeds", value=2, format="%d"), "sweep-seeds")
        sbox = _tid(ui.number(f"box edge [{UM}]", value=200.0), "sweep-box")
        workers = _tid(ui.number("workers", value=2, format="%d"), "sweep-workers")
    _tid(
        ui.button(
            "Run the sweep",
            on_click=lambda: go(
                "sweep",
                {
                    "pastes": list(pastes.value or []),
                    "seeds": int(sseeds.value or 1),
                    "box_edge": float(sbox.value or 200.0),
                    "workers": int(workers.value or 1),
                },
            ),
        ),
        "sweep-run",
    )
    ui.label("Runs").classes("text-h6 q-mt-md")
    for s in [*jobs.list_jobs(p, "study"), *jobs.list_jobs(p, "sweep")][:20]:
        with ui.row():
            ui.link(s["id"], f"/study?job={s['id']}")
            ui.label(s["status"])


def mount(project: Project) -> None:
    """Point the pages at a project and serve its run folders (figures of reports).

    Parameters
    ----------
    project : Project
        The project folder of the server.
    """
    global PROJECT
    PROJECT = project
    app.add_static_files("/runs", str(project.folder("runs")))


def _algorithm_names() -> list[str]:
    """The registered packing algorithms (imported when the Packing page is drawn: the
    registry loads the compiled kernels)."""
    from ...simulation.packing import algorithms

    return list(algorithms())
