"""Stages 3-5, the simulation: population -> packing -> labels -> spacing.

* :mod:`~cempack.simulation.population` - mix + packing density + box + d_min -> radii per
  size class; the PC labels drawn per class (paper, section 7).
* :mod:`~cempack.simulation.packing` - sphere packings behind one algorithm registry, and
  their independent check.
* :mod:`~cempack.simulation.spacing` - k-NN spacing statistics of the PC particles.
* :mod:`~cempack.simulation.pack_label_measure` - the one path "pack, label, measure":
  :class:`PackOptions`, :class:`MeasureOptions`, :func:`simulate`.
* :mod:`~cempack.simulation.folder` - the packing folder on disk (particles, summary, content
  hash) and its check.
"""

from .._lazy import lazy_names

# imported on first use (PEP 562): reading a config needs the population's constants, not
# the compiled kernels
_LAZY = {
    "PackOptions": ".pack_label_measure",
    "MeasureOptions": ".pack_label_measure",
    "Simulation": ".pack_label_measure",
    "simulate": ".pack_label_measure",
    "estimate": ".pack_label_measure",
    "write_packing_folder": ".folder",
    "read_packing_folder": ".folder",
    "spacing_of_files": ".folder",
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY, globals())

__all__ = list(_LAZY)
