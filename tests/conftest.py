"""Shared fixtures: the shipped example materials and a CLI runner."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


@pytest.fixture(scope="session")
def paper_materials():
    from cempack.paper import load_paper_materials

    return load_paper_materials()


@pytest.fixture
def run_cli(monkeypatch, capsys):
    """Run ``cempack ARGS`` in-process; returns (exit code, stdout, stderr)."""
    from cempack.cli import main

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
