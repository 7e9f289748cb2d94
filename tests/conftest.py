"""Shared fixtures: the shipped example materials, a CLI runner, and a machine with one CPU
free for the thread meter."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


@pytest.fixture(scope="session")
def paper_materials():
    from cempack.workflows.paper import load_paper_materials

    return load_paper_materials()


@pytest.fixture
def run_cli(monkeypatch, capsys):
    """Run ``cempack ARGS`` in-process; returns (exit code, stdout, stderr)."""
    from cempack.interfaces.cli import main

    def run(*args: str):
        monkeypatch.setattr(sys, "argv", ["cempack", *map(str, args)])
        code = 0
        try:
            main()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture
def one_free_cpu(monkeypatch):
    """Two CPUs of which the meter (:class:`cempack.limits.CpuMeter`) finds one free at every
    reading, read at every chance (between groups of the placement, between FIRE steps);
    skipped with fewer than two numba threads."""
    import numba

    import cempack.limits
    import cempack.simulation.packing.core as C

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads")

    class OneFree:
        def free_cpus(self, n):
            return 1

    monkeypatch.setattr(cempack.limits, "available_cpus", lambda: 2)
    monkeypatch.setattr(cempack.limits, "CpuMeter", OneFree)
    monkeypatch.setattr(C, "ADAPT_MIN_SPHERES", 1)
    monkeypatch.setattr(C, "RECHECK_S", 0.0)
