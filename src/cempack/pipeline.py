"""The pipeline: config -> population -> packing -> labels (-> spacing, statistics).

:func:`run_pack` is what ``cempack pack`` does; each step is a plain function of the library
(:func:`cempack.population.build_population`, :func:`cempack.packing.pack_spheres`,
:func:`cempack.population.assign_labels`), so notebooks can call them one by one.
"""

from __future__ import annotations

import math
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._version import __version__
from .errors import CempackError, JammingError
from .io import write_json, write_particles, write_particles_csv, write_vtu
from .limits import check_memory
from .materials import Mix
from .packing import Packing, pack_spheres
from .population import (
    D_MIN,
    DEFAULT_CLASSES_PER_DECADE,
    Population,
    assign_labels,
    build_population,
    estimate_counts,
)
from .spacing import K_NEIGHBOURS, SpacingResult, knn_cross_spacing, knn_spacing

__all__ = [
    "PackRun",
    "run_pack",
    "run_pack_config",
    "estimate_pack_bytes",
    "check_pack_memory",
    "write_pack_outputs",
    "versions",
    "Result",
    "run",
    "pc_spacing",
    "spacing_of_files",
]


def versions() -> dict[str, str]:
    """Versions of cempack and the libraries a result depends on."""
    import numba
    import scipy

    return {
        "cempack": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
    }


@dataclass(frozen=True, eq=False)
class PackRun:
    """A packed mix with its labels.

    Attributes
    ----------
    mix : Mix
        The mix packed.
    options : dict
        The keyword arguments of :func:`run_pack` it was made with (the seed resolved).
    population : Population
        What was asked for.
    packing : Packing
        What was placed (positions, radii, attempts).
    material : ndarray (N,)
        Material index of each placed particle (labels drawn per size class, as the paper).
    is_pc : ndarray (N,)
        True for Portland cement particles.
    timings : dict
        Seconds for population, placement and labels.
    """

    mix: Mix
    options: dict[str, Any]
    population: Population
    packing: Packing
    material: NDArray[np.int64]
    is_pc: NDArray[np.bool_]
    timings: dict[str, float] = field(default_factory=dict)

    def summary(self, config: dict[str, Any] | None = None) -> dict[str, Any]:
        """Requested vs realised N and packing fraction per material, and the run's record.

        Parameters
        ----------
        config : dict, optional
            The resolved config to record (default: the run's options).
        """
        pop, pk = self.population, self.packing
        vol = 4.0 / 3.0 * np.pi * pk.radii**3
        per = []
        for k, entry in enumerate(pop.summary()["materials"]):
            sel = self.material == k
            per.append(
                {
                    **entry,
                    "n_requested": entry.pop("n"),
                    "n_placed": int(sel.sum()),
                    "realised_placed_fraction": float(vol[sel].sum() / pk.box_edge**3),
                }
            )
        finite = pop.finite_size()
        warnings = [f"finite size: {finite['message']}"] if finite else []
        for name, cut in zip(pop.materials, pop.meta["removed_below_d_min"], strict=True):
            if cut > CUT_WARNING:
                how = (
                    "left out of the packing"
                    if pop.meta.get("truncation", "drop") == "drop"
                    else "renormalised away: the coarser particles stand in for it"
                )
                warnings.append(
                    f"d_min: {100 * cut:.0f} % of {name!r} by volume is finer than "
                    f"{pop.d_min:g} um and {how}; the packing describes the coarser part only"
                )
        return {
            "mix": self.mix.to_dict(),
            "warnings": warnings,
            "finite_size": finite,
            "packing_density": pop.packing_density,
            "box_edge_um": pk.box_edge,
            "boundary": pk.boundary,
            "resolution_um": pk.resolution,
            "d_min_um": pop.d_min,
            "d_max_um": pop.d_max,
            "diameters": pop.diameters,
            "seed": self.options["seed"],
            "threads": pk.stats.get("threads"),
            "n_requested": pop.n,
            "n_placed": pk.n,
            "requested_solid_fraction": pop.target_fraction,
            "population_solid_fraction": pop.realised_fraction,
            "realised_solid_fraction": pk.packing_fraction,
            "jammed": pk.jammed,
            "jam": pk.jam,
            "materials": per,
            "algorithm": pk.stats.get("algorithm", "rsa"),
            "attempts": pk.stats,
            "timings_s": self.timings,
            "versions": versions(),
            "config": config if config is not None else {"pack": self.options},
        }


