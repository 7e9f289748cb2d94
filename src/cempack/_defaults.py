"""Defaults the command line needs before it imports the library (no imports of its own, so
that `cempack --help` starts without numpy, scipy or numba)."""

#: PC neighbours per PC particle of the spacing statistics (the paper's 100).
K_NEIGHBOURS = 100
#: The most neighbours a spacing statistic takes (a config, an option or a call alike).
K_MAX = 10_000
#: Default PSD cut (um): the paper's "stored granulometry limited to 6 um" (section 7).
D_MIN = 6.0
