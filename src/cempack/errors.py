"""Exceptions raised by cempack.

Every error a user can cause by bad input is a :class:`CempackError` whose message is one
sentence naming the field (or file and row) and the offending value. The command line turns
these into a one-line message and a non-zero exit code, never a traceback.
"""

from __future__ import annotations


class CempackError(ValueError):
    """Bad input or an impossible request; the message names the field and the value."""


class PSDError(CempackError):
    """A particle size distribution that cannot be read or is not a valid distribution."""


class ConfigError(CempackError):
    """A configuration file or option that is invalid."""


class JammingError(CempackError):
    """The random placement could not place every requested sphere."""
