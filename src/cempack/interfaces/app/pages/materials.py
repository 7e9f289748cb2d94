"""The Materials page: the project's material library, edited and deleted, and its mixes
(deleted)."""

from __future__ import annotations

from typing import Any

from nicegui import ui

from ....errors import CempackError
from .widgets import (
    UM,
    error,
    frame,
    page_message,
    project,
    tid,
)


# ---------------------------------------------------------------------- materials
@ui.page("/materials")
def materials_page() -> None:
    """The project's material files, edited and deleted in place."""
    frame("Materials")
    from ....mix.materials import ROLES

    @ui.refreshable
    def listing() -> None:
        rows = project().materials()
        if not rows:
            ui.label("No materials yet: import an export first.")
            ui.link("Import", "/import")
            return
        for r in rows:
            with tid(ui.card().classes("w-full"), f"material-{r['stem']}"):
                if "error" in r:
                    ui.label(
                        f"{r['file']}: unreadable: {page_message(r['error'], project().root)}"
                    ).classes("text-negative")
                    continue
                with ui.row().classes("items-center w-full"):
                    ui.label(r["name"]).classes("text-bold w-48")
                    ui.label(f"{r['role']}, {r['density_g_cm3']:g} g/cm3, k {r['k_value']:g}")
                    ui.label(r["beta_source"])
                    ui.label(f"d50 {r['d50_um']:.3g} {UM}, d_max {r['d_max_um']:.3g} {UM}")
                    ui.space()
                    tid(ui.button("Edit", on_click=lambda r=r: edit(r)).props("flat"), "edit")
                    tid(
                        ui.button("Delete", on_click=lambda r=r: delete(r)).props(
                            "flat color=negative"
                        ),
                        "delete",
                    )
        mixes = project().mixes()
        if mixes:
            ui.label("Mixes").classes("text-h6 q-mt-md")
        for r in mixes:
            with (
                tid(ui.card().classes("w-full"), f"mix-{r['stem']}"),
                ui.row().classes("items-center w-full"),
            ):
                if "error" in r:
                    ui.label(
                        f"{r['file']}: unreadable: {page_message(r['error'], project().root)}"
                    ).classes("text-negative")
                else:
                    ui.label(r["name"]).classes("text-bold w-48")
                    ui.label(", ".join(f"{n} {f:.3f}" for n, f in r["components"].items()))
                ui.space()
                tid(
                    ui.button("Delete", on_click=lambda r=r: delete({**r, "kind": "mix"})).props(
                        "flat color=negative"
                    ),
                    "delete",
                )

    def _apply(change: Any, msg: Any, dlg: Any) -> None:
        """Make a change to the library; its error on the dialog, else close and re-list."""
        try:
            change()
        except CempackError as exc:
            error(str(exc), msg)
            return
        dlg.close()
        listing.refresh()

    def edit(r: dict) -> None:
        doc = project().material_doc(r["stem"])
        m = doc["material"]
        with ui.dialog() as dlg, ui.card():
            ui.label(f"Edit {r['file']}").classes("text-bold")
            name = tid(ui.input("name", value=m["name"]), "edit-name")
            role = tid(ui.select(list(ROLES), value=m["role"], label="role"), "edit-role")
            dens = tid(ui.number("density [g/cm3]", value=m["density"]), "edit-density")
            pk = m.get("packing", {})
            beta = tid(
                ui.number("beta (empty: use the measured value)", value=pk.get("beta")), "edit-beta"
            )
            kval = tid(ui.number("k-value (empty: by role)", value=m.get("k_value")), "edit-kvalue")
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
                    lambda: project().save_material({**doc, "material": new}, replace=r["stem"]),
                    msg,
                    dlg,
                )

            with ui.row():
                tid(ui.button("Save", on_click=save), "edit-save")
                ui.button("Cancel", on_click=dlg.close).props("flat")
        dlg.open()

    def delete(r: dict) -> None:
        with ui.dialog() as dlg, ui.card():
            ui.label(f"Delete {r.get('name', r['file'])} ({r['file']})?")
            msg = ui.column()
            p = project()
            drop = p.delete_mix if r.get("kind") == "mix" else p.delete_material

            def yes() -> None:
                _apply(lambda: drop(r["stem"]), msg, dlg)

            with ui.row():
                tid(ui.button("Delete", on_click=yes).props("color=negative"), "delete-yes")
                ui.button("Keep", on_click=dlg.close).props("flat")
        dlg.open()

    listing()
