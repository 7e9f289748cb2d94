"""Stage 2, mix design: materials and their blend, dry packing density, paste and batch.

* :mod:`~cempack.mix.materials` - :class:`Material` and :class:`Mix`.
* :mod:`~cempack.mix.cpm` - de Larrard's Compressible Packing Model (docs/cpm.md), with its
  compiled solver in ``_cpm_kernels``.
* :mod:`~cempack.mix.optimize` - blend grids and the densest blend; :mod:`~cempack.mix.grading`
  - target grading curves and the blend closest to one.
* :mod:`~cempack.mix.paste` - per-m3 bookkeeping of a paste (paper, Tables 2-3);
  :mod:`~cempack.mix.batch` - the batch sheet; :mod:`~cempack.mix.compaction` - packing
  density from a compaction test.
"""
