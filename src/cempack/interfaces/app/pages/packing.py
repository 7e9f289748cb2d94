"""The Packing page: a packing job, its estimate beforehand, its PC spacing after."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from nicegui import ui

from ....errors import CempackError
from .. import jobs
from .widgets import (
    UM,
    error,
    frame,
    job_panel,
    mix_select,
    project,
    table,
    tid,
)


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
    table(["PC spacing", "value"], rows, "spacing-table", digits=5)
    tid(ui.label(f"{sp['mean_um']:.6g}"), "spacing-mean").classes("hidden")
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
                    "xaxis": {"title": {"text": f"distance [{UM}]"}},
                    "yaxis": {"title": {"text": "count"}},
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
        data = [trace(False), trace(True)]
        data += [_sphere_band(inc, z0, z1) for inc in slab.get("inclusions") or []]
        ui.plotly(
            {
                "data": data,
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
    if "itz" in r:
        _itz_result(r["itz"])
    where = ui.label(f"files: runs/{folder.name}/packing in the project folder")
    where.classes("text-caption text-grey-8").tooltip(str(folder / "packing"))


def _sphere_band(inc: list[float], z0: float, z1: float) -> dict:
    """The part of an aggregate sphere (x, y, z, r) between heights z0 and z1, as a plotly
    surface (an empty one where the slab misses it)."""
    import math

    x, y, z, r = inc
    lo, hi = max(z0, z - r), min(z1, z + r)
    if lo >= hi:
        return {"type": "surface", "x": [], "y": [], "z": [], "showscale": False}
    t = [math.acos((hi - z) / r) + k / 12 * (math.acos((lo - z) / r) - math.acos((hi - z) / r))
         for k in range(13)]  # fmt: skip
    f = [2 * math.pi * k / 36 for k in range(37)]
    grid = [[(x + r * math.sin(a) * math.cos(b), y + r * math.sin(a) * math.sin(b),
              z + r * math.cos(a)) for b in f] for a in t]  # fmt: skip
    return {
        "type": "surface", "name": "aggregate", "showscale": False, "opacity": 0.8,
        "colorscale": [[0, "#757575"], [1, "#757575"]], "showlegend": True,
        "x": [[p[0] for p in row] for row in grid], "y": [[p[1] for p in row] for row in grid],
        "z": [[p[2] for p in row] for row in grid],
    }  # fmt: skip


def _itz_result(itz: dict[str, Any]) -> None:
    """The profiles around the aggregate grain over their bulk values, the ITZ widths and
    the first layer (docs/spacing.md, "Profiles around an aggregate")."""
    t = [a + itz["bin_um"] / 2 for a in itz["t_um"]]
    b = itz["bulk"]
    curves = [
        (key, label)
        for key, label in (("solid_fraction", "solid fraction"), ("pc_share", "PC share of solids"),
                           ("number_density", "grain centres per volume"))
        if b[key]
    ]  # fmt: skip
    ui.label("Around the aggregate grain (one seed: the app's profile is mostly noise "
             "beyond the first tens of um; cempack itz gives the seed-to-seed spread)"
             ).classes("text-subtitle1 q-mt-md")  # fmt: skip
    with ui.row().classes("w-full no-wrap"):
        ui.plotly(
            {
                "data": [{"type": "scatter", "mode": "lines+markers", "name": label, "x": t,
                          "y": [v / b[key] for v in itz[key]]} for key, label in curves],
                "layout": {
                    "xaxis": {"title": {"text": f"distance from the aggregate surface [{UM}]"}},
                    "yaxis": {"title": {"text": "over the bulk value"}},
                    "shapes": [{"type": "rect", "xref": "paper", "x0": 0, "x1": 1, "y0": 0.95,
                                "y1": 1.05, "fillcolor": "#e0e0e0", "line": {"width": 0},
                                "layer": "below"}],
                    "height": 360, "margin": {"l": 55, "r": 10, "t": 20, "b": 45},
                },
            }
        ).classes("w-1/2")  # fmt: skip
        w, fl = itz["itz_width_um"], itz["first_layer"]
        rows = [[f"ITZ width, {k.replace('_', ' ')} [{UM}]", w[k]] for k in w]
        rows += [
            [f"grains per 1000 {UM}2 near it", fl["grains_per_1000um2"]],
            ["PC share by number there", fl["pc_number_share"]],
            ["PC share by number in the bulk", fl["pc_number_share_bulk"]],
        ]  # fmt: skip
        with ui.column().classes("w-1/2"):
            table(["around the aggregate", "value"], rows, "itz-table", digits=4)


@ui.page("/packing")
def packing_page(job: str | None = None) -> None:
    """Estimate, run in the background (cancel, re-attach), then the spacing and a 3-D view."""
    frame("Packing")
    p = project()
    mixes = [r for r in p.mixes() if "error" not in r]
    panel = ui.column().classes("w-full")
    if job:
        job_panel(job, panel, _pack_result)
    if not mixes:
        ui.label("No mixes yet: make one on the Blend page.")
        return
    last = _form_of_job(p, job, mixes)
    with ui.row().classes("items-end"):
        mix = mix_select(mixes, "pack-mix", last.get("mix"))
        pd = tid(ui.number("solid fraction of the paste", value=0.60), "pack-pd")
        box = tid(ui.number(f"box edge [{UM}]", value=last.get("box_edge", 200.0)), "pack-box")
        dmin = tid(ui.number(f"d_min [{UM}]", value=last.get("d_min", 6.0)), "pack-dmin")
        alg = tid(
            ui.select(_algorithm_names(), value=last.get("algorithm", "auto"), label="placement"),
            "pack-alg",
        )
        seed = tid(ui.number("seed", value=last.get("seed", 0), format="%d"), "pack-seed")
        k = tid(ui.number("PC neighbours k", value=last.get("k", 100), format="%d"), "pack-k")
        agg_d = last.get("aggregate_um", 0.0)  # a sphere at the box centre (placement rsa)
        agg = tid(ui.number(f"aggregate grain [{UM}] (0: none)", value=agg_d), "pack-aggregate")
    pd_note = tid(ui.label(""), "pack-pd-source")

    def default_pd() -> None:
        """The solid fraction of the mix's last batch sheet, else 0.60."""
        rec = p.sheet_record(mix.value)
        if rec is None:
            pd.set_value(0.60)
            pd_note.set_text("solid fraction: 0.60 (no batch sheet of this mix yet)")
        else:
            pd.set_value(round(float(rec["solid_fraction"]), 4))
            pd_note.set_text(
                f"solid fraction from this mix's batch sheet (w/c {rec.get('wc', 0):.3f}, "
                f"air {rec.get('air', 0):g})"
            )

    if "packing_density" in last:  # the run shown above: its own values
        pd.set_value(last["packing_density"])
        pd_note.set_text("the values of the run shown above")
    else:
        default_pd()
    mix.on_value_change(lambda _: default_pd())
    est = tid(ui.label(""), "pack-estimate")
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
            "aggregate_um": float(agg.value or 0.0),
        }

    def estimate() -> dict[str, Any] | None:
        from ....io import load_mix
        from ....simulation import estimate as estimate_packing
        from ..jobs import pack_options

        msg.clear()
        try:
            prm = params()
            m, _ = load_mix(p.root / prm["mix"])
            e = estimate_packing(m, pack_options(prm))
        except CempackError as exc:
            est.set_text("")
            error(str(exc), msg)
            return None
        per = ", ".join(f"{n} {c:,.0f}" for n, c in e["per_material"].items())
        est.set_text(
            f"about {e['n_particles']:,.0f} particles ({per}), "
            f"{e['bytes'] / 1e9:.2g} GB of memory, roughly {e['seconds']:.0f} s"
        )
        return prm

    for el in (mix, pd, box, dmin, alg, agg):
        el.on_value_change(lambda _: estimate())
    estimate()

    def start() -> None:
        prm = estimate()
        if prm is None:
            return
        try:
            jid = jobs.start(p, "pack", prm)
        except CempackError as exc:
            error(str(exc), msg)
            return
        ui.navigate.to(f"/packing?job={jid}")

    tid(ui.button("Run packing", on_click=start), "pack-run")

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


def _form_of_job(p: Any, job: str | None, mixes: list[dict]) -> dict[str, Any]:
    """The form values of the run a page shows (so that the form does not fall back to its
    defaults after a run): its parameters, the mix as a stem of the list; {} without one."""
    if not job:
        return {}
    try:
        prm = dict(jobs.status(jobs.job_folder(p, job)).get("params", {}))
    except CempackError:
        return {}
    stem = Path(str(prm.pop("mix", ""))).stem
    if stem in {r["stem"] for r in mixes}:
        prm["mix"] = stem
    return prm


def _algorithm_names() -> list[str]:
    """The registered packing algorithms (imported when the Packing page is drawn: the
    registry loads the compiled kernels)."""
    from ....simulation.packing import algorithms

    return list(algorithms())
