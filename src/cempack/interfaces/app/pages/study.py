"""The Study page: the paper's reproduction and sweeps as jobs."""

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
    project,
    table,
    tid,
)


# ---------------------------------------------------------------------- study
def _study_result(s: dict[str, Any], folder: Path) -> None:
    r = s["result"]
    for f in r["regressions"].values():
        ui.label(f"strength vs {f['x_name']}: R2 = {f['r2']:.3f} (paper {f['paper_r2']})")
    report = jobs.job_file(folder, r["report"])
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
    tid(md.classes("w-full report"), "report")


def _sweep_result(s: dict[str, Any], folder: Path) -> None:
    import csv

    r = s["result"]
    ui.label(f"{r['n_tasks']} packings: {r['n_ok']} ok, {r['n_failed']} failed")
    with open(jobs.job_file(folder, r["results_csv"]), encoding="utf-8", newline="") as fh:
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
        table(keep, body, "sweep-table")


def _cell(v: str) -> Any:
    try:
        return float(v)
    except ValueError:
        return v


@ui.page("/study")
def study_page(job: str | None = None) -> None:
    """The paper's reproduction (``cempack paper``) and seed sweeps on a local Dask cluster."""
    frame("Study")
    from ....workflows.paper import paper_pastes

    p = project()
    panel = ui.column().classes("w-full")
    if job:
        kind = job.split("-", 1)[0]
        job_panel(job, panel, _study_result if kind == "study" else _sweep_result)
    ui.label("The paper's study").classes("text-h6")
    ui.markdown(
        "Seven pastes: mix design, CPM, packings at the measured packing density, "
        "100-NN PC spacing and the strength regressions. The paper's container is "
        f"1000 {UM} (about two minutes); a smaller one is quicker."
    )
    with ui.row().classes("items-end"):
        sim = tid(ui.checkbox("simulate the packings", value=True), "study-sim")
        box = tid(ui.number(f"box edge [{UM}] (empty: the paper's)", value=None), "study-box")
        seeds = tid(ui.number("seeds", value=1, format="%d"), "study-seeds")
    msg = ui.column()

    def go(kind: str, prm: dict[str, Any]) -> None:
        try:
            jid = jobs.start(p, kind, prm)
        except CempackError as exc:
            error(str(exc), msg)
            return
        ui.navigate.to(f"/study?job={jid}")

    tid(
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
        pastes = tid(
            ui.select(names, value=names[:2], multiple=True, label="pastes").classes("w-96"),
            "sweep-pastes",
        )
        sseeds = tid(ui.number("seeds", value=2, format="%d"), "sweep-seeds")
        sbox = tid(ui.number(f"box edge [{UM}]", value=200.0), "sweep-box")
        workers = tid(ui.number("workers", value=2, format="%d"), "sweep-workers")
    tid(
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
