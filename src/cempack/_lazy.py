"""Names of a package imported on first use (PEP 562), so that ``import cempack`` and the
command line start without loading numba, scipy and the compiled kernels."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_names(
    package: str, table: dict[str, str], namespace: dict[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose names in ``table`` (name ->
    relative module) are imported when first asked for, then kept in ``namespace``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    table : dict of str to str
        Name -> module (relative to ``package``) that defines it.
    namespace : dict
        The package's ``globals()``.

    Returns
    -------
    tuple of callable
        ``(__getattr__, __dir__)``.

    Examples
    --------
    >>> ns = {}
    >>> getattr_, dir_ = lazy_names("cempack", {"PSD": ".psd"}, ns)
    >>> getattr_("PSD").__name__, "PSD" in ns, dir_()
    ('PSD', True, ['PSD'])
    """

    def __getattr__(name: str) -> Any:
        if name in table:
            value = getattr(importlib.import_module(table[name], package), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(table))

    return __getattr__, __dir__
