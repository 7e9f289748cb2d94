"""The start page: the workflow's pages in order."""

from __future__ import annotations

from nicegui import ui

from .. import jobs
from .widgets import (
    PAGES,
    frame,
    project,
    tid,
)


# ---------------------------------------------------------------------- home
@ui.page("/")
def home_page() -> None:
    """What the app is for, the steps, and what the project holds."""
    frame("Start")
    p = project()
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
    tid(
        ui.label(
            f"Project folder {p.root.name}: {n_m} materials, {n_x} mixes, {n_r} runs."
        ).tooltip(str(p.root)),
        "project",
    ).classes("q-mt-md text-grey-8")
