"""Sweeps over many mixes on a Dask cluster: one task per packing, results in one table.

A sweep file lists run configs (``[pack]`` + a mix, as for ``cempack run``) and the values to
vary; the tasks are their cartesian product (or an explicit list)::

    [sweep]
    configs = ["../paper/M_C28_0.60.toml", "../paper/M_C20_0.84.toml"]
    seeds = [0, 1, 2, 3, 4]
    box_edge = [300.0]          # optional lists: packing_density, d_min, box_edge
    k = 100
    write_particles = false

Each task packs one mix (population, placement, labels) and computes its PC spacing. The
client writes each finished task to ``DIR/tasks/<task id>.json`` as it arrives (to a
temporary name, then renamed), so an interrupted sweep (Ctrl-C, a killed worker or client)
loses no finished result, and running the same sweep again skips the tasks already done. A
task id is the hash of what the task computes (:func:`task_key`: resolved options, material
and PSD data, k, version), so an edited config or material file is run again; a task file
that cannot be read counts as not done. ``DIR/results.parquet`` (and ``results.csv``) has one
row per task:
inputs, realised N and solid fraction, spacing statistics, timings and status; a failing
task is recorded with its error and does not stop the others.

Engine: Dask distributed. By default a ``LocalCluster`` with one single-threaded worker
process per core; ``scheduler="tcp://host:port"`` (or ``DASK_SCHEDULER_ADDRESS``) uses an
existing cluster; ``scheduler="serial"`` runs the tasks in this process. Each task pins
numba and the neighbour queries to ``threads_per_task`` threads so that workers do not
oversubscribe cores.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import socket
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .._dask import check_scheduler_address, dask_client
from ..config import SweepFile, SweepSpec, SweepTask, load_toml, validate
from ..errors import CempackError
from ..io import write_json

__all__ = [
    "SweepSpec",
    "load_sweep",
    "sweep_tasks",
    "task_key",
    "run_task",
    "run_sweep",
    "SweepResult",
    "check_scheduler_address",
]


def load_sweep(path: str | Path) -> tuple[SweepSpec, Path]:
    """Load a sweep file; returns the spec and the folder its paths are relative to.

    Parameters
    ----------
    path : str or Path
        Sweep TOML file (docs/configuration.md).
    """
    p = Path(path)
    spec = validate(SweepFile, load_toml(p), str(p)).sweep
    if not spec.configs and not spec.tasks:
        raise CempackError(f"{p}: sweep needs configs or tasks")
    for i, c in enumerate(spec.configs):
        if not (p.parent / c).is_file():
            raise CempackError(f"{p}: sweep.configs[{i}]: no config file {c!r}")
    return spec, p.parent


def sweep_tasks(spec: SweepSpec, base: Path) -> list[dict[str, Any]]:
    """The tasks of a sweep (config paths made absolute), each with a stable id.

    Parameters
    ----------
    spec : cempack.config.SweepSpec
        The sweep.
    base : Path
        Folder the sweep's paths are relative to.
    """
    tasks = []
    for cfg, pd, dm, box, seed in itertools.product(
        spec.configs,
        spec.packing_density or [None],
        spec.d_min or [None],
        spec.box_edge or [None],
        spec.seeds,
    ):
        tasks.append(SweepTask(config=cfg, packing_density=pd, d_min=dm, box_edge=box, seed=seed))
    tasks += spec.tasks
    out = []
    for t in tasks:
        d = t.model_dump()
        d["config"] = str((base / t.config).resolve())
        d["k"] = spec.k
        d["write_particles"] = spec.write_particles
        d["threads"] = spec.threads_per_task
        try:
            d["task_id"] = task_key(d, *_resolve(d))
        except CempackError:  # it fails when run and is recorded with its error
            ident = json.dumps({"unloadable": d}, sort_keys=True)
            d["task_id"] = hashlib.sha256(ident.encode()).hexdigest()[:24]
        out.append(d)
    ids = [t["task_id"] for t in out]
    if len(set(ids)) != len(ids):
        raise CempackError("the sweep lists the same task twice")
    return out


def _resolve(task: dict[str, Any]) -> tuple[Any, Any]:
    """The :class:`~cempack.simulation.pack_label_measure.PackOptions` and the mix of a task, loaded
    from its config with the task's values applied."""
    from dataclasses import replace

    from ..io import load_run_config
    from ..simulation.pack_label_measure import PackOptions

    spec, mix, _ = load_run_config(task["config"])
    given = ("packing_density", "d_min", "box_edge")
    changes = {k: task[k] for k in given if task[k] is not None}
    if task["box_edge"] is not None and spec.pack.d_max is None:
        changes["d_max"] = task["box_edge"] / 2.0  # keep the paper's box : d_max ratio
    opts = replace(PackOptions.from_spec(spec.pack), **changes, seed=task["seed"], on_jam="stop")
    return opts, mix


