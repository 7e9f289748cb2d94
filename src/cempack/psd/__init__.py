"""Stage 1, granulometry: particle size distributions by volume, read from lab files.

* :mod:`~cempack.psd.curve` - :class:`PSD` (cumulative passing by volume, interpolated in
  log d), size classes, truncation at d_min, blends.
* :mod:`~cempack.psd.readers` - :func:`read_psd` for delimited text exports, columns by index
  or name.
* :mod:`~cempack.psd.formats` - instrument layouts detected without flags
  (docs/psd_formats.md).
* :mod:`~cempack.psd.fits` - RRSB and log-normal models and their fits.
"""

from .curve import PSD, ROUNDING_TOLERANCE, SizeClasses, Truncation, blend, geometric_edges
from .fits import PSDFit, fit_lognormal, fit_rrsb, from_lognormal, from_rrsb
from .readers import parse_psd_table, read_export_text, read_psd

__all__ = [
    "PSD",
    "SizeClasses",
    "Truncation",
    "PSDFit",
    "ROUNDING_TOLERANCE",
    "geometric_edges",
    "blend",
    "read_psd",
    "read_export_text",
    "parse_psd_table",
    "from_rrsb",
    "from_lognormal",
    "fit_rrsb",
    "fit_lognormal",
]
