"""One seam for every packing algorithm: a registry and the dispatcher :func:`pack_spheres`.

An algorithm is a function ``f(radii, box_edge, *, boundary, seed, on_jam, threads,
progress, **options) -> Packing`` and the names of the ``options`` it takes beyond those
common ones. :func:`register_algorithm` adds one (from any package: nothing in cempack needs
to change), :func:`pack_spheres` calls it by name and refuses an option the algorithm does
not declare, naming it, rather than ignoring it. The built-in algorithms are registered by
:mod:`cempack.packing`: ``rsa`` (:func:`~cempack.packing.rsa.pack_rsa`, the paper's
placement), ``dense`` (:func:`~cempack.packing.dense.pack_dense`) and ``auto``
(:func:`~cempack.packing.auto.pack_auto`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from numpy.typing import ArrayLike

from ..errors import CempackError
from .core import Boundary, Packing

__all__ = ["Algorithm", "register_algorithm", "algorithms", "get_algorithm", "pack_spheres"]

#: The options every algorithm takes (keyword arguments of :func:`pack_spheres`).
COMMON_OPTIONS = ("boundary", "seed", "on_jam", "threads", "progress")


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
    options : tuple of str
        The options it takes beyond :data:`COMMON_OPTIONS`.
    on_jam : tuple of str
        The values of ``on_jam`` it honours.
    description : str
        One line for listings and errors.
    """

    name: str
    function: Callable[..., Packing]
    options: tuple[str, ...]
    on_jam: tuple[str, ...]
    description: str


_REGISTRY: dict[str, Algorithm] = {}


def register_algorithm(
    name: str,
    function: Callable[..., Packing],
    *,
    options: tuple[str, ...] = (),
    on_jam: tuple[str, ...] = ("raise", "stop"),
    description: str = "",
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
    options : tuple of str
        Keyword options it takes beyond :data:`COMMON_OPTIONS`; any other is refused.
    on_jam : tuple of str
        The values of ``on_jam`` it honours.
    description : str
        One line saying what it does.
    replace : bool
        Allow replacing an algorithm of the same name.

    Returns
    -------
    Algorithm

    Examples
    --------
    >>> import numpy as np
    >>> from cempack.packing import Packing, pack_spheres, register_algorithm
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
    clash = set(options) & set(COMMON_OPTIONS)
    if clash:
        raise CempackError(f"options {sorted(clash)} are common to every algorithm")
    alg = Algorithm(name, function, tuple(options), tuple(on_jam), description)
    _REGISTRY[name] = alg
    return alg


def algorithms() -> dict[str, Algorithm]:
    """The registered algorithms by name (a copy)."""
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
        known = ", ".join(repr(k) for k in _REGISTRY)
        raise CempackError(f"algorithm must be one of {known}, got {name!r}")
    return _REGISTRY[name]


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
    **options: Any,
) -> Packing:
    """Pack spheres of the given radii in a cube with the named algorithm.

    Parameters
    ----------
    radii : array_like
        Sphere radii (um).
    box_edge : float
        Edge of the cubic container (um).
    algorithm : str
        ``rsa`` (the paper's random sequential placement, :func:`~cempack.packing.rsa.pack_rsa`),
        ``dense`` (FIRE, :func:`~cempack.packing.dense.pack_dense`), ``auto``
        (:func:`~cempack.packing.auto.pack_auto`), or one registered with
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
    given = {k: v for k, v in options.items() if v is not None}
    for key in given:
        if key not in alg.options:
            takes = ", ".join(alg.options) or "none beyond the common ones"
            raise CempackError(
                f"algorithm {algorithm!r} does not take the option {key!r} (it takes: {takes})"
            )
    if on_jam not in alg.on_jam:
        allowed = ", ".join(repr(v) for v in alg.on_jam)
        raise CempackError(f"on_jam must be one of {allowed} for {algorithm!r}, got {on_jam!r}")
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
