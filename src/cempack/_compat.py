"""The module paths of cempack before its stage subpackages (0.x), kept as deprecated aliases.

``import cempack.packing`` still works and gives the module now at
``cempack.simulation.packing``, with a :class:`DeprecationWarning` naming the new path.
:data:`MOVED` is the one table of old and new names; the finder answers only for the names in
it, so no other import changes behaviour.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from importlib.machinery import ModuleSpec

#: Old module (under ``cempack.``) -> where it lives now.
MOVED = {
    "psd_formats": "psd.formats",
    "grading": "mix.grading",
    "materials": "mix.materials",
    "cpm": "mix.cpm",
    "paste": "mix.paste",
    "batch": "mix.batch",
    "compaction": "mix.compaction",
    "optimize": "mix.optimize",
    "population": "simulation.population",
    "packing": "simulation.packing",
    "spacing": "simulation.spacing",
    "efficiency": "strength.efficiency",
    "pipeline": "workflows.pipeline",
    "sweep": "workflows.sweep",
    "paper": "workflows.paper",
    "report": "workflows.report",
    "cli": "interfaces.cli",
    "app": "interfaces.app",
    "plots": "interfaces.plots",
}


def new_name(old: str) -> str | None:
    """The current name of a module imported by its old name (``cempack.x.y``), or None.

    Examples
    --------
    >>> new_name("cempack.packing.rsa")
    'cempack.simulation.packing.rsa'
    >>> new_name("cempack.io") is None
    True
    """
    rest = old.removeprefix("cempack.")
    for key, new in MOVED.items():
        if rest == key or rest.startswith(key + "."):
            return "cempack." + new + rest[len(key) :]
    return None


class _Loader:
    """Hands back the module under its new name (importlib's loader protocol)."""

    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec):  # noqa: ANN001 - importlib's protocol
        return importlib.import_module(self.new)

    def exec_module(self, module) -> None:  # noqa: ANN001 - already executed under its name
        return None


class AliasFinder:
    """Finds the old module names of :data:`MOVED` and hands back the modules now serving."""

    def find_spec(self, fullname, path=None, target=None):  # noqa: ANN001 - the protocol
        if not fullname.startswith("cempack."):
            return None
        new = new_name(fullname)
        if new is None:
            return None
        warnings.warn(
            f"{fullname} is now {new}; the old name will go in a later version",
            DeprecationWarning,
            stacklevel=2,
        )
        return ModuleSpec(fullname, _Loader(new))


def install() -> None:
    """Put the alias finder first in ``sys.meta_path`` (once): ahead of the path finder,
    which would otherwise load ``cempack.packing.rsa`` a second time through the aliased
    package's ``__path__``."""
    if not any(isinstance(f, AliasFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, AliasFinder())
