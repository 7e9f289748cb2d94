"""Interfaces: thin layers over the library, holding no computation of their own.

* :mod:`~cempack.interfaces.cli` - the ``cempack`` command line.
* :mod:`~cempack.interfaces.app` - the browser app (``cempack serve``).
* :mod:`~cempack.interfaces.plots` - every figure (matplotlib, imported when a figure is made).
"""
