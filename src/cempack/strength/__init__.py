"""Stage 6, statistics: compressive strength against spacing, w/c or packing density.

* :mod:`~cempack.strength.regression` - least-squares fits with their R2 and errors.
* :mod:`~cempack.strength.efficiency` - the least PC that keeps a strength, through a
  regression calibrated on simulated spacing.
"""

from .regression import LinearFit, linear_fit

__all__ = ["LinearFit", "linear_fit"]
