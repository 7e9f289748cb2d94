"""Background jobs of the web app: a packing, the paper's study or a sweep, each in a process
of its own (:mod:`cempack.interfaces.app.worker`), its state in files of its run folder.

``runs/ID/`` holds

* ``job.json``: what to compute (kind and parameters) and the worker's pid, written once by
  :func:`start`;
* ``state.json``: ``running``, ``done``, ``failed`` or ``cancelled``, a message and the
  result, written by the worker only;
* ``progress.json``: how far it is (written by the worker every few tenths of a second);
* ``cancel``: present once the user asked to cancel;
* the outputs (``packing/`` with summary.json and particles.parquet, ``study/``, ...).

The ID is a hash of what the job computes (its kind, parameters and the content of the mix
and material files it reads), so asking twice for the same packing re-attaches to the
running job or shows the finished one instead of computing it again, and any page, tab or
server that reads the folder sees the same job.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from ...errors import CempackError
from .project import Project

__all__ = [
    "KINDS",
    "job_id",
    "job_folder",
    "job_file",
    "start",
    "status",
    "cancel",
    "list_jobs",
    "pack_options",
]

#: What a job can be.
KINDS = ("pack", "study", "sweep", "eco")
#: Seconds a cancelled worker has to stop on SIGTERM before it is killed.
CANCEL_GRACE_S = 5.0
#: Memory of a worker process before its computation (Python, numpy, numba, the kernels).
WORKER_BASE_BYTES = 300e6
#: Rough allowances for the jobs whose memory is not estimated particle by particle: the
#: paper's study packs one paste at a time; a sweep runs one packing per Dask worker.
STUDY_BYTES = 1.0e9
SWEEP_TASK_BYTES = 0.5e9
#: Memory an eco-design search is allowed for: a few thousand batch sheets of one concrete.
ECO_BYTES = 0.2e9


def pack_options(params: dict[str, Any]) -> Any:
    """The :class:`~cempack.simulation.PackOptions` of a packing job's parameters (the
    Packing page's form), the same for its estimate and its worker: a jammed packing is
    kept and flagged rather than refused.

    Parameters
    ----------
    params : dict
        ``packing_density``, ``box_edge``, ``d_min``, and optionally ``boundary``,
        ``algorithm``, ``seed`` and ``aggregate_um`` (one aggregate grain of that diameter
        at the box centre; 0 or none: no aggregate).

    Returns
    -------
    PackOptions
    """
    from ...simulation import PackOptions

    d = float(params.get("aggregate_um") or 0.0)
    return PackOptions(
        packing_density=float(params["packing_density"]),
        box_edge=float(params["box_edge"]),
        d_min=float(params["d_min"]),
        boundary=params.get("boundary", "walls"),
        algorithm=params.get("algorithm", "rsa"),
        seed=int(params.get("seed", 0)),
        on_jam="stop",
        inclusions=({"diameter": d, "centre": None},) if d > 0 else (),
    )


def measure_options(params: dict[str, Any]) -> Any:
    """The :class:`~cempack.simulation.MeasureOptions` of a packing job's parameters (``k``
    neighbours), for its check before it is queued and for its worker: a jammed packing is
    measured too.

    Parameters
    ----------
    params : dict
        Optionally ``k``.

    Returns
    -------
    MeasureOptions
    """
    from ...simulation import MeasureOptions
    from ...simulation.spacing import K_NEIGHBOURS

    return MeasureOptions(k=params.get("k", K_NEIGHBOURS), jammed="measure")


def job_folder(project: Project, jid: str) -> Path:
    """The run folder of job ``jid``: ``runs/ID`` of the project, and nothing else. An ID
    that is not one :func:`job_id` makes (``pack-`` and 16 hex digits, ...) is refused, so a
    page's ``?job=`` cannot name a folder elsewhere (``study-x/../../..``).

    Parameters
    ----------
    project : Project
        The project.
    jid : str
        The job's ID.

    Returns
    -------
    Path
    """
    import re

    if not isinstance(jid, str) or not re.fullmatch(rf"({'|'.join(KINDS)})-[0-9a-f]{{16}}", jid):
        raise CempackError(f"{str(jid)[:80]!r} is not the ID of a job")
    return project.inside(project.folder("runs") / jid)


def job_file(folder: Path, name: str) -> Path:
    """A file a job's result names (``study/report.md``), inside the job's folder only.

    Parameters
    ----------
    folder : Path
        The job's run folder.
    name : str
        The relative path the result gives.

    Returns
    -------
    Path
    """
    base = Path(folder).resolve()
    p = (base / str(name)).resolve()
    if base not in p.parents:
        raise CempackError(f"the job's result names {str(name)[:80]!r}, outside its folder")
    return p


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _inputs(project: Project, params: dict[str, Any]) -> list[bytes]:
    """The content of the mix (or concrete and model) file of a job and of every material
    file it names."""
    import tomllib

    from ...limits import read_input_bytes

    if "concrete" in params:
        path = project.inside(params["concrete"])
        blobs = [read_input_bytes(path, "concrete file")]
        blobs.append(read_input_bytes(project.inside(params["model"]), "strength model file"))
        try:
            doc = tomllib.loads(blobs[0].decode("utf-8", "replace")).get("concrete", {})
        except tomllib.TOMLDecodeError as exc:
            raise CempackError(f"{path.name}: not a TOML file ({exc})") from None
        for c in [*doc.get("powders", []), *doc.get("aggregates", [])]:
            if isinstance(c, dict) and isinstance(c.get("material"), str):
                m = (path.parent / c["material"]).resolve()
                if m.is_file():
                    blobs.append(read_input_bytes(m, "material file"))
        return blobs
    if "mix" not in params:
        return []

    mix_path = project.inside(params["mix"])
    blobs = [read_input_bytes(mix_path, "mix file")]
    try:
        doc = tomllib.loads(blobs[0].decode("utf-8", "replace"))
    except tomllib.TOMLDecodeError as exc:
        raise CempackError(f"{mix_path.name}: not a TOML file ({exc})") from None
    for c in doc.get("mix", {}).get("components", []):
        if isinstance(c, dict) and isinstance(c.get("material"), str):
            p = (mix_path.parent / c["material"]).resolve()
            if p.is_file():
                blobs.append(read_input_bytes(p, "material file"))
    return blobs


def job_id(project: Project, kind: str, params: dict[str, Any]) -> str:
    """``KIND-HASH``: SHA-256 of the kind, the parameters and the input files' content.

    Parameters
    ----------
    project : Project
        The project (mix paths are relative to it).
    kind : str
        One of :data:`KINDS`.
    params : dict
        The job's parameters (JSON-serialisable).

    Returns
    -------
    str
    """
    from ..._version import __version__

    if kind not in KINDS:
        raise CempackError(f"no job kind {kind!r} (one of {', '.join(KINDS)})")
    h = hashlib.sha256()
    h.update(
        json.dumps(
            {"kind": kind, "params": params, "version": __version__}, sort_keys=True
        ).encode()
    )
    for blob in _inputs(project, params):
        h.update(hashlib.sha256(blob).digest())
    return f"{kind}-{h.hexdigest()[:16]}"


def process_start(pid: int) -> str | None:
    """When process ``pid`` started, as the system says (Linux: the start time in clock ticks
    since boot, field 22 of ``/proc/PID/stat``), or None where that cannot be read (another
    system, or no such process). With the pid it names one process: a pid reused by another
    program has another start time.

    Parameters
    ----------
    pid : int
        A process ID.

    Returns
    -------
    str or None
    """
    try:
        stat = Path(f"/proc/{int(pid)}/stat").read_text()
    except (OSError, ValueError):
        return None
    # the command name (field 2) may hold spaces and parentheses: split after the last ')'
    fields = stat[stat.rfind(")") + 2 :].split()
    return fields[19] if len(fields) > 19 else None


def _alive(job: dict[str, Any]) -> bool:
    """Whether the worker a job names is still running: its pid alive and, where the
    system says it, started at the time recorded when the job started (a pid reused by an
    unrelated process is not the worker)."""
    pid = job.get("pid")
    if pid is None:  # written a moment before the pid
        return True
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return job.get("pid_start") is None
    try:  # a zombie child of this server has exited
        done, _ = os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        done = 0
    if done != 0:
        return False
    recorded = job.get("pid_start")
    return recorded is None or process_start(pid) == recorded


def status(folder: str | Path, *, queue: bool = True) -> dict[str, Any]:
    """The state of a job as its files say: ``id``, ``kind``, ``params``, ``status``
    (``running``, ``done``, ``failed``, ``cancelled``), ``message``, ``result`` and
    ``progress``.

    A job whose worker is gone without a final state is ``failed`` (or ``cancelled`` if
    the user asked), so that a killed worker never shows as running forever.

    Parameters
    ----------
    folder : str or Path
        The job's run folder.
    queue : bool
        A queued job moves the queue on (:func:`dispatch`) before it is read again.

    Returns
    -------
    dict
    """
    d = Path(folder)
    job = _read_json(d / "job.json")
    if job is None:
        raise CempackError(f"{d.name}: not a job folder")
    state = _read_json(d / "state.json") or {"status": "running", "message": "starting"}
    if queue and state.get("status") == "queued" and job.get("project"):
        dispatch(Project(job["project"]))
        job = _read_json(d / "job.json") or job
        state = _read_json(d / "state.json") or state
    out = {**job, **state, "progress": _read_json(d / "progress.json") or {}}
    if out["status"] == "running" and not _alive(job):
        if (d / "cancel").exists():
            out.update(status="cancelled", message="cancelled")
        else:
            log = (
                (d / "worker.log").read_text(encoding="utf-8", errors="replace")[-600:]
                if (d / "worker.log").is_file()
                else ""
            )
            out.update(status="failed", message=f"the worker stopped without a result. {log}")
    return out


def job_bytes(project: Project, kind: str, params: dict[str, Any]) -> float:
    """What a job is expected to hold in memory: a packing's estimate from the particles it
    will place (:func:`cempack.simulation.estimate`), a rough allowance for the study and per
    sweep worker, plus :data:`WORKER_BASE_BYTES`.

    Parameters
    ----------
    project : Project
        The project.
    kind : str
        One of :data:`KINDS`.
    params : dict
        The job's parameters.

    Returns
    -------
    float
        Bytes.
    """
    if kind == "pack":
        from ...io import load_mix
        from ...simulation import estimate

        mix, _ = load_mix(project.inside(project.root / params["mix"]))
        measure_options(params)  # a bad k is refused here, not by the worker after packing
        need = estimate(mix, pack_options(params), max_memory_gb=1e9)["bytes"]
    elif kind == "study":
        need = STUDY_BYTES
    elif kind == "eco":
        need = ECO_BYTES
    else:
        need = SWEEP_TASK_BYTES * int(params.get("workers", 2))
    return float(need) + WORKER_BASE_BYTES


def max_running() -> int:
    """How many jobs run at once at most: one per CPU this process may use."""
    from ...limits import available_cpus

    return available_cpus()


def start(project: Project, kind: str, params: dict[str, Any]) -> str:
    """Queue a job (or re-attach to it): returns its ID. It starts at once when the jobs
    running leave room for it in the memory budget (:func:`dispatch`), else when they end.

    A job with the same ID that is queued, running or done is left as it is; one that failed
    or was cancelled is queued again. A job that alone needs more than the budget is refused.

    Parameters
    ----------
    project : Project
        The project (the job's folder is ``runs/ID``).
    kind : str
        One of :data:`KINDS`.
    params : dict
        Its parameters (:mod:`cempack.interfaces.app.worker` reads them).

    Returns
    -------
    str
    """
    from ...io import write_json
    from ...limits import memory_budget

    jid = job_id(project, kind, params)
    d = job_folder(project, jid)
    if (d / "job.json").is_file() and status(d)["status"] in ("queued", "running", "done"):
        return jid
    need = job_bytes(project, kind, params)
    budget = memory_budget()
    if need > budget:
        raise CempackError(
            f"this {kind} job needs about {need / 1e9:.2g} GB, more than the "
            f"{budget / 1e9:.2g} GB the server may use; make it smaller"
        )
    try:
        d.mkdir(parents=True, exist_ok=True)
        for name in ("state.json", "progress.json", "cancel"):
            (d / name).unlink(missing_ok=True)
    except OSError as exc:
        raise CempackError(f"the project folder cannot be written: {exc.strerror}") from None
    job = {
        "id": jid,
        "kind": kind,
        "params": params,
        "project": str(project.root),
        "pid": None,
        "bytes": need,
        "created": time.time(),
    }
    write_json(d / "job.json", job)
    write_json(d / "state.json", {"status": "queued", "message": "queued"})
    dispatch(project)
    return jid


def dispatch(project: Project) -> None:
    """Start the queued jobs, oldest first, while the memory budget
    (:func:`cempack.limits.memory_budget`) holds the running jobs' estimates and theirs and
    fewer than :func:`max_running` run; the others say what they wait for. One server (or
    page) at a time does this (a lock file in ``runs/``).
    """
    import fcntl

    from ...io import write_json
    from ...limits import memory_budget

    runs = project.folder("runs")
    with open(runs / ".queue.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            states = [(d, status(d, queue=False)) for d in runs.iterdir() if _is_job(d)]
            running = [s for _, s in states if s["status"] == "running"]
            used = sum(float(s.get("bytes", 0.0)) for s in running)
            budget = memory_budget()
            waiting = sorted(
                (s["created"], d, s)
                for d, s in states
                if s["status"] == "queued" and not (d / "cancel").exists()
            )
            for _, d, s in waiting:
                need = float(s.get("bytes", 0.0))
                if len(running) < max_running() and used + need <= budget:
                    _launch(project, d)
                    running.append(s)
                    used += need
                else:
                    why = (
                        f"queued: {used / 1e9:.2g} of {budget / 1e9:.2g} GB in use by "
                        f"{len(running)} job(s), this one needs {need / 1e9:.2g} GB"
                    )
                    write_json(d / "state.json", {"status": "queued", "message": why})
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _is_job(d: Path) -> bool:
    return d.is_dir() and (d / "job.json").is_file()


def _launch(project: Project, d: Path) -> None:
    """Start the worker of the queued job in ``d``."""
    from ...io import write_json

    job = _read_json(d / "job.json") or {}
    write_json(d / "state.json", {"status": "running", "message": "starting"})
    try:
        log = open(d / "worker.log", "wb")  # noqa: SIM115 - handed to the child
    except OSError as exc:
        raise CempackError(f"the project folder cannot be written: {exc.strerror}") from None
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "cempack.interfaces.app.worker", str(d)],
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            cwd=str(project.root),
        )
    finally:
        log.close()
    write_json(d / "job.json", {**job, "pid": proc.pid, "pid_start": process_start(proc.pid)})


def cancel(folder: str | Path) -> None:
    """Ask a running job to stop (SIGTERM to its process group), then kill it after
    :data:`CANCEL_GRACE_S` if it has not; a queued job is cancelled before it starts.

    Parameters
    ----------
    folder : str or Path
        The job's run folder.
    """
    d = Path(folder)
    job = _read_json(d / "job.json")
    if job is None:
        raise CempackError(f"{d.name}: not a job folder")
    (d / "cancel").touch()
    state = _read_json(d / "state.json") or {}
    if state.get("status") == "queued":  # never started: nothing to signal
        from ...io import write_json

        write_json(d / "state.json", {"status": "cancelled", "message": "cancelled"})
        return
    pid = job.get("pid")
    if not isinstance(pid, int) or pid <= 0 or not _alive(job):
        return  # no worker, or the pid now names another process: signal nothing
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(pid, sig)
        except (ProcessLookupError, PermissionError):
            return
        t0 = time.monotonic()
        while time.monotonic() - t0 < CANCEL_GRACE_S:
            if not _alive(job):
                return
            time.sleep(0.05)


def list_jobs(project: Project, kind: str | None = None) -> list[dict[str, Any]]:
    """Every job of the project (newest first), optionally of one kind.

    Parameters
    ----------
    project : Project
        The project.
    kind : str, optional
        Only jobs of this kind.

    Returns
    -------
    list of dict
        :func:`status` of each.
    """
    rows = []
    for d in project.folder("runs").iterdir():
        if (d / "job.json").is_file():
            try:
                s = status(d)
            except CempackError:
                continue
            if kind is None or s["kind"] == kind:
                rows.append(s)
    return sorted(rows, key=lambda s: -float(s.get("created", 0)))
