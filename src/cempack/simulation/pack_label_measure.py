"""The one path "pack, label, measure": a mix and its options in, the packing, its labels and
the PC spacing out, in memory.

Every interface and workflow (``cempack pack``, ``cempack run``, the web app's worker, the
sweeps, the paper's study, the least-PC search) calls :func:`simulate`; none composes the
stages itself. The stages, in order (docs/architecture.md):

1. the memory and time estimate (:func:`estimate`, the algorithm's registered
   :class:`~cempack.simulation.packing.Cost`), refused above the budget before anything is
   allocated;
2. the population (:func:`cempack.simulation.population.build_population`);
3. the packing (:func:`cempack.simulation.packing.pack_spheres`) and, if asked, hard-sphere
   Monte Carlo sweeps at fixed density;
4. the labels, drawn per size class (paper, section 7;
   :func:`cempack.simulation.population.assign_labels`);
5. with a :class:`MeasureOptions`, the k-NN spacing of the PC particles
   (:func:`pc_spacing`, docs/spacing.md).

Writing the result to a folder is a separate step (:mod:`cempack.simulation.folder`).
"""

from __future__ import annotations

import math
import platform
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from .._defaults import K_MAX, K_NEIGHBOURS
from .._docs import shared
from .._version import __version__
from ..errors import CempackError, JammingError
from ..limits import check_memory
from ..mix.materials import Mix
from .packing import Packing, get_algorithm, pack_spheres
from .packing.core import check_inclusions
from .population import (
    D_MIN,
    DEFAULT_CLASSES_PER_DECADE,
    Population,
    _container,
    assign_labels,
    build_population,
    estimate_counts,
)
from .spacing import SpacingResult, knn_cross_spacing, knn_spacing

__all__ = [
    "PackOptions",
    "MeasureOptions",
    "Simulation",
    "simulate",
    "estimate",
    "pc_spacing",
    "versions",
    "CUT_WARNING",
]

#: Share of a material's volume below d_min above which the summary warns.
CUT_WARNING = 0.30
#: The fields of :class:`PackOptions` that set the population (and so the particle count).
POPULATION_FIELDS = ("box_edge", "d_min", "d_max", "classes_per_decade", "truncation")


