"""Workflows: the stages composed for a task, each writing a folder of results.

* :mod:`~cempack.workflows.pipeline` - ``cempack run``: one config, packed, measured, with
  figures.
* :mod:`~cempack.workflows.sweep` - many packings on Dask workers, resumable.
* :mod:`~cempack.workflows.paper` - the paper's seven pastes and the reproduction of its study;
  :mod:`~cempack.workflows.report` - its report.
"""
