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
from .materials import Material, Mix
from .packing import pack_spheres, verify_packing
from .pipeline import Result, run
from .psd import PSD, read_psd
from .spacing import knn_spacing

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
