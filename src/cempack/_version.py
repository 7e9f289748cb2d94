"""The version of cempack: the one place it is written (pyproject.toml reads it from here,
``[tool.setuptools.dynamic]``), so that reading it costs no search of the installed
distributions (``importlib.metadata`` took 60-80 ms of every start of the CLI)."""

__version__ = "0.1.0"