#: Share of a material's volume below d_min above which the summary warns.
CUT_WARNING = 0.30
#: Peak bytes per particle of :func:`run_pack` besides the exclusion voxels: measured for
#: ``rsa`` (about 580 B for the paper paste M_C22_0.60, 384,096 particles), about three times
#: that allowed for the FIRE arrays and neighbour lists of ``dense`` and ``auto``.
BYTES_PER_PARTICLE = {"rsa": 600, "dense": 1800, "auto": 1800}


def estimate_pack_bytes(n: float, algorithm: str = "rsa") -> float:
    """Estimated peak memory (bytes) of :func:`run_pack` for ``n`` particles.

    Parameters
    ----------
    n : float
        Number of particles (:func:`cempack.population.estimate_counts`).
    algorithm : str
        Packing algorithm; unknown ones are costed as ``dense``.

    Returns
    -------
    float

    Examples
    --------
    >>> round(estimate_pack_bytes(2e6) / 1e9, 2)
    1.74
    """
    from .packing.core import MAX_GRID_AXIS
    from .packing.rsa import MAX_VOXEL_AXIS, VOXELS_PER_SPHERE

    axis = min(MAX_VOXEL_AXIS, max(MAX_GRID_AXIS, int(np.cbrt(VOXELS_PER_SPHERE * max(n, 1)))))
    return BYTES_PER_PARTICLE.get(algorithm, BYTES_PER_PARTICLE["dense"]) * n + 4.0 * axis**3


def check_pack_memory(
    mix: Mix,
    packing_density: float,
    *,
    box_edge: float | None = None,
    d_min: float = D_MIN,
    d_max: float | None = None,
    classes_per_decade: int = DEFAULT_CLASSES_PER_DECADE,
    truncation: str = "drop",
    algorithm: str = "rsa",
    max_memory_gb: float | None = None,
) -> tuple[NDArray[np.float64], float]:
    """Count the particles of a packing and estimate its memory before anything is
    allocated; refuse (:func:`cempack.limits.check_memory`) above the budget.

    Parameters
    ----------
    mix : Mix
        The dry blend.
    packing_density : float
        Solid volume fraction of the paste.
    box_edge, d_min, d_max, classes_per_decade, truncation, algorithm
        As for :func:`run_pack`.
    max_memory_gb : float, optional
        Memory budget (:func:`cempack.limits.memory_budget`).

    Returns
    -------
    counts : ndarray
        Expected particles per material (:func:`cempack.population.estimate_counts`).
    bytes : float
        Estimated peak memory (:func:`estimate_pack_bytes`).
    """
    counts = estimate_counts(
        mix,
        packing_density,
        box_edge=box_edge,
        d_min=d_min,
        d_max=d_max,
        classes_per_decade=classes_per_decade,
        truncation=truncation,
    )
    n = float(counts.sum())
    need = estimate_pack_bytes(n, algorithm)
    check_memory(
        need, f"packing mix {mix.name!r} (about {n:,.0f} particles, {algorithm})", max_memory_gb
    )
    return counts, need


#: Rough placement rates (particles per second on 2 cores) of the time estimate.
PARTICLES_PER_SECOND = {"rsa": 1e5, "dense": 3e4, "auto": 3e4}


def estimate_pack(
    mix: Mix,
    packing_density: float,
    *,
    algorithm: str = "rsa",
    max_memory_gb: float | None = None,
    **options: Any,
) -> dict[str, Any]:
    """What a packing will take, before it runs: particles per material, memory and a
    rough time (:func:`check_pack_memory`, which refuses above the memory budget).

    Parameters
    ----------
    mix : Mix
        The dry blend.
    packing_density : float
        Solid volume fraction of the paste.
    algorithm : str
        As for :func:`run_pack`.
    max_memory_gb : float, optional
        Memory budget.
    **options
        Other keyword arguments of :func:`run_pack`: those that set the count
        (``box_edge``, ``d_min``, ``d_max``, ``classes_per_decade``, ``truncation``) are
        used, the rest left out, so a run's whole option set can be passed.

    Returns
    -------
    dict
        ``n_particles``, ``per_material`` ({name: count}), ``bytes``, ``seconds`` (at
        :data:`PARTICLES_PER_SECOND`; longer near jamming) and ``rate``.
    """
    keys = ("box_edge", "d_min", "d_max", "classes_per_decade", "truncation")
    n, need = check_pack_memory(
        mix,
        packing_density,
        algorithm=algorithm,
        max_memory_gb=max_memory_gb,
        **{k: options[k] for k in keys if k in options},
    )
    rate = PARTICLES_PER_SECOND.get(algorithm, 3e4)
    total = float(n.sum())
    return {
        "n_particles": total,
        "per_material": {m.name: float(c) for m, c in zip(mix.materials, n, strict=True)},
        "bytes": need,
        "seconds": max(total / rate, 1.0),
        "rate": rate,
    }


