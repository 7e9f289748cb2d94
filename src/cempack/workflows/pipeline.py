"""``cempack run``: one config packed, labelled and measured, with its summary and figures.

The stages are composed once, by :func:`cempack.simulation.simulate` (docs/architecture.md);
:func:`run` reads a config, calls it, writes the packing folder
(:func:`cempack.simulation.folder.write_packing_folder`) and draws the figures.
:func:`run_pack` and :func:`run_pack_config` are the same path for notebooks that hold
keyword arguments or a file, without measuring.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..simulation.folder import (
    PACK_FILES,
    packing_content_id,
    spacing_of_files,
    write_packing_folder,
)
from ..simulation.pack_label_measure import (
    MeasureOptions,
    PackOptions,
    Simulation,
    pc_spacing,
    simulate,
    versions,
)
from ..simulation.packing import Cost, algorithms
from ..simulation.spacing import SpacingResult

__all__ = [
    "PackRun",
    "run_pack",
    "run_pack_config",
    "pack_options",
    "estimate_pack_bytes",
    "write_pack_outputs",
    "versions",
    "Result",
    "run",
    "resolved_pack",
    "pc_spacing",
    "spacing_of_files",
    "packing_content_id",
    "PACK_FILES",
]

#: A packed mix with its labels: the :class:`~cempack.simulation.pack_label_measure.Simulation`.
PackRun = Simulation
#: The packing folder writer, :func:`cempack.simulation.folder.write_packing_folder`.
write_pack_outputs = write_packing_folder


def estimate_pack_bytes(n: float, algorithm: str = "rsa") -> float:
    """Estimated peak memory (bytes) of a packing of ``n`` particles: the algorithm's
    registered :class:`~cempack.simulation.packing.Cost` (an unknown one costed as the
    most a built-in one needs).

    Parameters
    ----------
    n : float
        Number of particles (:func:`cempack.simulation.population.estimate_counts`).
    algorithm : str
        Packing algorithm.

    Returns
    -------
    float

    Examples
    --------
    >>> round(estimate_pack_bytes(2e6) / 1e9, 2)
    0.99
    """
    alg = algorithms().get(algorithm)
    return (alg.cost if alg is not None else Cost()).bytes(n)


def pack_options(spec: Any) -> dict[str, Any]:
    """The keyword arguments of :func:`run_pack` from a validated ``[pack]`` table.

    Parameters
    ----------
    spec : cempack.config.PackSpec
        The table.

    Returns
    -------
    dict
        :meth:`PackOptions.to_dict` of :meth:`PackOptions.from_spec`.
    """
    return PackOptions.from_spec(spec).to_dict()


def run_pack(
    mix: Any,
    packing_density: float,
    *,
    progress: Callable[[int, int], None] | None = None,
    threads: int | None = None,
    max_memory_gb: float | None = None,
    **options: Any,
) -> Simulation:
    """Population, placement and labels for one mix, from keyword arguments.

    Parameters
    ----------
    mix : Mix
        The dry blend.
    packing_density : float
        Solid volume fraction of the paste to pack (0..1).
    progress, threads, max_memory_gb
        As for :func:`cempack.simulation.simulate`.
    **options
        The other keys of a ``[pack]`` table (:meth:`PackOptions.from_dict`).

    Returns
    -------
    Simulation
    """
    opts = PackOptions.from_dict({"packing_density": packing_density, **options})
    return simulate(mix, opts, progress=progress, threads=threads, max_memory_gb=max_memory_gb)


def run_pack_config(
    config: str | Path,
    *,
    seed: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    threads: int | None = None,
) -> Simulation:
    """:func:`cempack.simulation.simulate` for a packing config file (``[pack]`` and a mix).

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
    Simulation
    """
    from ..io import load_pack_config

    spec, mix, _ = load_pack_config(config)
    opts = PackOptions.from_spec(spec).with_seed(seed)
    return simulate(mix, opts, progress=progress, threads=threads)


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
        Memory budget of the packing (:func:`cempack.simulation.simulate`).

    Returns
    -------
    Result
    """
    from ..io import load_run_config

    spec, mix, raw = load_run_config(config)
    sp = spec.spacing if k is None else spec.spacing.model_copy(update={"k": int(k)})
    opts = PackOptions.from_spec(spec.pack).with_seed(seed)
    measure = MeasureOptions.from_spec(sp, by_class=True, jammed="raise")
    sim = simulate(
        mix, opts, measure, progress=progress, threads=threads, max_memory_gb=max_memory_gb
    )
    resolved = dict(raw, pack=resolved_pack(spec.pack, sim), spacing=sp.model_dump())
    summary = sim.summary(resolved)
    files: dict[str, Path] = {}
    if out is not None:  # the packing and its figures, one unit
        also = (lambda d: _run_figures(sim, d)) if figures else None
        files = write_packing_folder(sim, out, vtu=vtu, config=resolved, summary=summary, also=also)
    return Result(pack=sim, spacing=sim.spacing, cross=sim.cross, summary=summary, files=files)


def resolved_pack(spec: Any, sim: Simulation) -> dict[str, Any]:
    """The ``[pack]`` table a result records: what the packing was made with, the seed
    resolved, the algorithm's options as ``[pack.options]`` (a valid config again).

    Parameters
    ----------
    spec : cempack.config.PackSpec
        The table read.
    sim : Simulation
        What was made of it.

    Returns
    -------
    dict
    """
    return {"mix": spec.mix, **sim.options}


def _run_figures(packed: Simulation, out: Path) -> dict[str, Path]:
    from ..interfaces.plots import plot_cross_section, save_figure

    spacing = packed.spacing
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