def task_key(task: dict[str, Any], opts: Any, mix: Any) -> str:
    """Id of a task from what it computes: the resolved packing options, every material's
    density, role, beta and PSD data, the mix fractions, k and the cempack version (so that
    an edited config, material or PSD file, or another version, is not taken as done).

    Parameters
    ----------
    task : dict
        The task (for ``k``).
    opts : PackOptions
        The task's packing, resolved.
    mix : Mix
        The mix, loaded.

    Returns
    -------
    str
        24 hex digits of a SHA-256.
    """
    from .._version import __version__

    content = {
        "pack": opts.to_dict(),
        "fractions": list(mix.fractions),
        "classes_per_decade": mix.classes_per_decade,
        "materials": [
            {
                "name": m.name,
                "density": m.density,
                "role": m.role,
                "beta": m.beta,
                "sizes": m.psd.sizes.tolist(),
                "passing": m.psd.passing.tolist(),
            }
            for m in mix.materials
        ],
        "k": task["k"],
        "cempack": __version__,
    }
    text = json.dumps(content, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def run_task(task: dict[str, Any], particles_dir: str | None = None) -> dict[str, Any]:
    """Run one sweep task (on a worker): pack, label, PC spacing. Never raises.

    Returns a flat row for ``results.parquet`` with ``status`` ``'ok'`` or ``'error'``.

    Parameters
    ----------
    task : dict
        One task of :func:`sweep_tasks`.
    particles_dir : str, optional
        Folder for the particle files (write_particles).
    """
    from ..io import write_particles
    from ..simulation.pack_label_measure import MeasureOptions, simulate

    row: dict[str, Any] = {
        "task_id": task["task_id"],
        "config": task["config"],
        "seed": task["seed"],
        "k": task["k"],
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "status": "error",
        "error": None,
    }
    t0 = time.perf_counter()
    try:
        opts, mix = _resolve(task)
        if task_key(task, opts, mix) != task["task_id"]:
            raise CempackError(
                "its config, materials or PSD files changed after the sweep started; run the "
                "sweep again"
            )
        threads = min(int(task["threads"]), numba_threads_available())
        measure = MeasureOptions(k=task["k"], workers=int(task["threads"]), jammed="skip")
        packed = simulate(mix, opts, measure, threads=threads)
        pk = packed.packing
        row.update(
            {
                "mix": mix.name,
                "pc_fraction": mix.pc_fraction,
                "packing_density": opts.packing_density,
                "d_min_um": opts.d_min,
                "box_edge_um": pk.box_edge,
                "n_requested": packed.population.n,
                "n_placed": pk.n,
                "n_pc": int(packed.is_pc.sum()),
                "requested_solid_fraction": packed.population.target_fraction,
                "realised_solid_fraction": pk.packing_fraction,
                "jammed": pk.jammed,
                "attempts_per_particle": pk.stats.get("attempts_per_sphere"),
                "threads": pk.stats["threads"],
                "seconds_packing": packed.timings["total"],
            }
        )
        if pk.jammed:
            row["error"] = f"jammed: {pk.jam['message']}"
            return row
        sp = packed.spacing
        row.update(sp.row("spacing_"))
        row["seconds_spacing"] = packed.timings["spacing"]
        if task["write_particles"] and particles_dir is not None:
            path = Path(particles_dir) / f"{task['task_id']}.parquet"
            write_particles(
                path,
                pk.positions,
                pk.radii,
                packed.material,
                packed.population.materials,
                packed.is_pc,
            )
            row["particles_file"] = str(path)
        row["status"] = "ok"
    except Exception as exc:  # a failing task is recorded, the sweep goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc(limit=5)
    finally:
        row["seconds_total"] = time.perf_counter() - t0
    return row


def numba_threads_available() -> int:
    """The most numba threads this process can use (``NUMBA_NUM_THREADS``)."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did.

    Attributes
    ----------
    n_tasks, n_skipped, n_run, n_ok, n_failed : int
        Tasks in all, already done before, run now, ok, failed.
    failed, missing : list of str
        Ids of the failed tasks and of those with no result (run again to resume).
    interrupted : bool
        Stopped by Ctrl-C or SIGTERM.
    results : str
        Path of results.parquet.
    """

    n_tasks: int
    n_skipped: int
    n_run: int
    n_ok: int
    n_failed: int
    failed: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    interrupted: bool = False
    results: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return asdict(self)


def _collect(out: Path, tasks: list[dict]) -> list[dict]:
    """The saved rows of the tasks; a file that cannot be read or is not a row of its task
    (truncated, empty, edited) counts as not done."""
    rows = []
    for t in tasks:
        f = out / "tasks" / f"{t['task_id']}.json"
        try:
            row = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if isinstance(row, dict) and row.get("task_id") == t["task_id"]:
            rows.append(row)
    return rows


def _write_results(out: Path, rows: list[dict]) -> Path:
    """results.parquet and results.csv, written to temporary names and renamed into place."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .._files import atomic_path

    cols = sorted({k for r in rows for k in r if k != "traceback"})
    table = pa.table({c: [r.get(c) for r in rows] for c in cols}) if rows else pa.table({})
    path = out / "results.parquet"
    tmp = atomic_path(path)
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    import pyarrow.csv as pcsv

    csv_path = out / "results.csv"  # the same table for spreadsheets
    tmp = atomic_path(csv_path)
    pcsv.write_csv(table, tmp)
    os.replace(tmp, csv_path)
    return path


def run_sweep(
    spec: SweepSpec,
    base: Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    n_workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_result: Callable[[dict], None] | None = None,
) -> SweepResult:
    """Run (or resume) a sweep; returns counts and the path of ``results.parquet``.

    Parameters
    ----------
    spec : cempack.config.SweepSpec
        The sweep (:func:`load_sweep`).
    base : Path
        Folder the sweep's paths are relative to.
    out : str or Path
        Output folder; running again resumes.
    scheduler : str, optional
        ``tcp://host:port`` of a running Dask scheduler, ``"serial"`` to run in this
        process, or None for a LocalCluster (also read from ``DASK_SCHEDULER_ADDRESS``).
    n_workers : int, optional
        Worker processes of the LocalCluster (default: all cores).
    progress : callable, optional
        ``progress(done, total)`` as tasks finish.
    on_result : callable, optional
        Called with each row as it is saved (tests use it to kill a worker mid-sweep).
    """
    if n_workers is not None and (isinstance(n_workers, bool) or int(n_workers) < 1):
        raise CempackError(f"n_workers must be at least 1, got {n_workers!r}")
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address and address != "serial":
        check_scheduler_address(address)
    out = Path(out)
    (out / "tasks").mkdir(parents=True, exist_ok=True)
    particles_dir = str((out / "particles").resolve())
    if spec.write_particles:
        Path(particles_dir).mkdir(exist_ok=True)
    tasks = sweep_tasks(spec, base)
    write_json(out / "sweep.json", {"spec": spec.model_dump(), "tasks": tasks})
    done_ok = {r["task_id"] for r in _collect(out, tasks) if r.get("status") == "ok"}
    todo = [t for t in tasks if t["task_id"] not in done_ok]
    skipped = len(tasks) - len(todo)
    finished = 0

    def save(row: dict) -> None:
        nonlocal finished
        write_json(out / "tasks" / f"{row['task_id']}.json", row)
        finished += 1
        if progress is not None:
            progress(skipped + finished, len(tasks))
        if on_result is not None:
            on_result(row)

    if progress is not None:
        progress(skipped, len(tasks))
    interrupted = False
    try:
        if not todo:
            pass
        elif address == "serial":
            for t in todo:
                save(run_task(t, particles_dir))
        else:
            from distributed import as_completed

            client, cluster = dask_client(address, n_workers)
            try:
                futures = [
                    client.submit(
                        run_task, t, particles_dir, key=f"cempack-{t['task_id']}", pure=False
                    )
                    for t in todo
                ]
                for fut in as_completed(futures):
                    try:
                        row = fut.result()
                    except Exception as exc:  # the task was lost (e.g. its worker kept dying)
                        tid = fut.key.removeprefix("cempack-")
                        row = {
                            "task_id": tid,
                            "status": "error",
                            "error": f"{type(exc).__name__}: {exc}",
                        }
                    save(row)
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    except KeyboardInterrupt:
        interrupted = True
    rows = _collect(out, tasks)
    path = _write_results(out, rows)
    have = {r["task_id"] for r in rows}
    missing = [t["task_id"] for t in tasks if t["task_id"] not in have]
    failed = [r["task_id"] for r in rows if r.get("status") != "ok"]
    return SweepResult(
        n_tasks=len(tasks),
        n_skipped=skipped,
        n_run=finished,
        n_ok=sum(r.get("status") == "ok" for r in rows),
        n_failed=len(failed),
        failed=failed,
        missing=missing,
        interrupted=interrupted,
        results=str(path),
    )