def run_pack(
    mix: Mix,
    packing_density: float,
    *,
    d_min: float = D_MIN,
    d_max: float | None = None,
    box_edge: float | None = None,
    boundary: str = "walls",
    resolution: float | None = None,
    diameters: str = "representative",
    classes_per_decade: int = DEFAULT_CLASSES_PER_DECADE,
    seed: int = 0,
    on_jam: str = "raise",
    algorithm: str = "rsa",
    max_attempts: int | None = None,
    max_steps: int | None = None,
    truncation: str = "drop",
    relax_sweeps: int = 0,
    progress: Callable[[int, int], None] | None = None,
    threads: int | None = None,
    max_memory_gb: float | None = None,
) -> PackRun:
    """Population, placement and labels for one mix (what ``cempack pack`` runs).

    The keyword arguments are the keys of a config's ``[pack]`` table
    (:class:`cempack.config.PackSpec`, docs/configuration.md).

    Parameters
    ----------
    mix : Mix
        The dry blend.
    packing_density : float
        Solid volume fraction of the paste to pack (0..1).
    d_min, d_max : float
        PSD cuts (um); ``d_max`` default: the PSDs' top.
    box_edge : float, optional
        Edge of the cube (um); default 2 x d_max (the paper).
    boundary : {'walls', 'periodic'}
        The container's boundary.
    resolution : float, optional
        Lattice spacing of the centres (um); continuous if None.
    diameters : {'representative', 'continuous'}
        Class diameters (the paper) or drawn within each class.
    classes_per_decade : int
        Particle size classes per decade of the population.
    seed : int
        Seed: the placement uses its first stream, the continuous diameters and the labels
        streams of their own, so changing one option does not shift the others' numbers.
    on_jam : {'raise', 'stop'}
        What to do when not every particle fits.
    algorithm : str
        A registered packing algorithm (:func:`cempack.packing.pack_spheres`).
    max_attempts, max_steps : int, optional
        Options of the algorithm (None: its default).
    truncation : {'drop', 'renormalize'}
        The PSD share below ``d_min``: left out, or the cut PSD rescaled to 100 %
        (:func:`cempack.population.build_population`).
    relax_sweeps : int
        Hard-sphere Monte Carlo sweeps at fixed density after the packing
        (:func:`cempack.packing.relax_sweeps`; 0: none). Not applied to a jammed packing.
    progress : callable, optional
        ``progress(n_done, n_total)`` during the placement; a ``dense(fraction,
        max_overlap)`` method of it follows the dense algorithm.
    threads : int, optional
        numba threads of the placement (the packing does not depend on it).
    max_memory_gb : float, optional
        Memory budget (:func:`cempack.limits.memory_budget`): the particles are counted and
        the memory estimated (:func:`estimate_pack_bytes`) before anything is allocated, and a
        run above the budget is refused with the estimate.

    Returns
    -------
    PackRun
    """
    options = {
        "packing_density": packing_density,
        "d_min": d_min,
        "d_max": d_max,
        "box_edge": box_edge,
        "boundary": boundary,
        "resolution": resolution,
        "diameters": diameters,
        "classes_per_decade": classes_per_decade,
        "seed": int(seed),
        "on_jam": on_jam,
        "algorithm": algorithm,
        "max_attempts": max_attempts,
        "max_steps": max_steps,
        "relax_sweeps": relax_sweeps,
        "truncation": truncation,
    }
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**63:
        raise CempackError(f"seed must be a whole number from 0 to 2**63 - 1, got {seed!r}")
    check_pack_memory(
        mix,
        packing_density,
        box_edge=box_edge,
        d_min=d_min,
        d_max=d_max,
        classes_per_decade=classes_per_decade,
        truncation=truncation,
        algorithm=algorithm,
        max_memory_gb=max_memory_gb,
    )
    seeds = np.random.SeedSequence(int(seed)).spawn(3)
    t0 = time.perf_counter()
    pop = build_population(
        mix,
        packing_density,
        box_edge=box_edge,
        d_min=d_min,
        d_max=d_max,
        classes_per_decade=classes_per_decade,
        diameters=diameters,
        seed=int(seeds[1].generate_state(1)[0]),
        truncation=truncation,
    )
    t1 = time.perf_counter()
    try:
        pk = pack_spheres(
            pop.radii,
            pop.box_edge,
            algorithm=algorithm,
            boundary=boundary,
            seed=int(seeds[0].generate_state(1)[0]),
            on_jam=on_jam,
            progress=progress,
            threads=threads,
            resolution=resolution,
            max_attempts=max_attempts,
            max_steps=max_steps,
        )
    except JammingError as exc:
        raise JammingError(
            f"mix {mix.name!r} at packing density {packing_density:g}: {exc}"
        ) from None
    if relax_sweeps and not pk.jammed:
        from .packing import relax_sweeps as relax

        pk = relax(pk, sweeps=relax_sweeps, seed=int(seeds[0].generate_state(2)[1]) % 2**63)
    t2 = time.perf_counter()
    cls = pop.class_index[pk.index]
    material = assign_labels(cls, pop.counts, seed=int(seeds[2].generate_state(1)[0]))
    t3 = time.perf_counter()
    return PackRun(
        mix=mix,
        options=options,
        population=pop,
        packing=pk,
        material=material,
        is_pc=pop.is_pc[material],
        timings={"population": t1 - t0, "placement": t2 - t1, "labels": t3 - t2, "total": t3 - t0},
    )


