"""The process that runs one job of the web app (:mod:`cempack.interfaces.app.jobs`).

``python -m cempack.interfaces.app.worker RUN_FOLDER`` reads ``job.json``, calls the library (the
same functions as ``cempack pack`` + ``cempack spacing``, ``cempack paper`` and ``cempack sweep``),
writes ``progress.json`` as it goes and ``state.json`` at the end. SIGTERM (cancel) stops it
at the next progress call and records ``cancelled``.
"""

from __future__ import annotations

import json
import signal
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from ..._defaults import K_NEIGHBOURS
from ...errors import CempackError
from ...io import write_json

#: Seconds between two writes of progress.json.
PROGRESS_EVERY_S = 0.3
#: Largest number of particles drawn in the 3-D view of a packing (the largest first).
SLAB_MAX_PARTICLES = 3000


class _Progress:
    """The progress callback of :func:`cempack.simulation.simulate` (and of the study and
    sweeps), throttled to one write of progress.json per :data:`PROGRESS_EVERY_S`."""

    def __init__(self, folder: Path, stage: str) -> None:
        self.folder, self.stage, self.last = folder, stage, 0.0
        self.write(0, 1, stage, force=True)

    def write(self, done: float, total: float, text: str, *, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self.last >= PROGRESS_EVERY_S:
            self.last = now
            write_json(
                self.folder / "progress.json",
                {"done": done, "total": total, "text": text, "time": time.time()},
            )

    def __call__(self, done: int, total: int) -> None:
        self.write(done, total, f"{self.stage}: {done:,} of {total:,} particles")

    def dense(self, fraction: float, max_overlap: float) -> None:
        self.write(
            0,
            0,
            f"dense packing: solid fraction {fraction:.4f}, largest overlap "
            f"{max_overlap:.1e} of contact",
        )

    def text(self, text: str) -> None:
        self.write(0, 0, text, force=True)


def _slab(pos: Any, rad: Any, is_pc: Any, L: float) -> dict[str, Any]:
    """The particles whose centres lie in the middle tenth of the box height (at most
    :data:`SLAB_MAX_PARTICLES`, the largest), for the page's 3-D view."""
    import numpy as np

    z0, z1 = 0.45 * L, 0.55 * L
    idx = np.flatnonzero((pos[:, 2] >= z0) & (pos[:, 2] <= z1))
    if idx.size > SLAB_MAX_PARTICLES:
        idx = idx[np.argsort(-rad[idx], kind="stable")[:SLAB_MAX_PARTICLES]]
    return {
        "box_edge_um": L,
        "z_range_um": [z0, z1],
        "n_in_slab": int(((pos[:, 2] >= z0) & (pos[:, 2] <= z1)).sum()),
        "x": pos[idx, 0].round(3).tolist(),
        "y": pos[idx, 1].round(3).tolist(),
        "z": pos[idx, 2].round(3).tolist(),
        "r": rad[idx].round(4).tolist(),
        "is_pc": is_pc[idx].astype(bool).tolist(),
    }


def _itz(run: Any) -> dict[str, Any]:
    """The profiles of a packing around its aggregate grain (2 um shells), for the page."""
    from ...simulation.spacing.profiles import inclusion_profiles

    pk = run.packing
    prof = inclusion_profiles(
        pk.positions, pk.radii, run.is_pc, pk.inclusions, pk.box_edge,
        periodic=pk.boundary == "periodic", seed=pk.seed,
    )  # fmt: skip
    return prof.to_dict()


def run_pack_job(folder: Path, project: Path, params: dict[str, Any]) -> dict[str, Any]:
    """Pack a mix, label it and measure the PC spacing in memory (one
    :func:`cempack.simulation.simulate`, as ``cempack pack`` then ``cempack spacing``
    compute); the packing folder goes to ``folder/packing``."""
    from ...io import load_mix
    from ...simulation import simulate, write_packing_folder
    from .jobs import measure_options, pack_options

    mix_file = (project / params["mix"]).resolve()
    mix, _K = load_mix(mix_file)
    cb = _Progress(folder, "placing")
    run = simulate(mix, pack_options(params), measure_options(params), progress=cb)
    cb.text("writing the packing")
    config = {"pack": {**run.options, "mix": str(mix_file)}}
    summary = run.summary(config)
    summary["spacing"]["histogram"] = run.spacing.coarse_histogram()
    write_packing_folder(run, folder / "packing", config=config, summary=summary)
    pk = run.packing
    slab = _slab(pk.positions, pk.radii, run.is_pc, pk.box_edge)
    slab["inclusions"] = None if pk.inclusions is None else pk.inclusions.tolist()
    write_json(folder / "slab.json", slab)
    extra = {} if pk.inclusions is None else {"itz": _itz(run)}
    return {
        **extra,
        "mix": mix.name,
        "n_placed": summary["n_placed"],
        "n_requested": summary["n_requested"],
        "realised_solid_fraction": summary["realised_solid_fraction"],
        "requested_solid_fraction": summary["requested_solid_fraction"],
        "jammed": summary["jammed"],
        "warnings": summary["warnings"],
        "seconds": summary["timings_s"].get("total"),
        "spacing": summary["spacing"],
    }


def run_study_job(folder: Path, project: Path, params: dict[str, Any]) -> dict[str, Any]:
    """The paper's study (``cempack paper``) into ``folder/study``."""
    from ...workflows.paper import run_study

    cb = _Progress(folder, "study")
    r = run_study(
        folder / "study",
        box_edge=params.get("box_edge"),
        seeds=int(params.get("seeds", 1)),
        k=int(params.get("k", K_NEIGHBOURS)),
        simulate=bool(params.get("simulate", True)),
        progress=lambda text: cb.text(f"packing {text}"),
    )
    return {
        "report": "study/report.md",
        "regressions": {
            key: {"x_name": f["x_name"], "r2": f["r2"], "paper_r2": f["paper_r2"]}
            for key, f in r["regressions"].items()
        },
    }


def run_sweep_job(folder: Path, project: Path, params: dict[str, Any]) -> dict[str, Any]:
    """Seeds of the paper's pastes on a local Dask cluster (``cempack sweep``)."""
    from ...config import SweepSpec
    from ...io import write_text
    from ...limits import available_cpus
    from ...workflows.paper import default_materials_dir, paper_mix, paper_pack_toml, paper_pastes
    from ...workflows.sweep import run_sweep

    cfg = folder / "configs"
    cfg.mkdir(exist_ok=True)
    chosen = set(params["pastes"])
    names = []
    for p in paper_pastes():
        if p.mix in chosen:
            text = paper_pack_toml(p, paper_mix(p), material_dir=str(default_materials_dir()))
            write_text(cfg / f"{p.mix}.toml", text)
            names.append(f"{p.mix}.toml")
    if not names:
        raise CempackError(f"no paste of the paper among {sorted(chosen)}")
    spec = SweepSpec(
        configs=names,
        seeds=list(range(int(params.get("seeds", 2)))),
        box_edge=[float(params["box_edge"])],
        k=int(params.get("k", K_NEIGHBOURS)),
    )
    cb = _Progress(folder, "tasks")
    res = run_sweep(
        spec,
        cfg,
        folder / "sweep",
        # at most one Dask worker per CPU this process may use, whatever the page asked
        n_workers=min(int(params.get("workers", 2)), available_cpus()),
        progress=lambda done, total: cb.write(done, total, f"{done} of {total} packings"),
    )
    if res.interrupted:
        raise KeyboardInterrupt
    return {**res.to_dict(), "results_csv": "sweep/results.csv"}


def run_eco_job(folder: Path, project: Path, params: dict[str, Any]) -> dict[str, Any]:
    """The eco-design search (``cempack eco``) of a concrete file with a strength model,
    into ``folder/eco`` (candidates.csv, front.csv, eco.json, front.png)."""
    from ...strength.eco import grid
    from ...workflows.concrete import run_eco

    cb = _Progress(folder, "searching")
    cb.text("searching the grid")
    grids = {k: grid(*params[k], k) for k in ("cement_kg", "wc", "filler_share", "sand_share")}
    res = run_eco(
        (project / params["concrete"]).resolve(),
        (project / params["model"]).resolve(),
        float(params["target"]),
        folder / "eco",
        objective=params.get("objective", "co2"),
        **grids,
    )
    return {**res.to_dict(), "front_png": "eco/front.png", "front_csv": "eco/front.csv"}


JOBS = {"pack": run_pack_job, "study": run_study_job, "sweep": run_sweep_job, "eco": run_eco_job}


def main(folder: str) -> int:
    """Run the job of a run folder; returns the exit code."""
    d = Path(folder)
    job = json.loads((d / "job.json").read_text(encoding="utf-8"))

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    state: dict[str, Any] = {"status": "running", "message": "", "started": time.time()}
    write_json(d / "state.json", state)
    try:
        result = JOBS[job["kind"]](d, Path(job["project"]), job["params"])
        state.update(status="done", message="done", result=result)
    except KeyboardInterrupt:
        state.update(status="cancelled", message="cancelled")
    except CempackError as exc:
        state.update(status="failed", message=str(exc))
    except Exception as exc:  # noqa: BLE001 - reported on the page, the traceback in the log
        traceback.print_exc()
        state.update(status="failed", message=f"{type(exc).__name__}: {exc}")
    state["finished"] = time.time()
    write_json(d / "state.json", state)
    return 0 if state["status"] == "done" else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
