"""The packing folder: ``particles.parquet`` (and optionally ``.csv``, ``.vtu``) with
``summary.json``, one unit tied together by a content hash, and the check a reader makes.

:func:`write_packing_folder` writes a :class:`~cempack.simulation.pack_label_measure.Simulation`;
:func:`read_packing_folder` reads one back and refuses it unless the particles are those its
summary describes (:func:`packing_content_id` recomputed from what was read, the same number,
box, boundary and seed, finite coordinates inside the box, positive radii);
:func:`spacing_of_files` measures such a folder (``cempack spacing``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._defaults import K_NEIGHBOURS
from .._files import OutputFolder, check_manifest, file_sha256
from ..errors import CempackError
from ..io import write_json, write_particles, write_particles_csv, write_vtu
from .pack_label_measure import MeasureOptions, Simulation, pc_spacing
from .packing.core import check_inclusions

__all__ = [
    "PACK_FILES",
    "CONTENT_COLUMNS",
    "packing_content_id",
    "write_packing_folder",
    "read_packing_folder",
    "PackingFolder",
    "measure_files",
    "spacing_section",
    "structure_section",
    "wall_profiles_section",
    "spacing_of_files",
]


PACK_FILES = ("particles.parquet", "particles.csv", "particles.vtu")


#: The particle columns the content hash covers: every one a later stage reads.
CONTENT_COLUMNS = ["x", "y", "z", "r", "is_pc", "material"]


def packing_content_id(
    positions: NDArray,
    radii: NDArray,
    is_pc: NDArray,
    material: NDArray,
    material_names: list[str],
) -> str:
    """SHA-256 of a packing's particles: x, y, z, r as float64, is_pc as bytes, the material
    index of each particle as int32 and the material names (:data:`CONTENT_COLUMNS`).

    The id ties ``summary.json`` to the particle file it describes:
    :func:`read_packing_folder` recomputes it from the particles it reads, so a changed
    coordinate, label or material is found.

    Parameters
    ----------
    positions : ndarray (N, 3)
        Centres (um).
    radii : ndarray (N,)
        Radii (um).
    is_pc : ndarray (N,)
        Portland cement labels.
    material : ndarray (N,)
        Material index of each particle.
    material_names : list of str
        The names the indices refer to.

    Returns
    -------
    str
    """
    import hashlib

    h = hashlib.sha256()
    pos = np.asarray(positions, dtype=np.float64)
    for a in (pos[:, 0], pos[:, 1], pos[:, 2], np.asarray(radii, dtype=np.float64)):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(np.ascontiguousarray(np.asarray(is_pc, dtype=bool)).tobytes())
    h.update(np.ascontiguousarray(np.asarray(material, dtype=np.int32)).tobytes())
    h.update("\0".join(material_names).encode("utf-8"))
    return h.hexdigest()


def write_packing_folder(
    run: Simulation,
    out_dir: str | Path,
    *,
    vtu: bool = False,
    csv: bool = False,
    config: dict | None = None,
    summary: dict | None = None,
    also: Callable[[Path], dict[str, Path]] | None = None,
) -> dict[str, Path]:
    """Write ``particles.parquet``, optionally ``particles.vtu`` and ``particles.csv``, and
    ``summary.json``, as one unit.

    Everything is written into a staging folder beside ``out_dir``, with a manifest of every
    file and its SHA-256, and swapped in whole (:class:`cempack._files.OutputFolder`): a run
    killed or failing half-way leaves the earlier result in ``out_dir`` as it was, never a
    mix of the two. The summary records the packing's content id
    (:func:`packing_content_id`), also stored in the Parquet metadata, and the files written.

    Parameters
    ----------
    run : Simulation
        The packed mix (:func:`cempack.simulation.simulate`); its spacing, if measured, goes
        into the summary.
    out_dir : str or Path
        Output folder (created).
    vtu : bool
        Also particles.vtu.
    csv : bool
        Also particles.csv.
    config : dict, optional
        The resolved config recorded in summary.json.
    summary : dict, optional
        The summary to write (default ``run.summary(config)``); it gains the content id and
        the list of files (in place).
    also : callable, optional
        ``also(folder) -> {name: path}`` writes more files of the same unit (figures) into
        the staging folder.

    Returns
    -------
    dict of str to Path
        What was written: ``particles``, ``csv``, ``vtu``, ``summary`` and what ``also``
        wrote, as their paths in ``out_dir``.
    """
    final = Path(out_dir)
    with OutputFolder(final) as out:
        paths = _write_files(run, out, vtu, csv, config, summary)
        if also is not None:
            paths.update(also(out))
    return {k: final / p.relative_to(out) for k, p in paths.items()}


def _write_files(run, out, vtu, csv, config, summary) -> dict[str, Path]:
    """The files of a packing folder, written into ``out`` (the staging folder)."""
    pk = run.packing
    if summary is None:
        summary = run.summary(config)
    names = list(run.population.materials)
    summary["content_sha256"] = packing_content_id(
        pk.positions, pk.radii, run.is_pc, run.material, names
    )
    summary["content_columns"] = CONTENT_COLUMNS
    meta_keys = ("box_edge_um", "boundary", "seed", "d_min_um", "n_placed", "content_sha256")
    paths = {
        "particles": write_particles(
            out / "particles.parquet",
            pk.positions,
            pk.radii,
            run.material,
            run.population.materials,
            run.is_pc,
            metadata={k: summary[k] for k in meta_keys},
        ),
    }
    if csv:
        names = np.asarray(run.population.materials)[run.material]
        paths["csv"] = write_particles_csv(
            out / "particles.csv", pk.positions, pk.radii, names, run.is_pc
        )
    if vtu:
        paths["vtu"] = write_vtu(
            out / "particles.vtu", pk.positions, pk.radii, run.material, run.is_pc
        )
    summary["files"] = sorted(p.name for p in paths.values())
    paths["summary"] = write_json(out / "summary.json", summary)
    return paths


@dataclass(frozen=True, eq=False)
class PackingFolder:
    """A packing folder read back and checked (:func:`read_packing_folder`).

    Attributes
    ----------
    path : Path
        The folder.
    summary : dict
        Its ``summary.json``.
    positions, radii, is_pc : ndarray
        The particles.
    inclusions : ndarray (M, 4) or None
        The aggregate grains the paste was packed around, rows (x, y, z, r) in um.
    """

    path: Path
    summary: dict[str, Any]
    positions: NDArray[np.float64]
    radii: NDArray[np.float64]
    is_pc: NDArray[np.bool_]
    inclusions: NDArray[np.float64] | None = None


def read_packing_folder(folder: str | Path, *, allow_jammed: bool = False) -> PackingFolder:
    """Read a folder written by :func:`write_packing_folder` and check it is one unit.

    The particles must be those the summary describes: the same content id (recomputed from
    the particles read), number, box, boundary and seed; coordinates finite and inside the
    box, radii positive. A jammed (incomplete) packing is refused unless ``allow_jammed``.

    Parameters
    ----------
    folder : str or Path
        Folder written by ``cempack pack``.
    allow_jammed : bool
        Accept a jammed packing.

    Returns
    -------
    PackingFolder
    """
    import json

    from ..io import read_particles
    from ..limits import read_input_text

    d = Path(folder)
    summary_path = d / "summary.json"
    if not summary_path.is_file():
        raise CempackError(
            f"{d}: no summary.json (not a folder written by cempack pack, or the packing "
            "was interrupted before it finished)"
        )
    try:
        summary = json.loads(read_input_text(summary_path, "summary.json"))
    except json.JSONDecodeError as exc:
        raise CempackError(
            f"{summary_path}: not valid JSON ({exc.msg}, line {exc.lineno})"
        ) from None
    except RecursionError:
        raise CempackError(f"{summary_path}: nested too deeply to be a cempack summary") from None
    if not isinstance(summary, dict):
        raise CempackError(f"{summary_path}: not a cempack summary (a JSON object expected)")
    if not check_manifest(d):
        raise CempackError(
            f"{d}: no manifest.json (written by an older cempack, or the folder was changed); "
            "pack it again"
        )
    need = ("box_edge_um", "boundary", "n_placed", "seed", "jammed", "content_sha256")
    missing = [key for key in need if key not in summary]
    if "content_sha256" in missing or summary.get("content_columns") != CONTENT_COLUMNS:
        raise CempackError(
            f"{summary_path}: written by an older cempack, without a content hash of every "
            "particle column that ties it to its particles; pack it again"
        )
    if missing:
        raise CempackError(f"{summary_path}: lacks {', '.join(missing)} (not a complete summary)")
    parts = read_particles(d / "particles.parquet", material=False, codes=True)
    meta = parts["metadata"]
    pos, rad, is_pc = parts["positions"], parts["radii"], parts["is_pc"]
    L, boundary = summary["box_edge_um"], summary["boundary"]
    if not isinstance(L, (int, float)) or isinstance(L, bool) or not (math.isfinite(L) and L > 0):
        raise CempackError(f"{summary_path}: box_edge_um {L!r} is not a positive size")
    if boundary not in ("walls", "periodic"):
        raise CempackError(f"{summary_path}: boundary {boundary!r} is not 'walls' or 'periodic'")
    for key in ("box_edge_um", "boundary", "seed", "n_placed", "content_sha256"):
        if key in meta and meta[key] != summary[key]:
            raise CempackError(
                f"{d}: the particle file is not the packing summary.json describes ({key} "
                f"{meta[key]!r} in the particles, {summary[key]!r} in the summary)"
            )
    if len(rad) != summary["n_placed"]:
        raise CempackError(
            f"{d}: particles.parquet holds {len(rad):,} particles, summary.json says "
            f"{summary['n_placed']!r}"
        )
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(rad))):
        raise CempackError(f"{d}: particles.parquet holds coordinates or radii that are not finite")
    if np.any(rad <= 0):
        raise CempackError(f"{d}: particles.parquet holds radii <= 0 (smallest {rad.min():g})")
    if np.any(pos < 0) or np.any(pos > L):
        raise CempackError(f"{d}: particles.parquet holds centres outside the {L:g} um box")
    got = packing_content_id(pos, rad, is_pc, parts["material_codes"], parts["material_names"])
    if got != summary["content_sha256"]:
        raise CempackError(
            f"{d}: particles.parquet does not match summary.json (content hash differs: the "
            "files are from different packings, or one was changed)"
        )
    if summary["jammed"] and not allow_jammed:
        raise CempackError(
            f"{d}: the packing is jammed ({_count(summary['n_placed'])} of "
            f"{_count(summary.get('n_requested'))} particles placed); its spacing is not that "
            "of the mix (pass --allow-jammed to measure it anyway)"
        )
    try:
        inc = check_inclusions(summary.get("inclusions_um"), L, boundary == "periodic", 0.0)
    except (CempackError, TypeError, ValueError) as exc:
        raise CempackError(f"{summary_path}: inclusions_um: {exc}") from None
    return PackingFolder(d, summary, pos, rad, is_pc, inc)


def _count(n: Any) -> str:
    """A particle count of a summary for a message (``?`` where it is missing or odd)."""
    return f"{n:,}" if isinstance(n, int) and not isinstance(n, bool) else "?"


def measure_files(
    folder: str | Path,
    *,
    allow_jammed: bool = False,
    **sections: Callable[[PackingFolder], dict[str, Any]],
) -> dict[str, dict[str, Any]]:
    """Sections of a packing folder's ``summary.json`` computed from its particles: the
    folder is read and checked once (:func:`read_packing_folder`), each section computed,
    flagged ``from_jammed_packing`` where the packing jammed, and the summary rewritten once.

    Parameters
    ----------
    folder : str or Path
        Folder written by cempack pack.
    allow_jammed : bool
        Measure a jammed packing too (its sections are those of the particles that fit).
    **sections : callable
        Summary key -> a function of the :class:`PackingFolder` giving the section
        (:func:`spacing_section`, :func:`structure_section`, :func:`wall_profiles_section`).

    Returns
    -------
    dict
        The sections as written into the summary.
    """
    f = read_packing_folder(folder, allow_jammed=allow_jammed)
    s = f.summary
    for key, compute in sections.items():
        s[key] = compute(f)
        if s["jammed"]:
            s[key]["from_jammed_packing"] = True
    _rewrite_summary(f.path, s)
    return {key: s[key] for key in sections}


def spacing_section(k: int = K_NEIGHBOURS, surface: bool = False) -> Callable:
    """The ``spacing`` section of :func:`measure_files`: the k-NN PC spacing with its coarse
    histogram.

    Parameters
    ----------
    k : int
        PC neighbours per PC particle.
    surface : bool
        Surface gaps instead of centre distances.
    """

    def compute(f: PackingFolder) -> dict[str, Any]:
        s = f.summary
        measure = MeasureOptions(k=k, surface=surface)
        sp = pc_spacing(f.positions, f.radii, f.is_pc, s["box_edge_um"], s["boundary"], measure)
        return {**sp.to_dict(), "histogram": sp.coarse_histogram()}

    return compute


def structure_section(shuffles: int = 5, n_points: int = 20_000, seed: int = 0) -> Callable:
    """The ``structure`` section of :func:`measure_files`
    (:func:`cempack.simulation.spacing.structure.structure_measures`: surface gaps, contact
    distances, PC clusters, each with its Poisson reference and label shuffle).

    Parameters
    ----------
    shuffles : int
        Label shuffles.
    n_points : int
        Random points for the contact measures.
    seed : int
        Seed of the points and shuffles.
    """

    def compute(f: PackingFolder) -> dict[str, Any]:
        from .spacing.structure import structure_measures

        s = f.summary
        return structure_measures(
            f.positions,
            f.radii,
            f.is_pc,
            s["box_edge_um"],
            periodic=s["boundary"] == "periodic",
            n_points=n_points,
            shuffles=shuffles,
            seed=seed,
        ).to_dict()

    return compute


def wall_profiles_section(bin_um: float = 2.0, seed: int = 0) -> Callable:
    """The ``wall_profiles`` section of :func:`measure_files`: the profiles against the
    distance from the walls (:func:`cempack.simulation.spacing.profiles.wall_profiles`).

    Parameters
    ----------
    bin_um : float
        Slab thickness (um).
    seed : int
        Seed of the random points.
    """

    def compute(f: PackingFolder) -> dict[str, Any]:
        from .spacing.profiles import wall_profiles

        s = f.summary
        if s["boundary"] != "walls":
            raise CempackError(f"{f.path}: a periodic packing has no walls to profile against")
        return wall_profiles(
            f.positions, f.radii, f.is_pc, s["box_edge_um"], bin_um=bin_um, seed=seed
        ).to_dict()

    return compute


def spacing_of_files(
    folder: str | Path,
    k: int = K_NEIGHBOURS,
    surface: bool = False,
    *,
    allow_jammed: bool = False,
) -> dict[str, Any]:
    """PC spacing of a packing folder (:func:`read_packing_folder`); updates its
    ``summary.json`` (:func:`measure_files` with :func:`spacing_section`).

    Parameters
    ----------
    folder : str or Path
        Folder written by cempack pack.
    k : int
        PC neighbours per PC particle.
    surface : bool
        Surface gaps instead of centre distances.
    allow_jammed : bool
        Measure a jammed packing too (its spacing is that of the particles that fit).

    Returns
    -------
    dict
        The spacing as written into the summary.
    """
    return measure_files(folder, allow_jammed=allow_jammed, spacing=spacing_section(k, surface))[
        "spacing"
    ]


def _rewrite_summary(folder: Path, summary: dict[str, Any]) -> None:
    """A new ``summary.json`` in a packing folder (one :func:`read_packing_folder` accepted,
    so it has a manifest), its manifest entry updated with it: both written to temporary
    names first, then renamed into place one after the other."""
    import json

    from .._files import MANIFEST, atomic_path, manifest_draft
    from ..io import to_json

    tmp = atomic_path(folder / "summary.json")
    tmp_m = atomic_path(folder / MANIFEST)
    try:
        tmp.write_text(to_json(summary) + "\n", encoding="utf-8")
        # the list as read_packing_folder checked it (not hashed again)
        listed = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))["files"]
        files = {**listed, "summary.json": file_sha256(tmp)}
        manifest_draft(folder, files)
    except OSError as exc:  # a full disk: the old summary and manifest stay, nothing is left
        tmp.unlink(missing_ok=True)
        tmp_m.unlink(missing_ok=True)
        raise CempackError(
            f"{folder / 'summary.json'} could not be written: {exc.strerror or exc}"
        ) from None
    os.replace(tmp, folder / "summary.json")
    os.replace(tmp_m, folder / MANIFEST)