def pack_options(spec: Any) -> dict[str, Any]:
    """The keyword arguments of :func:`run_pack` from a validated ``[pack]`` table.

    Parameters
    ----------
    spec : cempack.config.PackSpec
        The table.

    Returns
    -------
    dict
    """
    return spec.model_dump(exclude={"mix"})


def run_pack_config(
    config: str | Path,
    *,
    seed: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    threads: int | None = None,
) -> PackRun:
    """:func:`run_pack` for a packing config file (``[pack]`` and a mix).

    Parameters
    ----------
    config : str or Path
        The TOML file (docs/configuration.md).
    seed : int, optional
        Overrides the file's seed.
    progress : callable, optional
        As for :func:`run_pack`.
    threads : int, optional
        numba threads of the placement.

    Returns
    -------
    PackRun
    """
    from .io import load_pack_config

    spec, mix, _ = load_pack_config(config)
    opts = pack_options(spec)
    if seed is not None:
        opts["seed"] = int(seed)
    return run_pack(mix, **opts, progress=progress, threads=threads)


#: Files of a packing folder; summary.json is written last and lists the others.
PACK_FILES = ("particles.parquet", "particles.csv", "particles.vtu")


def packing_content_id(positions: NDArray, radii: NDArray, is_pc: NDArray) -> str:
    """SHA-256 of a packing's geometry and labels (x, y, z, r as float64, is_pc as bytes).

    The id ties ``summary.json`` to the particle file it describes: :func:`spacing_of_files`
    recomputes it from the particles it reads.

    Parameters
    ----------
    positions : ndarray (N, 3)
        Centres (um).
    radii : ndarray (N,)
        Radii (um).
    is_pc : ndarray (N,)
        Portland cement labels.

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
    return h.hexdigest()


def write_pack_outputs(
    run: PackRun,
    out_dir: str | Path,
    *,
    vtu: bool = False,
    csv: bool = False,
    config: dict | None = None,
    summary: dict | None = None,
) -> dict[str, Path]:
    """Write ``particles.parquet``, optionally ``particles.vtu`` and ``particles.csv``, and
    ``summary.json`` last, as one unit.

    Every file is written to a temporary name and renamed into place. The old summary and
    particle files of an earlier packing in the folder are removed first, so that a run
    killed half-way leaves particles without a summary (refused by :func:`spacing_of_files`),
    never new particles beside an old summary. The summary records the packing's content id
    (:func:`packing_content_id`), also stored in the Parquet metadata, and the files written.

    Parameters
    ----------
    run : PackRun
        The packed mix.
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
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("summary.json", *PACK_FILES):
        (out / name).unlink(missing_ok=True)
    pk = run.packing
    if summary is None:
        summary = run.summary(config)
    summary["content_sha256"] = packing_content_id(pk.positions, pk.radii, run.is_pc)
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


