"""The installed version of cempack (its own module, so that any module can read it without
importing the package's ``__init__``)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("cempack")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"
