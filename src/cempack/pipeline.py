"""The pipeline: config -> population -> packing -> labels (-> spacing, statistics).

:func:`run_pack` is what ``cempack pack`` does; each step is a plain function of the library
(:func:`cempack.population.build_population`, :func:`cempack.packing.pack_spheres`,
:func:`cempack.population.assign_labels`), so notebooks can call them one by one.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import JammingError
from .io import PackSpec, write_json, write_particles, write_vtu
from .materials import Mix
from .packing import Packing, pack_spheres
from .population import Population, assign_labels, build_population

__all__ = ["PackRun", "run_pack", "write_pack_outputs", "versions"]


def versions() -> dict[str, str]:
    """Versions of cempack and the libraries a result depends on."""
    import numba
    import scipy

    from . import __version__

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
    spec: PackSpec
    population: Population
    packing: Packing
    material: NDArray[np.int64]
    is_pc: NDArray[np.bool_]
    timings: dict[str, float] = field(default_factory=dict)

    def summary(self, config: dict[str, Any] | None = None) -> dict[str, Any]:
        """Requested vs realised N and packing fraction per material, and the run's record."""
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
        return {
            "mix": self.mix.to_dict(),
            "packing_density": pop.packing_density,
            "box_edge_um": pk.box_edge,
            "boundary": pk.boundary,
            "resolution_um": pk.resolution,
            "d_min_um": pop.d_min,
            "d_max_um": pop.d_max,
            "diameters": pop.diameters,
            "seed": self.spec.seed,
            "n_requested": pop.n,
            "n_placed": pk.n,
            "requested_solid_fraction": pop.target_fraction,
            "population_solid_fraction": pop.realised_fraction,
            "realised_solid_fraction": pk.packing_fraction,
            "jammed": pk.jammed,
            "jam": pk.jam,
            "materials": per,
            "attempts": pk.stats,
            "timings_s": self.timings,
            "versions": versions(),
            "config": config if config is not None else self.spec.model_dump(),
        }


def run_pack(
    spec: PackSpec,
    mix: Mix,
    *,
    seed: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> PackRun:
    """Population, placement and labels for one mix (what ``cempack pack`` runs).

    ``seed`` overrides ``spec.seed``. The placement uses the seed's first stream, the
    continuous diameters and the labels streams of their own, so changing one option does not
    shift the others' random numbers.
    """
    if seed is not None:
        spec = spec.model_copy(update={"seed": int(seed)})
    seeds = np.random.SeedSequence(spec.seed).spawn(3)
    t0 = time.perf_counter()
    pop = build_population(
        mix,
        spec.packing_density,
        box_edge=spec.box_edge,
        d_min=spec.d_min,
        d_max=spec.d_max,
        classes_per_decade=spec.classes_per_decade,
        diameters=spec.diameters,
        seed=int(seeds[1].generate_state(1)[0]),
    )
    t1 = time.perf_counter()
    try:
        pk = pack_spheres(
            pop.radii,
            pop.box_edge,
            boundary=spec.boundary,
            seed=int(seeds[0].generate_state(1)[0]),
            resolution=spec.resolution,
            max_attempts=spec.max_attempts,
            on_jam=spec.on_jam,
            progress=progress,
        )
    except JammingError as exc:
        raise JammingError(
            f"mix {mix.name!r} at packing density {spec.packing_density:g}: {exc}"
        ) from None
    t2 = time.perf_counter()
    cls = pop.class_index[pk.index]
    material = assign_labels(cls, pop.counts, seed=int(seeds[2].generate_state(1)[0]))
    t3 = time.perf_counter()
    return PackRun(
        mix=mix,
        spec=spec,
        population=pop,
        packing=pk,
        material=material,
        is_pc=pop.is_pc[material],
        timings={"population": t1 - t0, "placement": t2 - t1, "labels": t3 - t2, "total": t3 - t0},
    )


def write_pack_outputs(
    run: PackRun, out_dir: str | Path, *, vtu: bool = False, config: dict | None = None
) -> dict[str, Path]:
    """Write ``particles.parquet``, ``summary.json`` and optionally ``particles.vtu``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = run.summary(config)
    paths = {
        "particles": write_particles(
            out / "particles.parquet",
            run.packing.positions,
            run.packing.radii,
            run.material,
            run.population.materials,
            run.is_pc,
            metadata={k: summary[k] for k in ("box_edge_um", "boundary", "seed", "d_min_um")},
        ),
        "summary": write_json(out / "summary.json", summary),
    }
    if vtu:
        paths["vtu"] = write_vtu(
            out / "particles.vtu", run.packing.positions, run.packing.radii, run.material, run.is_pc
        )
    return paths
