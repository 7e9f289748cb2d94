"""Hostile input and faults, through the command line as a person would meet them: every case
ends with one sentence and exit code 2 (never a traceback), or refuses before the work, and a
packing folder or sweep interrupted at the worst moment never yields wrong numbers."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from .conftest import EXAMPLES

MATERIALS = (EXAMPLES / "materials").resolve()


def small_config(tmp_path: Path, name: str = "small.toml", **pack: object) -> Path:
    """The paper paste M_C28_0.60 in a 120 um box (a few thousand particles)."""
    keys = {
        "packing_density": 0.6,
        "d_min": 6.0,
        "d_max": 60.0,
        "box_edge": 120.0,
        "boundary": "walls",
        "seed": 0,
        "on_jam": "stop",
    }
    keys.update(pack)
    lines = ["[pack]"] + [f"{k} = {json.dumps(v)}" for k, v in keys.items()]
    lines += [
        "[mix]",
        'name = "small"',
        "components = [",
        f'  {{ material = "{MATERIALS / "cem_i_52_5_r.toml"}", fraction = 0.28 }},',
        f'  {{ material = "{MATERIALS / "quartz_flour_w3.toml"}", fraction = 0.72 }},',
        "]",
    ]
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def one_sentence(code: int, err: str) -> str:
    assert code == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) >= 1 and lines[0].startswith("error:"), err
    return " ".join(ln.strip() for ln in lines)


# ---------------------------------------------------------------------- input files
@pytest.mark.parametrize("cmd", ["pack", "run", "cpm"])
def test_binary_config_is_one_sentence(run_cli, tmp_path, cmd):
    f = tmp_path / "bin.toml"
    f.write_bytes(b"\xff\xfe\x00[pack]\x89PNG\r\n")
    code, _, err = run_cli(cmd, f)
    msg = one_sentence(code, err)
    assert "bin.toml" in msg and "0xFF" in msg


def test_binary_and_endless_psd_files_are_refused(run_cli, tmp_path):
    f = tmp_path / "bin.csv"
    f.write_bytes(bytes(range(256)) * 4)
    msg = one_sentence(*run_cli("psd", f)[::2])
    assert "bin.csv" in msg
    msg = one_sentence(*run_cli("psd", "/dev/zero")[::2])
    assert "not a regular file" in msg
    msg = one_sentence(*run_cli("pack", "/dev/zero")[::2])
    assert "not a regular file" in msg


def test_too_large_input_file_is_refused(run_cli, tmp_path):
    from cempack.limits import MAX_INPUT_BYTES

    f = tmp_path / "huge.toml"
    with f.open("wb") as fh:
        fh.truncate(MAX_INPUT_BYTES + 1)
    msg = one_sentence(*run_cli("pack", f)[::2])
    assert "MiB" in msg and "huge.toml" in msg


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("packing_density", "0.6", "pack.packing_density"),
        ("resolution", True, "pack.resolution"),
        ("seed", -1, "pack.seed"),
        ("seed", 2**63, "pack.seed"),
        ("box_edge", -5.0, "pack.box_edge"),
    ],
)
def test_wrong_types_and_ranges_in_a_config_name_the_field(run_cli, tmp_path, key, value, field):
    cfg = small_config(tmp_path, **{key: value})
    msg = one_sentence(*run_cli("pack", cfg, "--out", tmp_path / "o")[::2])
    assert field in msg
    assert not (tmp_path / "o" / "summary.json").exists()


# ---------------------------------------------------------------------- options
@pytest.mark.parametrize(
    "args",
    [
        ["pack", "{cfg}", "--seed", "-1"],
        ["pack", "{cfg}", "--seed", str(2**64)],
        ["pack", "{cfg}", "--threads", "0"],
        ["run", "{cfg}", "--k", "0"],
        ["sweep", "{sweep}", "--workers", "0"],
        ["sweep", "{sweep}", "--workers", "-1"],
        ["paper", "--box", "-5", "--no-simulation"],
        ["paper", "--d-min", "0", "--no-simulation"],
        ["paper", "--d-min", "nan", "--no-simulation"],
        ["paper", "--d-min", "70", "--box", "120"],
    ],
)
def test_bad_options_are_refused_before_any_work(tmp_path, args):
    cfg = small_config(tmp_path)
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nconfigs = ["{cfg}"]\nseeds = [0]\n')
    argv = [a.format(cfg=cfg, sweep=sweep) for a in args]
    r = subprocess.run(
        [sys.executable, "-m", "cempack", *argv, "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "o" / "summary.json").exists()
    assert not (tmp_path / "o" / "results.parquet").exists()


def test_a_d_min_above_what_the_box_keeps_is_refused_before_the_study(run_cli, tmp_path):
    """Not from the population after the analytic part has run, but by the option itself."""
    code, _, err = run_cli("paper", "--d-min", "70", "--box", "120", "--out", tmp_path / "o")
    msg = one_sentence(code, err)
    assert "--d-min 70" in msg and "120 um box" in msg
    assert not (tmp_path / "o").exists()


def test_sweep_seed_beyond_64_bits_is_refused_when_loading(run_cli, tmp_path):
    cfg = small_config(tmp_path)
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nconfigs = ["{cfg}"]\nseeds = [{2**64}]\n')
    msg = one_sentence(
        *run_cli("sweep", sweep, "--out", tmp_path / "o", "--scheduler", "serial")[::2]
    )
    assert "sweep.seeds" in msg


@pytest.mark.parametrize("address", ["localhost:8786", "tcp://", "tcp://host:99999", "http://x:1"])
def test_malformed_scheduler_address_is_one_sentence(run_cli, tmp_path, address):
    cfg = small_config(tmp_path)
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nconfigs = ["{cfg}"]\nseeds = [0]\n')
    msg = one_sentence(
        *run_cli("sweep", sweep, "--out", tmp_path / "o", "--scheduler", address)[::2]
    )
    assert "tcp://HOST:PORT" in msg


def test_unreachable_scheduler_is_one_sentence(run_cli, tmp_path, monkeypatch):
    import cempack._dask

    monkeypatch.setattr(cempack._dask, "CONNECT_TIMEOUT_S", 2)
    cfg = small_config(tmp_path)
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'[sweep]\nconfigs = ["{cfg}"]\nseeds = [0]\n')
    code, _, err = run_cli(
        "sweep", sweep, "--out", tmp_path / "o", "--scheduler", "tcp://127.0.0.1:9"
    )
    msg = one_sentence(code, err)
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in msg


# ---------------------------------------------------------------------- output folders
@pytest.mark.parametrize("where", ["file", "under_file", "long_name"])
def test_unusable_output_folder_is_refused_before_packing(run_cli, tmp_path, where):
    cfg = small_config(tmp_path)
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    out = {
        "file": a_file,
        "under_file": a_file / "sub",
        "long_name": tmp_path / ("x" * 300),
    }[where]
    code, stdout, err = run_cli("pack", cfg, "--out", out)
    msg = one_sentence(code, err)
    assert "output folder" in msg
    assert "placing" not in stdout  # refused before the work


def test_json_errors_are_json_on_stdout(run_cli, tmp_path):
    code, out, _ = run_cli("pack", tmp_path / "missing.toml", "--json")
    assert code == 2
    assert "missing.toml" in json.loads(out)["error"]


# ---------------------------------------------------------------------- memory guard
def test_a_box_too_large_for_memory_is_refused_with_the_estimate(run_cli, tmp_path):
    cfg = small_config(tmp_path, box_edge=1e6, d_max=None)
    cfg.write_text(cfg.read_text().replace("d_max = null\n", ""))
    msg = one_sentence(*run_cli("pack", cfg, "--out", tmp_path / "o")[::2])
    assert "GB of memory" in msg and "particles" in msg
    # the budget is overridable, and the estimate counts what the population builds
    from cempack.io import load_pack_config
    from cempack.simulation.population import build_population, estimate_counts
    from cempack.workflows.pipeline import estimate_pack_bytes, pack_options, run_pack

    spec, mix, _ = load_pack_config(small_config(tmp_path, "ok.toml"))
    opts = pack_options(spec)
    n = estimate_counts(mix, 0.6, box_edge=120.0, d_min=6.0, d_max=60.0).sum()
    assert n == pytest.approx(build_population(mix, 0.6, box_edge=120.0, d_max=60.0).n, rel=0.01)
    need_gb = estimate_pack_bytes(n) / 1e9
    with pytest.raises(Exception, match="more than the"):
        run_pack(mix, **opts, max_memory_gb=need_gb / 2)
    assert run_pack(mix, **opts, max_memory_gb=need_gb * 2).packing.n > 0


# ---------------------------------------------------------------------- packing folders
@pytest.fixture
def packed(run_cli, tmp_path):
    cfg = small_config(tmp_path)
    out = tmp_path / "pk"
    code, _, err = run_cli("pack", cfg, "--out", out, "--csv", "--vtu")
    assert code == 0, err
    return cfg, out


def test_stale_csv_and_vtu_do_not_survive_a_new_packing(run_cli, packed):
    cfg, out = packed
    assert (out / "particles.csv").is_file() and (out / "particles.vtu").is_file()
    assert run_cli("pack", cfg, "--out", out, "--seed", "3")[0] == 0
    assert not (out / "particles.csv").exists() and not (out / "particles.vtu").exists()
    s = json.loads((out / "summary.json").read_text())
    assert s["files"] == ["particles.parquet"] and s["seed"] == 3


def test_particles_from_another_packing_are_refused(run_cli, packed, tmp_path):
    # what a pack killed between its two files left: new particles beside an old summary
    cfg, out = packed
    other = tmp_path / "other"
    assert run_cli("pack", cfg, "--out", other, "--seed", "5")[0] == 0
    (other / "particles.parquet").replace(out / "particles.parquet")
    msg = one_sentence(*run_cli("spacing", out)[::2])
    assert any(
        words in msg
        for words in ("not the packing summary.json describes", "does not match", "manifest")
    )


def test_a_pack_interrupted_before_its_summary_leaves_nothing_to_measure(run_cli, packed):
    cfg, out = packed
    (out / "summary.json").unlink()  # write_pack_outputs removes it first, writes it last
    msg = one_sentence(*run_cli("spacing", out)[::2])
    assert "no summary.json" in msg


@pytest.mark.parametrize(
    "damage",
    ["truncated", "not_object", "missing_key", "nan", "outside", "negative_r", "edited"],
)
def test_damaged_packing_folders_are_one_sentence(run_cli, packed, damage):
    _, out = packed
    s_path, p_path = out / "summary.json", out / "particles.parquet"
    text = s_path.read_text()
    t = pq.read_table(p_path)

    def put(col, values):
        i = t.column_names.index(col)
        pq.write_table(
            t.set_column(i, col, pa.array(values)).replace_schema_metadata(t.schema.metadata),
            p_path,
        )

    x = t["x"].to_numpy().copy()
    if damage == "truncated":
        s_path.write_text(text[: len(text) // 2])
    elif damage == "not_object":
        s_path.write_text("[1, 2, 3]")
    elif damage == "missing_key":
        d = json.loads(text)
        del d["box_edge_um"]
        s_path.write_text(json.dumps(d))
    elif damage == "nan":
        x[0] = math.nan
        put("x", x)
    elif damage == "outside":
        x[0] = 1e4
        put("x", x)
    elif damage == "negative_r":
        r = t["r"].to_numpy().copy()
        r[0] = -1.0
        put("r", r)
    elif damage == "edited":
        x[0] += 1e-9
        put("x", x)
    msg = one_sentence(*run_cli("spacing", out)[::2])
    assert str(out) in msg or "summary.json" in msg


def test_a_jammed_packing_is_measured_only_when_asked(run_cli, tmp_path):
    cfg = small_config(tmp_path, packing_density=0.95, resolution=4.0)  # jams
    out = tmp_path / "j"
    assert run_cli("pack", cfg, "--out", out)[0] == 0
    assert json.loads((out / "summary.json").read_text())["jammed"]
    msg = one_sentence(*run_cli("spacing", out, "--k", "5")[::2])
    assert "jammed" in msg and "--allow-jammed" in msg
    code, stdout, _ = run_cli("spacing", out, "--k", "5", "--allow-jammed", "--json")
    sp = json.loads(stdout)
    assert code == 0 and sp["from_jammed_packing"] is True
    # the histogram the web app draws holds every one of the n x k pooled distances
    h = sp["histogram"]
    assert sum(h["counts"]) == sp["n_particles"] * 5
    assert len(h["bin_edges_um"]) == len(h["counts"]) + 1


# ---------------------------------------------------------------------- presentation
def test_a_box_of_twice_d_max_warns_of_its_few_coarse_particles(run_cli, tmp_path):
    code, out, err = run_cli("pack", small_config(tmp_path), "--out", tmp_path / "o")
    assert code == 0
    assert "warning: finite size: the" in err and "coarsest size classes" in err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["finite_size"]["n_particles"] > 0 and s["warnings"]


def test_units_in_brackets_survive_the_table(run_cli):
    code, out, _ = run_cli(
        "psd", EXAMPLES / "psd" / "laser_export_example.csv", "--share-col", "1", "--decimal", ","
    )
    assert code == 0
    assert "[µm]" in out  # the micro sign, and markup does not eat the brackets


def test_plot_without_a_suffix_reports_the_file_written(run_cli, tmp_path):
    target = tmp_path / "curve"
    code, out, _ = run_cli(
        "psd",
        EXAMPLES / "psd" / "laser_export_example.csv",
        "--share-col",
        "1",
        "--decimal",
        ",",
        "--plot",
        target,
        "--json",
    )
    assert code == 0
    written = Path(json.loads(out)["plot"])
    assert written == tmp_path / "curve.png" and written.is_file()


# ---------------------------------------------------------------------- sweeps
def _sweep_file(tmp_path, cfg, seeds=(0, 1)):
    p = tmp_path / "sweep.toml"
    p.write_text(f'[sweep]\nconfigs = ["{cfg}"]\nseeds = {list(seeds)}\nk = 5\n')
    return p


def test_an_edited_config_is_not_taken_as_done(tmp_path):
    from cempack.workflows.sweep import load_sweep, run_sweep

    cfg = small_config(tmp_path, packing_density=0.6)
    spec, base = load_sweep(_sweep_file(tmp_path, cfg, seeds=(0,)))
    first = run_sweep(spec, base, tmp_path / "o", scheduler="serial")
    assert first.n_ok == 1
    assert (tmp_path / "o" / "results.csv").read_text().count("\n") == 2  # header + 1 row
    assert run_sweep(spec, base, tmp_path / "o", scheduler="serial").n_skipped == 1
    small_config(tmp_path, packing_density=0.3)  # same path, new content
    spec, base = load_sweep(_sweep_file(tmp_path, cfg, seeds=(0,)))
    again = run_sweep(spec, base, tmp_path / "o", scheduler="serial")
    assert again.n_skipped == 0 and again.n_run == 1
    rows = pq.read_table(again.results).to_pylist()
    assert [r["packing_density"] for r in rows] == [0.3]


def test_empty_or_foreign_task_files_count_as_not_done(tmp_path):
    from cempack.workflows.sweep import load_sweep, run_sweep, sweep_tasks

    cfg = small_config(tmp_path)
    spec, base = load_sweep(_sweep_file(tmp_path, cfg))
    tasks = sweep_tasks(spec, base)
    (tmp_path / "o" / "tasks").mkdir(parents=True)
    (tmp_path / "o" / "tasks" / f"{tasks[0]['task_id']}.json").write_text("")
    (tmp_path / "o" / "tasks" / f"{tasks[1]['task_id']}.json").write_text('{"task_id": "x"}')
    res = run_sweep(spec, base, tmp_path / "o", scheduler="serial")
    assert res.n_skipped == 0 and res.n_ok == 2


KILLER = """
import os, signal, sys
import cempack.io

