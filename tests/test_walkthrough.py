"""The README's "Your own mix" walkthrough, run as a user would: every `cempack` line of its
block through the installed entry point, in a fresh folder with the example exports."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys

from .conftest import ROOT


def _commands() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    block = text.split("<!-- walkthrough:", 1)[1].split("```", 2)[1]
    lines = [ln.split("#")[0].strip() for ln in block.splitlines()]
    return [shlex.split(ln) for ln in lines if ln.startswith("cempack ")]


def test_readme_walkthrough_runs_end_to_end(tmp_path):
    shutil.copytree(ROOT / "tests" / "data" / "instruments", tmp_path / "tests/data/instruments")
    shutil.copytree(ROOT / "examples" / "own_mix", tmp_path / "examples/own_mix")
    env = dict(os.environ, CEMPACK_MATERIALS=str(tmp_path / "own" / "materials"))
    cmds = _commands()
    assert len(cmds) >= 8 and cmds[-1][:2] == ["cempack", "spacing"]
    for cmd in cmds:
        r = subprocess.run(
            [sys.executable, "-m", "cempack", *cmd[1:]],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert r.returncode == 0, f"{' '.join(cmd)}\n{r.stdout}\n{r.stderr}"
    own = tmp_path / "own"
    assert len(list((own / "materials").glob("*.toml"))) == 3
    assert (own / "batch.xlsx").stat().st_size > 0 and (own / "blend.png").is_file()
    mix = (own / "mix.toml").read_text()
    assert "cem_i_52_5_r_lot_7" in mix
    summary = json.loads((own / "packing" / "summary.json").read_text())
    assert summary["spacing"]["n_particles"] > 0 and summary["spacing"]["k"] == 20
    from openpyxl import load_workbook

    ws = load_workbook(own / "batch.xlsx").active
    assert ws["A3"].value == "CEM I 52.5 R lot 7" and ws["C3"].value > 0
