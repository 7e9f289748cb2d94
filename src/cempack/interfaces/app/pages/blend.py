"""The Blend page: the CPM-densest and target-curve blends, saved as mixes."""

from __future__ import annotations

from typing import Any

from nicegui import run, ui

from ....errors import CempackError
from .widgets import (
    curve_figure,
    error,
    frame,
    project,
    table,
    tid,
)

#: Size classes per decade of the CPM of the blends this page finds and of the mixes it
#: saves (one value, so that the Blend and Batch pages agree on Phi).
MIX_CLASSES_PER_DECADE = 10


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
    """The CPM grid search and the target fit (in a worker thread):
    :func:`cempack.mix.optimize.blend_search`, as ``cempack optimize`` does."""
    from ....io import load_material
    from ....mix.optimize import blend_search
    from ....psd import blend

    mats = [load_material(project().material_path(s)) for s in stems]
    fixed = {i: pc for i, m in enumerate(mats) if m.role == "cement"} if pc is not None else {}
    if pc is not None and not fixed:
        raise CempackError("a PC share is set but no chosen material has the role 'cement'")
    found = blend_search(
        mats,
        step,
        K,
        lower=[bounds[s][0] for s in stems],
        upper=[bounds[s][1] for s in stems],
        fixed=fixed,
        # the size classes of the mix file it saves, so that the Batch page, which reads
        # that file, gives the same Phi
        classes_per_decade=MIX_CLASSES_PER_DECADE,
        target=target or None,
        q=q,
    )
    grid, fit = found.grid, found.fit
    out: dict[str, Any] = {"grid": grid, "mats": mats, "stems": stems}
    if fit is not None:
        out["fit"] = fit
        out["fit_phi"] = found.fit_phi
        out["curve"] = (fit.sizes, fit.passing, fit.target, fit.target_name)
    else:
        b = blend([m.psd for m in mats], list(grid.fractions[0]))
        out["curve"] = (b.sizes, b.passing, None, None)
    return out


@ui.page("/blend")
def blend_page() -> None:
    """CPM-densest and target-closest blends of chosen materials."""
    frame("Blend")
    from ....mix.cpm import COMPACTION_INDEX

    mats = [r for r in project().materials() if "error" not in r]
    if len(mats) < 2:
        ui.label("Blending needs at least two materials: import exports first.")
        ui.link("Import", "/import")
        return
    names = {r["stem"]: f"{r['name']} ({r['role']})" for r in mats}
    with ui.row().classes("items-end"):
        chosen = tid(
            ui.select(names, value=list(names)[:4], multiple=True, label="materials").classes(
                "w-96"
            ),
            "blend-materials",
        )
        pc = tid(ui.number("PC share fixed at (empty: free)", value=0.25), "blend-pc")
        step = tid(ui.number("grid step", value=0.01), "blend-step")
        K = tid(
            ui.select(
                list(COMPACTION_INDEX), value="vibration+compression", label="compaction (K)"
            ),
            "blend-K",
        )
        target = tid(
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
        q = tid(ui.number("q", value=0.25), "blend-q")
    bounds_box = ui.row()
    bounds: dict[str, tuple[Any, Any]] = {}

    def draw_bounds() -> None:
        bounds_box.clear()
        bounds.clear()
        with bounds_box:
            for s in chosen.value or []:
                with ui.column().classes("q-pa-xs"):
                    ui.label(names[s]).classes("text-caption")
                    lo = tid(ui.number("min", value=0.0).classes("w-24"), f"min-{s}")
                    hi = tid(ui.number("max", value=1.0).classes("w-24"), f"max-{s}")
                    bounds[s] = (lo, hi)

    chosen.on_value_change(lambda _: draw_bounds())
    draw_bounds()
    find_btn = tid(ui.button("Find blends"), "blend-find")
    msg = ui.column()
    results = ui.column().classes("w-full")

    async def find() -> None:
        msg.clear()
        results.clear()
        stems = list(chosen.value or [])
        if len(stems) < 2:
            error("choose at least two materials", msg)
            return
        try:
            b = {s: (bounds[s][0].value, bounds[s][1].value) for s in stems}
            from ....mix.cpm import compaction_index_for

            Kv = compaction_index_for(K.value)
            with msg:
                spinner = ui.spinner()
            r = await run.io_bound(
                _blend_compute, stems, b, pc.value, step.value, Kv, target.value or None, q.value
            )
        except CempackError as exc:
            msg.clear()
            error(str(exc), msg)
            return
        spinner.delete()
        _blend_results(r, results, Kv)

    find_btn.on_click(find)


def _map_figure(grid: Any, nm: list[str]) -> None:
    """The grid's packing density as a ternary map (three materials) or a curve against
    the second one's share (two)."""
    if len(nm) == 3:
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
                            "colorbar": {"title": {"text": "Phi"}},
                        },
                        "text": [f"Phi {p:.4f}" for p in grid.phi],
                    }
                ],
                "layout": {
                    "ternary": {
                        "aaxis": {"title": {"text": nm[0]}},
                        "baxis": {"title": {"text": nm[1]}},
                        "caxis": {"title": {"text": nm[2]}},
                    },
                    # left, clear of the first material's name at the top corner
                    "title": {"text": "CPM packing density", "font": {"size": 13}, "x": 0.02},
                    "height": 380,
                    "margin": {"l": 40, "r": 40, "t": 70, "b": 30},
                },
            }
        ).classes("w-1/2")
    elif len(nm) == 2:
        fig = curve_figure(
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
        fig["layout"]["xaxis"] = {"title": {"text": f"share of {nm[1]} (volume)"}}
        ui.plotly(fig).classes("w-1/2")


def _blend_results(r: dict[str, Any], where: Any, K: float) -> None:
    grid, mats, stems = r["grid"], r["mats"], r["stems"]
    nm = [m.name for m in mats]
    with where:
        ui.label(f"{grid.phi.size:,} blends on the grid (K = {K:g}); the densest first")
        top = grid.table(10)
        table(
            [*nm, "gamma", "Phi"],
            [[t[n] for n in nm] + [t["gamma"], t["phi"]] for t in top],
            "blend-top",
        )
        best = dict(zip(stems, grid.fractions[0].tolist(), strict=True))
        chosen = {"densest": best}
        tid(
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
            tid(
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
            ui.plotly(curve_figure(traces, "the blend's curve", "passing [%]")).classes("w-1/2")
            _map_figure(grid, nm)
        with ui.row().classes("items-end"):
            name = tid(ui.input("mix name", value=""), "mix-name")
            which = tid(
                ui.select({k: f"the {k} blend" for k in chosen}, value="densest", label="save"),
                "mix-which",
            )
            out = ui.column()

            def save() -> None:
                out.clear()
                try:
                    path = project().save_mix(
                        (name.value or "").strip(),
                        list(chosen[which.value].items()),
                        K=K,
                        classes_per_decade=MIX_CLASSES_PER_DECADE,
                    )
                except CempackError as exc:
                    error(str(exc), out)
                    return
                with out:
                    tid(
                        ui.label(f"saved as mixes/{path.name}").classes("text-positive"),
                        "mix-saved",
                    )

            tid(ui.button("Save as mix", on_click=save), "mix-save")