real = os.replace
def replace(src, dst):
    if "tasks" in str(dst) and str(dst).endswith(".json"):
        os.kill(os.getpid(), signal.SIGKILL)  # the task file is written, not yet in place
    return real(src, dst)
cempack.io.os.replace = replace
from cempack.interfaces.cli import main
sys.argv = ["cempack", "sweep", sys.argv[1], "--out", sys.argv[2], "--scheduler", "serial"]
main()
"""


def test_a_sweep_killed_while_saving_a_task_resumes(tmp_path):
    cfg = small_config(tmp_path)
    sweep = _sweep_file(tmp_path, cfg)
    out = tmp_path / "o"
    killer = tmp_path / "killer.py"
    killer.write_text(textwrap.dedent(KILLER))
    r = subprocess.run(
        [sys.executable, str(killer), str(sweep), str(out)], capture_output=True, timeout=300
    )
    assert r.returncode == -9  # SIGKILL, mid-save
    leftovers = list((out / "tasks").iterdir())
    assert leftovers and all(p.name.startswith(".") for p in leftovers)  # only temporary files
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "cempack",
            "sweep",
            str(sweep),
            "--out",
            str(out),
            "--scheduler",
            "serial",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["n_ok"] == 2 and res["n_skipped"] == 0 and not res["missing"]
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert sorted(r["seed"] for r in rows) == [0, 1]
    assert all(np.isfinite(r["spacing_mean_um"]) for r in rows)


def test_serial_sweep_leaves_numba_threads_as_they_were(tmp_path):
    import numba

    from cempack.workflows.sweep import load_sweep, run_sweep

    before = numba.get_num_threads()
    spec, base = load_sweep(_sweep_file(tmp_path, small_config(tmp_path), seeds=(0,)))
    run_sweep(spec, base, tmp_path / "o", scheduler="serial")
    assert numba.get_num_threads() == before


def test_library_import_changes_no_environment():
    env = os.environ.copy()
    import cempack.workflows.sweep  # noqa: F401

    assert os.environ == env


@pytest.mark.parametrize("args", [["--seed", "-1"], ["--nope"], []])
def test_usage_errors_under_json_are_json_too(run_cli, tmp_path, args):
    cfg = [] if args == [] else [str(small_config(tmp_path))]
    code, out, _ = run_cli("pack", *cfg, *args, "--json")
    assert code == 2
    assert json.loads(out)["error"]


@pytest.mark.parametrize(
    "args",
    [
        ["optimize", str(EXAMPLES / "optimize" / "fillers_at_pc28.toml"), "--save-mix", "{d}"],
        [
            "batch",
            str(EXAMPLES / "mixes" / "pc28_five_materials.toml"),
            "--wc",
            "0.4",
            "--xlsx",
            "{d}",
        ],
        ["cpm", str(EXAMPLES / "mixes" / "pc28_five_materials.toml"), "--csv", "{d}"],
    ],
)
def test_an_output_file_that_is_a_folder_is_one_sentence(run_cli, tmp_path, args):
    msg = one_sentence(*run_cli(*[a.format(d=tmp_path) for a in args])[::2])
    assert "is a folder" in msg


def test_material_new_names_the_option_that_is_wrong(run_cli, tmp_path, monkeypatch):
    monkeypatch.setenv("CEMPACK_MATERIALS", str(tmp_path))
    f = Path(__file__).parent / "data" / "instruments" / "horiba_la960.txt"
    msg = one_sentence(
        *run_cli(
            "material",
            "new",
            f,
            "--name",
            "x",
            "--role",
            "cement",
            "--density",
            "31",
            "--beta",
            "0.6",
        )[::2]
    )
    assert "--density" in msg and "31" in msg
    assert list(tmp_path.iterdir()) == []  # nothing written