def pc_spacing(
    positions: NDArray,
    radii: NDArray,
    is_pc: NDArray,
    box_edge: float,
    boundary: str,
    k: int = K_NEIGHBOURS,
    *,
    surface: bool = False,
    classes: NDArray | None = None,
    class_labels: list[str] | None = None,
    workers: int | None = None,
) -> SpacingResult:
    """k-NN spacing among the PC particles of a packing (paper, section 7).

    ``workers``: threads for the neighbour queries (default: all cores).

    Parameters
    ----------
    positions : ndarray (N, 3)
        Centres of all particles (um).
    radii : ndarray (N,)
        Their radii (um).
    is_pc : ndarray (N,)
        True for PC particles.
    box_edge : float
        Edge of the cube (um).
    boundary : {'walls', 'periodic'}
        The container's boundary.
    k : int
        PC neighbours per PC particle.
    surface : bool
        Surface gaps instead of centre distances.
    classes : ndarray (N,), optional
        Size class of each particle.
    class_labels : list of str, optional
        A label per class.
    workers : int, optional
        Threads of the queries.
    """
    sel = np.asarray(is_pc, dtype=bool)
    return knn_spacing(
        positions[sel],
        k,
        box_edge=box_edge,
        periodic=boundary == "periodic",
        radii=radii[sel],
        surface=surface,
        classes=None if classes is None else classes[sel],
        class_labels=class_labels,
        workers=workers,
    )


def _class_labels(pop: Population) -> list[str]:
    e = pop.edges
    return [f"{e[k + 1]:.3g}-{e[k]:.3g} um" for k in range(e.size - 1)]


@dataclass(frozen=True, eq=False)
class Result:
    """Everything ``cempack run`` computes for one config.

    Attributes
    ----------
    pack : PackRun
        Population, packing and labels.
    spacing : SpacingResult
        k-NN spacing of the PC particles.
    cross : dict or None
        PC-to-filler k-NN distances, when asked for.
    summary : dict
        The content of ``summary.json``.
    files : dict
        What was written (when an output folder was given).
    """

    pack: PackRun
    spacing: SpacingResult
    cross: dict | None
    summary: dict[str, Any]
    files: dict[str, Path] = field(default_factory=dict)


def run(
    config: str | Path,
    out: str | Path | None = None,
    *,
    seed: int | None = None,
    k: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    figures: bool = True,
    vtu: bool = False,
    threads: int | None = None,
    max_memory_gb: float | None = None,
) -> Result:
    """Population, packing, labels, PC spacing, summary and figures for one config.

    Parameters
    ----------
    config : path
        Run config (TOML with ``[pack]``, a mix, and optionally ``[spacing]``).
    out : path, optional
        Output folder for particles.parquet, summary.json and figures; nothing is written
        without it.
    seed, k : int, optional
        Override the config's seed and number of neighbours.
    progress : callable, optional
        progress(n_done, n_total) during the placement.
    figures : bool
        Write the figures into out.
    vtu : bool
        Also particles.vtu.
    threads : int, optional
        numba threads of the placement.
    max_memory_gb : float, optional
        Memory budget of the packing (:func:`run_pack`).

    Returns
    -------
    Result
    """
    from .io import load_run_config

    spec, mix, raw = load_run_config(config)
    sp = spec.spacing if k is None else spec.spacing.model_copy(update={"k": int(k)})
    opts = pack_options(spec.pack)
    if seed is not None:
        opts["seed"] = int(seed)
    packed = run_pack(mix, **opts, progress=progress, threads=threads, max_memory_gb=max_memory_gb)
    if packed.packing.jammed:
        raise JammingError(
            f"{mix.name}: the packing holds {packed.packing.n:,} of "
            f"{packed.population.n:,} particles ({packed.packing.jam['message']}); spacing is "
            "not reported from an incomplete packing"
        )
    t0 = time.perf_counter()
    cls = packed.population.class_index[packed.packing.index]
    spacing = pc_spacing(
        packed.packing.positions,
        packed.packing.radii,
        packed.is_pc,
        packed.packing.box_edge,
        packed.packing.boundary,
        sp.k,
        surface=sp.surface,
        classes=cls,
        class_labels=_class_labels(packed.population),
    )
    cross = None
    if sp.cross:
        pk = packed.packing
        cross = knn_cross_spacing(
            pk.positions[packed.is_pc],
            pk.positions[~packed.is_pc],
            sp.k,
            box_edge=pk.box_edge,
            periodic=pk.boundary == "periodic",
        )
    packed.timings["spacing"] = time.perf_counter() - t0
    resolved = dict(raw, pack={**spec.pack.model_dump(), **packed.options}, spacing=sp.model_dump())
    summary = packed.summary(resolved)
    summary["spacing"] = spacing.to_dict()
    if cross is not None:
        summary["spacing"]["cross_pc_to_filler"] = cross
    files: dict[str, Path] = {}
    if out is not None:
        files = write_pack_outputs(packed, out, vtu=vtu, config=resolved, summary=summary)
        if figures:
            files.update(_run_figures(packed, spacing, Path(out)))
    return Result(pack=packed, spacing=spacing, cross=cross, summary=summary, files=files)


