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


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = list(_LAZY)
