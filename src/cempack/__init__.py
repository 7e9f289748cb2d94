"""cempack: packing density, particle packing and Portland-cement spacing for low-cement mixes.

The folders follow the data flow, PSD -> mix -> population -> packing -> labels -> spacing ->
statistics (docs/architecture.md):

* :mod:`cempack.psd` - particle size distributions: the curve, lab files, fits.
* :mod:`cempack.mix` - materials and mixes, the CPM, blends, paste design, batch sheets.
* :mod:`cempack.simulation` - population, packing, labels and spacing, composed once by
  :func:`cempack.simulation.simulate`.
* :mod:`cempack.strength` - strength regressions and the least-PC search.
* :mod:`cempack.workflows` - ``cempack run``, sweeps, the paper's study and its report.
* :mod:`cempack.interfaces` - the command line, the web app and the figures.

The old flat module names (``cempack.packing``, ``cempack.pipeline``, ...) still import, with a
DeprecationWarning (:mod:`cempack._compat`).
"""

from __future__ import annotations

from ._compat import install as _install_aliases
from ._lazy import lazy_names
from ._version import __version__
from .errors import CempackError, ConfigError, JammingError, PSDError

_install_aliases()

# the rest of the public API is imported on first use (PEP 562), so that `import cempack`
# and the command line start without loading numba, scipy and the kernels
_LAZY = {
    "Material": ".mix.materials",
    "Mix": ".mix.materials",
    "pack_spheres": ".simulation.packing",
    "verify_packing": ".simulation.packing",
    "Result": ".workflows.pipeline",
    "run": ".workflows.pipeline",
    "PSD": ".psd",
    "read_psd": ".psd",
    "knn_spacing": ".simulation.spacing",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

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
