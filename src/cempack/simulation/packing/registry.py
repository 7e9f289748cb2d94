"""One seam for every packing algorithm: a registry and the dispatcher :func:`pack_spheres`.

An algorithm is a function ``f(radii, box_edge, *, boundary, seed, on_jam, threads,
progress, **options) -> Packing``, the :class:`Option` s it takes beyond those common ones and
its :class:`Cost` (memory and time per particle, for the estimate made before a run).
:func:`register_algorithm` adds one (from any package: nothing in cempack needs to change);
:func:`pack_spheres` calls it by name and checks every option against the declaration (name,
kind, bounds) rather than ignoring it. A config's ``[pack.options]`` table goes through the
same check (:meth:`Algorithm.check_options`). The built-in algorithms are registered by
:mod:`cempack.simulation.packing`: ``rsa`` (:func:`~cempack.simulation.packing.rsa.pack_rsa`,
the paper's placement), ``dense`` (:func:`~cempack.simulation.packing.dense.pack_dense`) and
``auto`` (:func:`~cempack.simulation.packing.auto.pack_auto`).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..._docs import shared
from ...errors import CempackError
from .core import Boundary, Packing

__all__ = [
    "Algorithm",
    "Option",
    "Cost",
    "register_algorithm",
    "algorithms",
    "get_algorithm",
    "pack_spheres",
]

#: The options every algorithm takes (keyword arguments of :func:`pack_spheres`).
COMMON_OPTIONS = ("boundary", "seed", "on_jam", "threads", "progress")

_KINDS: dict[str, tuple[type, ...]] = {
    "int": (int,),
    "float": (int, float),
    "bool": (bool,),
    "str": (str,),
    "any": (object,),
}


@dataclass(frozen=True)
class Option:
    """An option an algorithm takes beyond :data:`COMMON_OPTIONS`.

    Attributes
    ----------
    name : str
        Keyword of the algorithm's function (and key of a config's ``[pack.options]``).
    kind : {'int', 'float', 'bool', 'str', 'any'}
        What a value must be (an int is a float too; a bool is never a number).
    minimum : float, optional
        Smallest value allowed (numbers only).
    positive : bool
        The value must be above 0 (numbers only).
    description : str
        One line for listings and docs.
    """

    name: str
    kind: str = "any"
    minimum: float | None = None
    positive: bool = False
    description: str = ""

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise CempackError(f"option {self.name!r}: kind must be one of {list(_KINDS)}")

    def check(self, value: Any, algorithm: str) -> Any:
        """``value`` if it is one this option takes, else a :class:`CempackError` naming
        the option, the algorithm and the value.

        Parameters
        ----------
        value : object
            The value given.
        algorithm : str
            The algorithm's name, for the message.

        Returns
        -------
        object
        """
        where = f"option {self.name!r} of algorithm {algorithm!r}"
        number = self.kind in ("int", "float")
        ok = isinstance(value, _KINDS[self.kind]) and not (number and isinstance(value, bool))
        if not ok:
            raise CempackError(f"{where} must be of kind {self.kind}, got {value!r}")
        if number:
            if not math.isfinite(value):
                raise CempackError(f"{where} must be a finite number, got {value!r}")
            if self.positive and not value > 0:
                raise CempackError(f"{where} must be above 0, got {value!r}")
            if self.minimum is not None and value < self.minimum:
                raise CempackError(f"{where} must be at least {self.minimum:g}, got {value!r}")
        return value


@dataclass(frozen=True)
class Cost:
    """What an algorithm needs per particle: the estimate printed (and checked against the
    memory budget) before a packing is run.

    Attributes
    ----------
    bytes_per_particle : float
        Peak bytes per particle (measured, docs/performance.md).
    particles_per_second : float
        Rough rate on 2 cores (longer near jamming).
    extra_bytes : callable, optional
        ``extra_bytes(n, **geometry)``: memory beyond the per-particle part (e.g. a voxel
        grid), given the count and, where known, the geometry of the run (``box_edge``,
        ``r_min``, ``resolution``, ``periodic``).
    base_bytes : float
        What the process holds before the first particle (Python, numpy, numba, the
        compiled kernels), part of a peak RSS.
    continuous_particles_per_second : float, optional
        The rate where the centres are continuous (no lattice), if it differs.
    """

    bytes_per_particle: float = 1800.0
    particles_per_second: float = 3e4
    extra_bytes: Callable[..., float] | None = None
    base_bytes: float = 0.0
    continuous_particles_per_second: float | None = None

    @shared
    def bytes(self, n: float, **geometry: Any) -> float:
        """Estimated peak bytes for ``n`` particles.

        Parameters
        ----------
        %(n_particles)s
        **geometry
            ``box_edge``, ``r_min``, ``resolution``, ``periodic`` of the run, passed to
            ``extra_bytes``.

        Returns
        -------
        float
        """
        extra = 0.0
        if self.extra_bytes is not None:
            params = inspect.signature(self.extra_bytes).parameters
            takes_all = any(p.kind is p.VAR_KEYWORD for p in params.values())
            given = {k: v for k, v in geometry.items() if takes_all or k in params}
            extra = float(self.extra_bytes(n, **given))  # one of n alone is still called
        return self.base_bytes + self.bytes_per_particle * n + extra

    @shared
    def rate(self, continuous: bool = False) -> float:
        """Particles per second: ``continuous_particles_per_second`` for continuous centres
        where it is given, else ``particles_per_second`` (centres on a lattice).

        Parameters
        ----------
        continuous : bool, optional
            Whether the centres are continuous (no lattice).

        Returns
        -------
        float
        """
        if continuous and self.continuous_particles_per_second is not None:
            return self.continuous_particles_per_second
        return self.particles_per_second

    @shared
    def seconds(self, n: float, continuous: bool = False) -> float:
        """Rough seconds for ``n`` particles (at least 1), at :meth:`rate`.

        Parameters
        ----------
        %(n_particles)s
        continuous : bool, optional
            Whether the centres are continuous (no lattice).

        Returns
        -------
        float
        """
        rate = self.rate(continuous)
        return max(n / rate, 1.0)


@dataclass(frozen=True)
class Algorithm:
    """A registered packing algorithm.

    Attributes
    ----------
    name : str
        What ``algorithm=`` (or a config's ``pack.algorithm``) calls it.
    function : callable
        ``function(radii, box_edge, *, boundary, seed, on_jam, threads, progress,
        **options) -> Packing``.
    option_specs : dict of str to Option
        The options it takes beyond :data:`COMMON_OPTIONS`.
    on_jam : tuple of str
        The values of ``on_jam`` it honours.
    description : str
        One line for listings and errors.
    cost : Cost
        Memory and time per particle.
    """

    name: str
    function: Callable[..., Packing]
    option_specs: dict[str, Option]
    on_jam: tuple[str, ...]
    description: str
    cost: Cost = field(default_factory=Cost)

    @property
    def options(self) -> tuple[str, ...]:
        """The names of its options."""
        return tuple(self.option_specs)

    def check_inclusions(self, given: bool) -> None:
        """Refuse inclusions unless its function takes an ``inclusions`` argument (``rsa``).

        Parameters
        ----------
        given : bool
            Whether inclusions are asked for.
        """
        if given and "inclusions" not in inspect.signature(self.function).parameters:
            raise CempackError(f"algorithm {self.name!r} cannot pack around inclusions; use 'rsa'")

    def check_options(self, options: Mapping[str, Any]) -> dict[str, Any]:
        """The options given (None meaning the default, left out), each checked against its
        declaration; an unknown one is refused, naming what the algorithm takes.

        Parameters
        ----------
        options : mapping
            Option name -> value.

        Returns
        -------
        dict
        """
        given = {k: v for k, v in options.items() if v is not None}
        for key, value in given.items():
            if key not in self.option_specs:
                takes = ", ".join(self.options) or "none beyond the common ones"
                raise CempackError(
                    f"algorithm {self.name!r} does not take the option {key!r} (it takes: {takes})"
                )
            self.option_specs[key].check(value, self.name)
        return given


_REGISTRY: dict[str, Algorithm] = {}


def register_algorithm(
    name: str,
    function: Callable[..., Packing],
    *,
    options: Sequence[str | Option] = (),
    on_jam: tuple[str, ...] = ("raise", "stop"),
    description: str = "",
    cost: Cost | None = None,
    replace: bool = False,
) -> Algorithm:
    """Make ``function`` available as ``pack_spheres(..., algorithm=name)``.

    Parameters
    ----------
    name : str
        Name of the algorithm (a config's ``pack.algorithm``).
    function : callable
        ``function(radii, box_edge, *, boundary, seed, on_jam, threads, progress,
        **options) -> Packing``; radii and lengths in um.
    options : sequence of Option or str
        Keyword options it takes beyond :data:`COMMON_OPTIONS` (a bare name takes any
        value); any other is refused.
    on_jam : tuple of str
        The values of ``on_jam`` it honours.
    description : str
        One line saying what it does.
    cost : Cost, optional
        Memory and time per particle (default: :class:`Cost`'s, those of the FIRE
        algorithm, the most a built-in one needs).
    replace : bool
        Allow replacing an algorithm of the same name.

    Returns
    -------
    Algorithm

    Examples
    --------
    >>> import numpy as np
    >>> from cempack.simulation.packing import Packing, pack_spheres, register_algorithm
    >>> def one_sphere(radii, box_edge, *, boundary, seed, on_jam, threads, progress):
    ...     r = np.asarray(radii, dtype=float)[:1]
    ...     return Packing(np.full((1, 3), box_edge / 2), r, np.zeros(1, dtype=np.int64),
    ...                    box_edge, boundary, None, seed, len(radii))
    >>> _ = register_algorithm("first-only", one_sphere, description="places one sphere")
    >>> pack_spheres([1.0, 1.0], 10.0, algorithm="first-only").n
    1
    """
    if not isinstance(name, str) or not name:
        raise CempackError(f"an algorithm needs a name, got {name!r}")
    if name in _REGISTRY and not replace:
        raise CempackError(f"a packing algorithm {name!r} is registered already")
    specs = {o.name: o for o in (Option(o) if isinstance(o, str) else o for o in options)}
    clash = set(specs) & set(COMMON_OPTIONS)
    if clash:
        raise CempackError(f"options {sorted(clash)} are common to every algorithm")
    alg = Algorithm(name, function, specs, tuple(on_jam), description, cost or Cost())
    _REGISTRY[name] = alg
    return alg


#: The entry-point group a package names its algorithms in (docs/architecture.md): each
#: entry is a module that registers on import, or a callable that registers when called.
ENTRY_POINT_GROUP = "cempack.algorithms"
_PLUGINS_LOADED = False


def _load_plugins() -> None:
    """Import the algorithms installed packages declare under :data:`ENTRY_POINT_GROUP`
    (once, on the first look-up), so that a config or ``cempack pack`` can name them."""
    global _PLUGINS_LOADED
    if _PLUGINS_LOADED:
        return
    _PLUGINS_LOADED = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
            if callable(obj):
                obj()
        except Exception as exc:  # a broken plug-in is named, not a traceback
            raise CempackError(
                f"the packing algorithm {ep.name!r} of an installed package ({ep.value}) "
                f"failed to load: {type(exc).__name__}: {exc}"
            ) from None


def algorithms() -> dict[str, Algorithm]:
    """The registered algorithms by name (a copy), those of installed plug-ins included."""
    _load_plugins()
    return dict(_REGISTRY)


def get_algorithm(name: str) -> Algorithm:
    """The algorithm registered as ``name``; an error lists the registered names.

    Parameters
    ----------
    name : str
        Name of the algorithm.

    Returns
    -------
    Algorithm
    """
    if name not in _REGISTRY:
        _load_plugins()
    if name not in _REGISTRY:
        known = ", ".join(repr(k) for k in _REGISTRY)
        raise CempackError(f"algorithm must be one of {known}, got {name!r}")
    return _REGISTRY[name]


@shared
def pack_spheres(
    radii: ArrayLike,
    box_edge: float,
    *,
    algorithm: str = "rsa",
    boundary: Boundary = "walls",
    seed: int = 0,
    on_jam: str = "raise",
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    inclusions: ArrayLike | None = None,
    **options: Any,
) -> Packing:
    """Pack spheres of the given radii in a cube with the named algorithm.

    Parameters
    ----------
    %(radii)s
    box_edge : float
        Edge of the cubic container (um).
    algorithm : str
        ``rsa`` (the paper's random sequential placement,
        :func:`~cempack.simulation.packing.rsa.pack_rsa`),
        ``dense`` (FIRE, :func:`~cempack.simulation.packing.dense.pack_dense`), ``auto``
        (:func:`~cempack.simulation.packing.auto.pack_auto`), or one registered with
        :func:`register_algorithm`.
    boundary : {'walls', 'periodic'}
        Hard walls or a periodic box.
    seed : int
        Seed; same seed, same packing.
    on_jam : str
        What to do when not every sphere fits: ``raise`` (a :class:`cempack.JammingError`)
        or ``stop`` (return what was reached, flagged ``jammed``); ``rsa`` also takes
        ``defer``.
    threads : int, optional
        numba threads (the packing does not depend on it).
    progress : callable, optional
        ``progress(n_done, n_total)``; ``dense`` and ``auto`` also call its ``dense``
        method if it has one.
    inclusions : array_like (M, 4), optional
        Fixed spheres (x, y, z, r in um) the grains pack around; only algorithms that take
        an ``inclusions`` argument (``rsa``) do.
    **options
        Options of the algorithm (``algorithms()[name].options``); an option set to None
        means its default. ``rsa``: resolution, max_attempts, tracking, group_ratio, chunk;
        ``dense``: max_steps; ``auto``: resolution, max_attempts, tracking, max_steps.

    Returns
    -------
    Packing

    Examples
    --------
    >>> p = pack_spheres([5.0] * 20 + [2.0] * 50, 60.0, seed=1)
    >>> p.n, round(p.packing_fraction, 4)
    (70, 0.0562)
    >>> pack_spheres([1.0], 10.0, algorithm="dense", resolution=1.0)
    Traceback (most recent call last):
    ...
    cempack.errors.CempackError: algorithm 'dense' does not take the option 'resolution' ...
    """
    alg = get_algorithm(algorithm)
    given = alg.check_options(options)
    if on_jam not in alg.on_jam:
        allowed = ", ".join(repr(v) for v in alg.on_jam)
        raise CempackError(f"on_jam must be one of {allowed} for {algorithm!r}, got {on_jam!r}")
    if inclusions is not None and np.size(inclusions):
        alg.check_inclusions(True)
        given["inclusions"] = inclusions
    return alg.function(
        radii,
        box_edge,
        boundary=boundary,
        seed=seed,
        on_jam=on_jam,
        threads=threads,
        progress=progress,
        **given,
    )