def _run_figures(packed: PackRun, spacing: SpacingResult, out: Path) -> dict[str, Path]:
    from .plots import plot_cross_section, save_figure

    ax = spacing.plot(label=packed.mix.name)
    ax.axvline(spacing.baseline, color="0.4", ls=":", label="Poisson baseline")
    ax.legend(fontsize=7)
    pk = packed.packing
    return {
        "spacing_histogram": save_figure(ax, out / "spacing_histogram.png"),
        "cross_section": save_figure(
            plot_cross_section(
                pk.positions,
                pk.radii,
                packed.material,
                pk.box_edge,
                names=packed.population.materials,
            ),
            out / "cross_section.png",
        ),
    }


def spacing_of_files(
    folder: str | Path,
    k: int = K_NEIGHBOURS,
    surface: bool = False,
    *,
    allow_jammed: bool = False,
) -> dict[str, Any]:
    """PC spacing of a packing written by ``cempack pack``; updates its ``summary.json``.

    The particles must be those the summary describes: the same content id (recomputed from
    the particles read), number, box, boundary and seed; coordinates finite and inside the
    box, radii positive. A jammed (incomplete) packing is refused unless ``allow_jammed``.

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
    """
    import json

    from .io import read_particles
    from .limits import read_input_text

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
    if not isinstance(summary, dict):
        raise CempackError(f"{summary_path}: not a cempack summary (a JSON object expected)")
    need = ("box_edge_um", "boundary", "n_placed", "seed", "jammed", "content_sha256")
    missing = [key for key in need if key not in summary]
    if missing == ["content_sha256"]:
        raise CempackError(
            f"{summary_path}: written by an older cempack, without the content hash that ties "
            "it to its particles; pack it again"
        )
    if missing:
        raise CempackError(f"{summary_path}: lacks {', '.join(missing)} (not a complete summary)")
    parts = read_particles(d / "particles.parquet", material=False)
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
    if packing_content_id(pos, rad, is_pc) != summary["content_sha256"]:
        raise CempackError(
            f"{d}: particles.parquet does not match summary.json (content hash differs: the "
            "files are from different packings, or one was changed)"
        )
    if summary["jammed"] and not allow_jammed:
        raise CempackError(
            f"{d}: the packing is jammed ({summary['n_placed']:,} of "
            f"{summary.get('n_requested', '?'):,} particles placed); its spacing is not that of "
            "the mix (pass --allow-jammed to measure it anyway)"
        )
    sp = pc_spacing(pos, rad, is_pc, L, boundary, k, surface=surface)
    summary["spacing"] = sp.to_dict()
    summary["spacing"]["histogram"] = sp.coarse_histogram()
    if summary["jammed"]:
        summary["spacing"]["from_jammed_packing"] = True
    write_json(summary_path, summary)
    return summary["spacing"]