@dataclass(frozen=True)
class PackOptions:
    """Everything a packing of a mix is made with: the keys of a config's ``[pack]`` table
    (:class:`cempack.config.PackSpec`, docs/configuration.md), once.

    Attributes
    ----------
    packing_density : float
        Solid volume fraction of the paste to pack (0..1).
    d_min, d_max : float
        PSD cuts (um); ``d_max`` None: the PSDs' top.
    box_edge : float, optional
        Edge of the cube (um); default 2 x d_max (the paper).
    boundary : {'walls', 'periodic'}
        The container's boundary.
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
        A registered packing algorithm (:func:`cempack.simulation.packing.algorithms`).
    truncation : {'drop', 'renormalize'}
        The PSD share below ``d_min``: left out, or the cut PSD rescaled to 100 %.
    relax_sweeps : int
        Hard-sphere Monte Carlo sweeps at fixed density after the packing (0: none); not
        applied to a jammed packing.
    options : mapping
        The algorithm's own options (``resolution``, ``max_attempts``, ``max_steps``, ... or
        those an algorithm registered from outside declares), checked against its
        declaration; None values mean the default and are dropped.
    inclusions : tuple of mapping
        Aggregate grains in place before the paste (``[[pack.inclusions]]``): each a
        ``diameter`` (um) and a ``centre`` (x, y, z in um; None: the box centre, for one
        inclusion). The paste fills the volume they leave (docs/spacing.md, "Profiles
        around an aggregate").

    Examples
    --------
    >>> o = PackOptions(0.6, algorithm="rsa", options={"resolution": 1.0})
    >>> o.options, o.with_seed(3).seed
    ({'resolution': 1.0}, 3)
    >>> PackOptions(0.6, options={"max_steps": 10})
    Traceback (most recent call last):
    ...
    cempack.errors.CempackError: algorithm 'rsa' does not take the option 'max_steps' ...
    """

    packing_density: float
    d_min: float = D_MIN
    d_max: float | None = None
    box_edge: float | None = None
    boundary: Literal["walls", "periodic"] = "walls"
    diameters: Literal["representative", "continuous"] = "representative"
    classes_per_decade: int = DEFAULT_CLASSES_PER_DECADE
    seed: int = 0
    on_jam: str = "raise"
    algorithm: str = "rsa"
    truncation: Literal["drop", "renormalize"] = "drop"
    relax_sweeps: int = 0
    options: Mapping[str, Any] = field(default_factory=dict)
    inclusions: tuple[Mapping[str, Any], ...] = ()

    def __post_init__(self) -> None:
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= s < 2**63:
            raise CempackError(f"seed must be a whole number from 0 to 2**63 - 1, got {s!r}")
        object.__setattr__(self, "seed", int(s))
        object.__setattr__(self, "inclusions", _inclusions(self.inclusions))
        if self.inclusions and self.relax_sweeps:
            raise CempackError(
                "relax_sweeps does not move grains around inclusions; set relax_sweeps = 0"
            )
        get_algorithm(self.algorithm).check_inclusions(bool(self.inclusions))
        checked = get_algorithm(self.algorithm).check_options(dict(self.options))
        object.__setattr__(self, "options", checked)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PackOptions:
        """From flat keyword arguments: the fields above, and any other key taken as an
        option of the algorithm (how ``resolution``, ``max_attempts`` and ``max_steps`` stand
        in a ``[pack]`` table).

        Parameters
        ----------
        data : mapping
            Keys of a ``[pack]`` table (``mix`` is ignored).

        Returns
        -------
        PackOptions
        """
        names = {f.name for f in fields(cls)}
        own = {k: v for k, v in data.items() if k in names and k != "options"}
        extra = {k: v for k, v in data.items() if k not in names and k != "mix"}
        nested = dict(data.get("options") or {})
        both = sorted(set(extra) & set(nested))
        if both:
            raise CempackError(
                f"option {both[0]!r} is given twice, in [pack] and in [pack.options]"
            )
        return cls(**own, options={**extra, **nested})

    @classmethod
    def from_spec(cls, spec: Any) -> PackOptions:
        """From a validated ``[pack]`` table (:class:`cempack.config.PackSpec`)."""
        return cls.from_dict(spec.model_dump())

    def with_seed(self, seed: int | None) -> PackOptions:
        """The same options with another seed.

        Parameters
        ----------
        seed : int, optional
            The seed (None: unchanged).

        Returns
        -------
        PackOptions
        """
        return self if seed is None else replace(self, seed=int(seed))

    def population_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of :func:`~cempack.simulation.population.estimate_counts`
        (and of :func:`~cempack.simulation.population.build_population`)."""
        out = {k: getattr(self, k) for k in POPULATION_FIELDS}
        d = np.array([i["diameter"] for i in self.inclusions], dtype=float)
        out["excluded_volume"] = float(np.sum(np.pi / 6 * d**3))
        return out

    def inclusion_rows(self, box_edge: float) -> NDArray[np.float64] | None:
        """The inclusions as rows (x, y, z, r) in um for a box of edge ``box_edge`` (a
        centre not given is the box centre), None for none.

        Parameters
        ----------
        box_edge : float
            Edge of the box (um).

        Returns
        -------
        ndarray (M, 4) or None
        """
        if not self.inclusions:
            return None
        if len(self.inclusions) > 1 and any(i["centre"] is None for i in self.inclusions):
            raise CempackError("with more than one inclusion, give each its centre (um)")
        mid = [box_edge / 2] * 3
        return np.array(
            [[*(i["centre"] or mid), i["diameter"] / 2] for i in self.inclusions], dtype=float
        )

    def to_dict(self) -> dict[str, Any]:
        """The record written beside a result: the fields, the algorithm's options as a
        table ``options``."""
        out = asdict(self)
        out["options"] = dict(self.options)
        return out


def _inclusions(given: Any) -> tuple[dict[str, Any], ...]:
    """``PackOptions.inclusions`` as dicts of a float ``diameter`` and a ``centre`` (three
    floats or None), each checked."""
    out = []
    for k, inc in enumerate(given or ()):
        where = f"inclusion {k + 1}"
        if not isinstance(inc, Mapping) or set(inc) - {"diameter", "centre"}:
            raise CempackError(f"{where} must be a table of 'diameter' and 'centre', got {inc!r}")
        d = inc.get("diameter")
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not d > 0:
            raise CempackError(f"{where}: diameter must be a positive number of um, got {d!r}")
        c = inc.get("centre")
        if c is not None:
            numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in c)
            if len(c) != 3 or not numbers:
                raise CempackError(f"{where}: centre must be three numbers (um), got {c!r}")
            c = [float(v) for v in c]
        out.append({"diameter": float(d), "centre": c})
    return tuple(out)


@dataclass(frozen=True)
class MeasureOptions:
    """What to measure on a packing (the ``[spacing]`` table, docs/configuration.md).

    Attributes
    ----------
    k : int
        PC neighbours per PC particle (the paper: 100).
    surface : bool
        Surface gaps instead of centre distances.
    cross : bool
        Also the PC-to-filler distances.
    by_class : bool
        Spacing per size class too.
    workers : int, optional
        Threads of the neighbour queries (default: all cores).
    jammed : {'skip', 'raise', 'measure'}
        A jammed (incomplete) packing: no spacing, an error, or its spacing anyway (that of
        the particles that fit, flagged so).
    """

    k: int = K_NEIGHBOURS
    surface: bool = False
    cross: bool = False
    by_class: bool = False
    workers: int | None = None
    jammed: Literal["skip", "raise", "measure"] = "skip"

    def __post_init__(self) -> None:
        k = self.k
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= K_MAX:
            raise CempackError(f"k must be a whole number from 1 to {K_MAX:,}, got {k!r}")
        if self.jammed not in ("skip", "raise", "measure"):
            raise CempackError(f"jammed must be 'skip', 'raise' or 'measure', got {self.jammed!r}")

    @classmethod
    def from_spec(cls, spec: Any, **changes: Any) -> MeasureOptions:
        """From a validated ``[spacing]`` table (:class:`cempack.config.SpacingSpec`)."""
        return cls(k=spec.k, surface=spec.surface, cross=spec.cross, **changes)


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
class Simulation:
    """A packed, labelled and (if asked) measured mix.

    Attributes
    ----------
    mix : Mix
        The mix packed.
    pack_options : PackOptions
        What it was packed with.
    population : Population
        What was asked for.
    packing : Packing
        What was placed (positions, radii, attempts).
    material : ndarray (N,)
        Material index of each placed particle (labels drawn per size class, as the paper).
    is_pc : ndarray (N,)
        True for Portland cement particles.
    timings : dict
        Seconds for population, placement, labels (and spacing).
    spacing : SpacingResult or None
        k-NN spacing of the PC particles, when measured.
    cross : dict or None
        PC-to-filler k-NN distances, when asked for.
    """

    mix: Mix
    pack_options: PackOptions
    population: Population
    packing: Packing
    material: NDArray[np.int64]
    is_pc: NDArray[np.bool_]
    timings: dict[str, float] = field(default_factory=dict)
    spacing: SpacingResult | None = None
    cross: dict | None = None

    @property
    def options(self) -> dict[str, Any]:
        """The packing options as a flat record (:meth:`PackOptions.to_dict`)."""
        return self.pack_options.to_dict()

    @property
    def class_index(self) -> NDArray[np.int64]:
        """Size class of each placed particle."""
        return self.population.class_index[self.packing.index]

    def warnings(self) -> list[str]:
        """Finite-size and d_min warnings, one sentence each."""
        pop = self.population
        finite = pop.finite_size()
        out = [f"finite size: {finite['message']}"] if finite else []
        for name, cut in zip(pop.materials, pop.meta["removed_below_d_min"], strict=True):
            if cut > CUT_WARNING:
                how = (
                    "left out of the packing"
                    if pop.meta.get("truncation", "drop") == "drop"
                    else "renormalised away: the coarser particles stand in for it"
                )
                out.append(
                    f"d_min: {100 * cut:.0f} % of {name!r} by volume is finer than "
                    f"{pop.d_min:g} um and {how}; the packing describes the coarser part only"
                )
        return out

    def summary(self, config: dict[str, Any] | None = None) -> dict[str, Any]:
        """Requested vs realised N and packing fraction per material, the run's record and,
        when measured, the spacing.

        Parameters
        ----------
        config : dict, optional
            The resolved config to record (default: the packing options).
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
                    "realised_placed_fraction": float(vol[sel].sum() / pk.paste_volume),
                }
            )
        out = {
            "mix": self.mix.to_dict(),
            "warnings": self.warnings(),
            "finite_size": pop.finite_size(),
            "packing_density": pop.packing_density,
            "box_edge_um": pk.box_edge,
            "boundary": pk.boundary,
            "inclusions_um": None if pk.inclusions is None else pk.inclusions.tolist(),
            "resolution_um": pk.resolution,
            "d_min_um": pop.d_min,
            "d_max_um": pop.d_max,
            "diameters": pop.diameters,
            "seed": self.pack_options.seed,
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
        if self.spacing is not None:
            out["spacing"] = self.spacing.to_dict()
            if self.cross is not None:
                out["spacing"]["cross_pc_to_filler"] = self.cross
            if pk.jammed:
                out["spacing"]["from_jammed_packing"] = True
        return out


@shared
def estimate(mix: Mix, options: PackOptions, max_memory_gb: float | None = None) -> dict[str, Any]:
    """What a packing will take, before it runs: particles per material, memory and a rough
    time from the algorithm's registered cost; refused
    (:func:`cempack.limits.check_memory`) above the memory budget.

    Parameters
    ----------
    %(mix_options)s
    %(max_memory_gb)s

    Returns
    -------
    dict
        ``n_particles``, ``counts`` (per material), ``per_material`` ({name: count}),
        ``bytes``, ``seconds`` and ``rate`` (particles per second).
    """
    kw = options.population_kwargs()
    L, edges, d_hi = _container(
        mix, options.packing_density, kw["box_edge"], kw["d_min"], kw["d_max"],
        kw["classes_per_decade"],
    )  # fmt: skip
    periodic = options.boundary == "periodic"
    if options.inclusions:  # refused before anything is printed or allocated
        check_inclusions(options.inclusion_rows(L), L, periodic, d_hi / 2)
    counts = estimate_counts(mix, options.packing_density, **kw)
    n = float(counts.sum())
    cost = get_algorithm(options.algorithm).cost
    smallest = (
        float(edges[-1]) if options.diameters == "continuous" else math.sqrt(edges[-1] * edges[-2])
    )
    h = options.options.get("resolution")
    continuous = h is None  # no lattice: the rate measured with continuous centres
    need = cost.bytes(n, box_edge=L, r_min=smallest / 2, periodic=periodic, resolution=h)
    check_memory(
        need,
        f"packing mix {mix.name!r} (about {n:,.0f} particles, {options.algorithm})",
        max_memory_gb,
    )
    return {
        "n_particles": n,
        "counts": counts,
        "per_material": {m.name: float(c) for m, c in zip(mix.materials, counts, strict=True)},
        "bytes": need,
        "seconds": cost.seconds(n, continuous=continuous),
        "rate": cost.rate(continuous=continuous),
    }


def pc_spacing(
    positions: NDArray,
    radii: NDArray,
    is_pc: NDArray,
    box_edge: float,
    boundary: str,
    measure: MeasureOptions | None = None,
    *,
    classes: NDArray | None = None,
    class_labels: list[str] | None = None,
) -> SpacingResult:
    """k-NN spacing among the PC particles of a packing (paper, section 7; docs/spacing.md).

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
    measure : MeasureOptions, optional
        k, surface gaps, threads (default: :class:`MeasureOptions`'s).
    classes : ndarray (N,), optional
        Size class of each particle.
    class_labels : list of str, optional
        A label per class.
    """
    m = measure or MeasureOptions()
    sel = np.asarray(is_pc, dtype=bool)
    return knn_spacing(
        positions[sel],
        m.k,
        box_edge=box_edge,
        periodic=boundary == "periodic",
        radii=radii[sel],
        surface=m.surface,
        classes=None if classes is None else classes[sel],
        class_labels=class_labels,
        workers=m.workers,
    )


def _class_labels(pop: Population) -> list[str]:
    e = pop.edges
    return [f"{e[k + 1]:.3g}-{e[k]:.3g} um" for k in range(e.size - 1)]


def _measure(sim: Simulation, m: MeasureOptions) -> tuple[SpacingResult | None, dict | None]:
    pk = sim.packing
    if pk.jammed and m.jammed == "skip":
        return None, None
    if pk.jammed and m.jammed == "raise":
        raise JammingError(
            f"{sim.mix.name}: the packing holds {pk.n:,} of {sim.population.n:,} particles "
            f"({pk.jam['message']}); spacing is not reported from an incomplete packing"
        )
    by_class = m.by_class
    sp = pc_spacing(
        pk.positions,
        pk.radii,
        sim.is_pc,
        pk.box_edge,
        pk.boundary,
        m,
        classes=sim.class_index if by_class else None,
        class_labels=_class_labels(sim.population) if by_class else None,
    )
    cross = None
    if m.cross:
        cross = knn_cross_spacing(
            pk.positions[sim.is_pc],
            pk.positions[~sim.is_pc],
            m.k,
            box_edge=pk.box_edge,
            periodic=pk.boundary == "periodic",
            workers=m.workers,
        )
    return sp, cross


@shared
def simulate(
    mix: Mix,
    options: PackOptions,
    measure: MeasureOptions | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    threads: int | None = None,
    max_memory_gb: float | None = None,
) -> Simulation:
    """Population, packing, labels and (with ``measure``) the PC spacing of one mix.

    Parameters
    ----------
    %(mix_options)s
    measure : MeasureOptions, optional
        What to measure; None: nothing (``cempack pack``).
    progress : callable, optional
        ``progress(n_done, n_total)`` during the placement; a ``dense(fraction,
        max_overlap)`` method of it follows the dense algorithm.
    threads : int, optional
        numba threads of the placement (the packing does not depend on it).
    max_memory_gb : float, optional
        Memory budget: the particles are counted and the memory estimated (:func:`estimate`)
        before anything is allocated, and a run above the budget is refused with the
        estimate.

    Returns
    -------
    Simulation

    Examples
    --------
    >>> from cempack.workflows.paper import paper_mix, paper_pastes
    >>> p = paper_pastes()[0]
    >>> opts = PackOptions(p.pd_exp, box_edge=150.0, d_max=75.0, seed=1)
    >>> sim = simulate(paper_mix(p), opts, MeasureOptions(k=10))
    >>> sim.packing.n == sim.population.n, sim.spacing.k
    (True, 10)
    """
    est = estimate(mix, options, max_memory_gb)
    if measure is not None:  # a k the packing cannot serve is refused before it is made
        n_pc = sum(c for m, c in zip(mix.materials, est["counts"], strict=True) if m.is_cement)
        if n_pc < measure.k + 1:
            raise CempackError(
                f"k = {measure.k} neighbours need at least {measure.k + 1} PC particles; this "
                f"packing will hold about {n_pc:,.0f}: lower k or enlarge the box"
            )
    seeds = np.random.SeedSequence(options.seed).spawn(3)
    t0 = time.perf_counter()
    pop = build_population(
        mix,
        options.packing_density,
        diameters=options.diameters,
        seed=int(seeds[1].generate_state(1)[0]),
        **options.population_kwargs(),
    )
    t1 = time.perf_counter()
    try:
        pk = pack_spheres(
            pop.radii,
            pop.box_edge,
            algorithm=options.algorithm,
            boundary=options.boundary,
            seed=int(seeds[0].generate_state(1)[0]),
            on_jam=options.on_jam,
            progress=progress,
            threads=threads,
            inclusions=options.inclusion_rows(pop.box_edge),
            **options.options,
        )
    except JammingError as exc:
        raise JammingError(
            f"mix {mix.name!r} at packing density {options.packing_density:g}: {exc}"
        ) from None
    if options.relax_sweeps and not pk.jammed:
        from .packing import relax_sweeps as relax

        seed = int(seeds[0].generate_state(2)[1]) % 2**63
        pk = relax(pk, sweeps=options.relax_sweeps, seed=seed)
    t2 = time.perf_counter()
    material = assign_labels(
        pop.class_index[pk.index], pop.counts, seed=int(seeds[2].generate_state(1)[0])
    )
    t3 = time.perf_counter()
    timings = {"population": t1 - t0, "placement": t2 - t1, "labels": t3 - t2, "total": t3 - t0}
    sim = Simulation(mix, options, pop, pk, material, pop.is_pc[material], timings)
    if measure is None:
        return sim
    spacing, cross = _measure(sim, measure)
    if spacing is not None:
        timings["spacing"] = time.perf_counter() - t3
    return replace(sim, spacing=spacing, cross=cross)
