"""Output folders as one unit (issue 25, item 7): ``pack``, ``run`` and ``paper`` SIGKILLed
at 20 random moments each into an existing output folder. Every time the folder holds the
old result or the new one, complete: every file its manifest lists, with the SHA-256 it
lists, and nothing else; never a mix, never nothing.

The check is this module's own (hashlib on the files), not the reader's."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from .test_hostile import small_config

KILLS = 20


def _cempack(*args) -> list[str]:
    return [sys.executable, "-m", "cempack", *map(str, args)]


def _complete(folder: Path) -> dict:
    """The manifest of ``folder`` if the folder is exactly what it lists, else an assertion
    error saying what is wrong."""
    m = folder / "manifest.json"
    assert m.is_file(), f"{folder}: no manifest (nothing, or a half-written result)"
    files = json.loads(m.read_text())["files"]
    present = {
        str(p.relative_to(folder))
        for p in folder.rglob("*")
        if p.is_file() and p.name != "manifest.json"
    }
    assert present == set(files), f"{folder}: files {sorted(present ^ set(files))} differ"
    for name, digest in files.items():
        assert hashlib.sha256((folder / name).read_bytes()).hexdigest() == digest, name
    return files


def _kill_at_random(cmd: list[str], folder: Path, which, rng, duration: float) -> list[str]:
    seen = []
    for _ in range(KILLS):
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.0, 1.1 * duration))
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        _complete(folder)
        seen.append(which(folder))
    return seen


def _timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


@pytest.mark.parametrize("command", ["pack", "run"])
def test_a_killed_pack_or_run_leaves_the_old_or_the_new_result(tmp_path, command):
    cfg = small_config(tmp_path)
    out = tmp_path / "out"
    extra = ["--k", "5"] if command == "run" else []
    subprocess.run(_cempack(command, cfg, "--out", out, "--seed", 0, *extra), check=True)
    old = _complete(out)
    new_cmd = _cempack(command, cfg, "--out", out, "--seed", 1, *extra)
    duration = _timed(new_cmd)
    new = _complete(out)
    assert old != new  # another packing, another content
    subprocess.run(_cempack(command, cfg, "--out", out, "--seed", 0, *extra), check=True)

    def which(folder: Path) -> int:
        return json.loads((folder / "summary.json").read_text())["seed"]

    seen = _kill_at_random(new_cmd, out, which, np.random.default_rng(7), duration)
    assert set(seen) <= {0, 1}
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")]
    assert len(leftovers) <= 1  # at most the staging folder of the last killed run


def test_a_killed_paper_study_leaves_the_old_or_the_new_study(tmp_path):
    out = tmp_path / "paper"
    base = ["paper", "--out", out, "--k", "10"]
    subprocess.run(_cempack(*base, "--box", 150), check=True, capture_output=True)
    _complete(out)
    new_cmd = _cempack(*base, "--box", 160)
    duration = _timed(new_cmd)
    subprocess.run(_cempack(*base, "--box", 150), check=True, capture_output=True)

    def which(folder: Path) -> float:
        return json.loads((folder / "paper.json").read_text())["box_edge_um"]

    seen = _kill_at_random(new_cmd, out, which, np.random.default_rng(11), duration)
    assert set(seen) <= {150.0, 160.0}
