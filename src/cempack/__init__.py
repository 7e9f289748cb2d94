"""cempack: packing density, particle packing and Portland-cement spacing for low-cement mixes.

The public API follows the pipeline (PSD -> mix -> CPM / paste -> statistics):

* :mod:`cempack.psd` - particle size distributions: reading, classes, truncation, fits.
* :mod:`cempack.materials` - :class:`Material` and :class:`Mix`.
* :mod:`cempack.cpm` - de Larrard's Compressible Packing Model.
* :mod:`cempack.optimize` - combination grids and optimisation of blends.
* :mod:`cempack.paste` - paste design per m3.
* :mod:`cempack.compaction` - experimental packing density (compaction test).
* :mod:`cempack.strength` - strength regressions on spacing, w/c or packing density.
* :mod:`cempack.population` - mix + PD + box -> particles per size class; PC labels.
* :mod:`cempack.packing` - :func:`pack_spheres`, the paper's placement, compiled.
* :mod:`cempack.spacing` - :func:`knn_spacing`, k-NN PC spacing and baselines.
* :mod:`cempack.pipeline` - :func:`run` (config -> packing -> spacing -> summary).
* :mod:`cempack.paper` - the paper's pastes and the reproduction of its study.
"""

from __future__ import annotations

from ._version import __version__
from .errors import CempackError, ConfigError, JammingError, PSDError

# the rest of the public API is imported on first use (PEP 562), so that `import cempack`
# and the command line start without loading numba, scipy and the kernels
_LAZY = {
    "Material": ".materials",
    "Mix": ".materials",
    "pack_spheres": ".packing",
    "verify_packing": ".packing",
    "Result": ".pipeline",
    "run": ".pipeline",
    "PSD": ".psd",
    "read_psd": ".psd",
    "knn_spacing": ".spacing",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cempack' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "pack_spheres",
    "verify_packing",
    "knn_spacing",
    "run",
    "Result",
    "PSD",
    "read_psd",
    "Material",
    "Mix",
    "CempackError",
    "ConfigError",
    "JammingError",
    "PSDError",
    "__version__",
]
