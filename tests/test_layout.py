"""The layout of issue 24 (docs/architecture.md): folders by stage, one pack-label-measure
path, algorithm options through the registry, interfaces that hold no kernels, old module
names kept as deprecated aliases."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cempack.errors import CempackError

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "cempack"
MATERIAL = (ROOT / "examples" / "materials" / "quartz_flour_w3.toml").resolve()


# ---------------------------------------------------------------------- a plug-in algorithm
PLUGIN = '''
"""A packing algorithm from outside cempack: spheres on a simple cubic lattice whose
spacing is a declared option."""
import numpy as np

from cempack.simulation.packing import Option, Packing, register_algorithm


def lattice(radii, box_edge, *, boundary, seed, on_jam, threads, progress, spread=1.0):
    r = np.asarray(radii, dtype=float)
    a = 2.0 * float(r.max()) * spread
    m = int(box_edge // a)
    idx = np.arange(r.size)
    cells = np.stack([idx % m, (idx // m) % m, idx // m**2], axis=1)
    pos = (cells + 0.5) * (box_edge / m)
    return Packing(pos, r, idx.astype(np.int64), box_edge, boundary, None, seed, r.size,
                   stats={"algorithm": "plugin-lattice", "spread": spread})


register_algorithm(
    "plugin-lattice",
    lattice,
    options=(Option("spread", "float", minimum=1.0, description="lattice / diameter"),),
    description="spheres on a cubic lattice (a plug-in)",
)
'''


@pytest.fixture
def plugin_path(tmp_path):
    """A package installed the way pip would leave it: a module and a dist-info folder whose
    entry_points.txt names it in the ``cempack.algorithms`` group. Nothing in cempack
    changes."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "cempack_plugin_lattice.py").write_text(PLUGIN)
    info = site / "cempack_plugin_lattice-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: cempack-plugin-lattice\nVersion: 0.1\n"
    )
    (info / "entry_points.txt").write_text(
        "[cempack.algorithms]\nplugin-lattice = cempack_plugin_lattice\n"
    )
    return site


def _config(tmp_path, options: str) -> Path:
    cfg = tmp_path / "lattice.toml"
    cfg.write_text(
        "[pack]\npacking_density = 0.05\nd_min = 20.0\nd_max = 60.0\nbox_edge = 400.0\n"
        f'algorithm = "plugin-lattice"\n{options}\n'
        f'[mix]\nname = "toy"\n[[mix.components]]\nmaterial = "{MATERIAL.as_posix()}"\n'
        "fraction = 1.0\n"
    )
    return cfg


def _cempack(site: Path, *args) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(site))
    return subprocess.run(
        [sys.executable, "-m", "cempack", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )


def test_a_plugin_algorithm_with_an_option_packs_from_a_config(plugin_path, tmp_path):
    from cempack.simulation.packing import verify_packing

    cfg = _config(tmp_path, "[pack.options]\nspread = 1.2\n")
    out = tmp_path / "out"
    r = _cempack(plugin_path, "pack", cfg, "--out", out, "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["algorithm"] == "plugin-lattice"
    assert summary["attempts"]["spread"] == 1.2  # the option reached the function
    assert summary["config"]["pack"]["options"] == {"spread": 1.2}
    assert summary["n_placed"] == summary["n_requested"]
    import pyarrow.parquet as pq

    t = pq.read_table(out / "particles.parquet")
    pos = np.stack([t.column(c).to_numpy() for c in "xyz"], axis=1)
    rad = t.column("r").to_numpy()
    assert verify_packing(pos, rad, 400.0).ok
    # the lattice constant is what the option says: nearest centres 2 r_max x spread apart
    # (the box edge divided into whole cells)
    m = int(400.0 // (2 * rad.max() * 1.2))
    assert np.isclose(np.diff(np.unique(np.round(pos[:, 0], 9))[:2])[0], 400.0 / m)


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ("[pack.options]\nspread = 0.5\n", "'spread'"),
        ('[pack.options]\nspread = "wide"\n', "'spread'"),
        ("[pack.options]\nwobble = 2.0\n", "'wobble'"),
        ("max_steps = 10\n", "'max_steps'"),
    ],
)
def test_a_plugin_option_is_checked_against_its_declaration(plugin_path, tmp_path, options, needle):
    cfg = _config(tmp_path, options)
    r = _cempack(plugin_path, "pack", cfg, "--out", tmp_path / "out")
    assert r.returncode == 2
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out" / "summary.json").exists()


def test_without_the_plugin_the_algorithm_is_unknown(tmp_path):
    cfg = _config(tmp_path, "")
    r = _cempack(tmp_path, "pack", cfg, "--out", tmp_path / "out")
    assert r.returncode == 2 and "plugin-lattice" in r.stderr and "Traceback" not in r.stderr


# ---------------------------------------------------------------------- options and costs
def test_built_in_options_are_declared_with_kinds():
    from cempack.simulation.packing import get_algorithm

    rsa = get_algorithm("rsa")
    assert rsa.check_options({"resolution": 1.0, "max_attempts": None}) == {"resolution": 1.0}
    for bad in ({"resolution": 0.0}, {"max_attempts": 1.5}, {"tracking": 1}, {"chunk": True}):
        with pytest.raises(CempackError, match=f"'{next(iter(bad))}'"):
            rsa.check_options(bad)
    assert set(get_algorithm("auto").options) == {
        "resolution",
        "max_attempts",
        "tracking",
        "max_steps",
    }


def test_each_algorithm_declares_its_cost():
    from cempack.simulation.packing import algorithms
    from cempack.simulation.packing.rsa import MAX_GRID_AXIS

    costs = {name: algorithms()[name].cost for name in ("rsa", "dense", "auto")}
    # the per-particle part grows linearly (in one box the voxel grid stays the same); with
    # no geometry the voxel grid is at least MAX_GRID_AXIS^3 floats
    box = {"box_edge": 1000.0, "r_min": 1.5, "resolution": 1.0}
    for c in costs.values():
        assert c.bytes(2e6, **box) - c.bytes(1e6, **box) == pytest.approx(
            c.bytes_per_particle * 1e6
        )
        assert c.bytes(1) >= 4.0 * MAX_GRID_AXIS**3
    assert costs["rsa"].bytes(1e6) < costs["dense"].bytes(1e6)
    # an extra_bytes of the count alone (an algorithm registered from outside) still works
    from cempack.simulation.packing import Cost

    assert Cost(10.0, extra_bytes=lambda n: 5.0).bytes(3.0, **box) == 35.0


def test_pack_options_take_the_table_keys_once():
    from cempack.simulation import PackOptions

    o = PackOptions.from_dict({"packing_density": 0.6, "resolution": 1.0, "mix": "m.toml"})
    assert o.options == {"resolution": 1.0}
    back = PackOptions.from_dict(o.to_dict())
    assert back == o
    with pytest.raises(CempackError, match="given twice"):
        PackOptions.from_dict(
            {"packing_density": 0.6, "resolution": 1.0, "options": {"resolution": 2.0}}
        )
    with pytest.raises(CempackError, match="seed"):
        PackOptions(0.6, seed=-1)


def test_one_simulation_equals_the_stages_composed_by_hand():
    """simulate() against the stages called one by one (population, placement, labels,
    spacing), with the seed streams documented in PackOptions."""
    from cempack.simulation import MeasureOptions, PackOptions, simulate
    from cempack.simulation.packing import pack_spheres
    from cempack.simulation.population import assign_labels, build_population
    from cempack.simulation.spacing import knn_spacing
    from cempack.workflows.paper import paper_mix, paper_pastes

    paste = paper_pastes()[0]
    mix = paper_mix(paste)
    opts = PackOptions(paste.pd_exp, box_edge=150.0, d_max=75.0, seed=5)
    sim = simulate(mix, opts, MeasureOptions(k=12))
    seeds = np.random.SeedSequence(5).spawn(3)
    pop = build_population(
        mix, paste.pd_exp, box_edge=150.0, d_max=75.0, seed=int(seeds[1].generate_state(1)[0])
    )
    pk = pack_spheres(pop.radii, pop.box_edge, seed=int(seeds[0].generate_state(1)[0]))
    mat = assign_labels(
        pop.class_index[pk.index], pop.counts, seed=int(seeds[2].generate_state(1)[0])
    )
    assert np.array_equal(sim.packing.positions, pk.positions)
    assert np.array_equal(sim.material, mat)
    pc = pop.is_pc[mat]
    sp = knn_spacing(pk.positions[pc], 12, box_edge=150.0, radii=pk.radii[pc])
    assert sim.spacing.mean == sp.mean and sim.spacing.std == sp.std


def test_a_jammed_packing_is_measured_only_when_asked(tmp_path):
    from cempack.errors import JammingError
    from cempack.simulation import MeasureOptions, PackOptions, simulate
    from cempack.workflows.paper import paper_mix, paper_pastes

    paste = paper_pastes()[0]
    mix = paper_mix(paste)
    # far above what random placement reaches: it jams and stops
    opts = PackOptions(
        0.80, box_edge=120.0, d_max=60.0, on_jam="stop", options={"max_attempts": 50}
    )
    skipped = simulate(mix, opts, MeasureOptions(k=5))
    assert skipped.packing.jammed and skipped.spacing is None
    measured = simulate(mix, opts, MeasureOptions(k=5, jammed="measure"))
    assert measured.spacing is not None
    assert measured.summary()["spacing"]["from_jammed_packing"] is True
    with pytest.raises(JammingError, match="incomplete packing"):
        simulate(mix, opts, MeasureOptions(k=5, jammed="raise"))


# ---------------------------------------------------------------------- the layout itself
STAGES = ("psd", "mix", "simulation", "strength", "workflows", "interfaces")


def test_the_top_level_holds_the_stages_and_a_few_shared_modules():
    mods = sorted(p.stem for p in SRC.glob("*.py"))
    assert mods == [
        "__init__",
        "__main__",
        "_compat",
        "_dask",
        "_defaults",
        "_docs",
        "_files",
        "_lazy",
        "_version",
        "config",
        "errors",
        "io",
        "limits",
    ]
    for stage in STAGES:
        assert (SRC / stage / "__init__.py").is_file(), stage


def _imports(path: Path) -> set[str]:
    """Absolute names of the cempack modules a file imports (relative ones resolved)."""
    rel = path.relative_to(SRC.parent).with_suffix("")
    pkg = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = pkg[: len(pkg) - node.level + 1] if node.level else []
            name = ".".join(base + ([node.module] if node.module else []))
            out |= {name} | {f"{name}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return {n for n in out if n.startswith("cempack")}


def test_the_interfaces_import_no_numba_kernel_module():
    kernels = {
        ".".join(p.relative_to(SRC.parent).with_suffix("").parts) for p in SRC.rglob("_*kernels.py")
    } | {"cempack.simulation.packing._primitives", "cempack.simulation.packing._locality"}
    assert len(kernels) >= 5
    offenders = {
        str(p.relative_to(ROOT)): sorted(_imports(p) & kernels)
        for p in (SRC / "interfaces").rglob("*.py")
        if _imports(p) & kernels
    }
    assert offenders == {}


def test_the_kernel_finder_sees_a_kernel_import(tmp_path):
    f = SRC / "interfaces" / "_probe_for_the_test.py"
    try:
        f.write_text("from ..simulation.packing import _rsa_kernels\n")
        assert "cempack.simulation.packing._rsa_kernels" in _imports(f)
    finally:
        f.unlink()


def test_no_interface_module_composes_the_stages():
    """The stage functions are called by simulate() only: no module of the interfaces or
    workflows calls the population, placement or labelling itself."""
    stage_calls = ("build_population(", "assign_labels(", "pack_spheres(", "knn_spacing(")
    offenders = [
        f"{p.relative_to(ROOT)}: {c}"
        for folder in ("interfaces", "workflows")
        for p in (SRC / folder).rglob("*.py")
        for c in stage_calls
        if c in p.read_text()
    ]
    assert offenders == []


def test_no_module_is_longer_than_700_lines():
    long = {
        str(p.relative_to(ROOT)): n
        for p in SRC.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > 700
    }
    assert long == {}


def test_no_function_outside_the_kernels_is_longer_than_120_lines():
    long = {}
    for p in SRC.rglob("*.py"):
        for n in ast.walk(ast.parse(p.read_text())):
            if not isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            kernel = any("jit" in ast.unparse(d) for d in n.decorator_list)
            if not kernel and n.end_lineno - n.lineno + 1 > 120:
                long[f"{p.relative_to(ROOT)}:{n.name}"] = n.end_lineno - n.lineno + 1
    assert long == {}


def test_no_kernel_takes_more_than_12_parameters():
    """Kernel state travels in named bundles (docs/architecture.md), not long argument
    lists."""
    wide = {}
    for p in SRC.rglob("*.py"):
        for n in ast.walk(ast.parse(p.read_text())):
            if isinstance(n, ast.FunctionDef) and any(
                "jit" in ast.unparse(d) for d in n.decorator_list
            ):
                if len(n.args.args) > 12:
                    wide[f"{p.relative_to(ROOT)}:{n.name}"] = len(n.args.args)
    assert wide == {}


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("cempack.packing", "cempack.simulation.packing"),
        ("cempack.packing.rsa", "cempack.simulation.packing.rsa"),
        ("cempack.pipeline", "cempack.workflows.pipeline"),
        ("cempack.materials", "cempack.mix.materials"),
        ("cempack.psd_formats", "cempack.psd.formats"),
        ("cempack.cli", "cempack.interfaces.cli"),
    ],
)
def test_an_old_module_name_still_imports_with_a_deprecation_warning(old, new):
    code = textwrap.dedent(
        f"""
        import importlib, warnings
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            a = importlib.import_module({old!r})
        b = importlib.import_module({new!r})
        print(a is b, any({new!r} in str(x.message) for x in w))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split() == ["True", "True"]


# ---------------------------------------------------------------------- the command line
def _commands():
    import typer.main

    from cempack.interfaces.cli import app

    root = typer.main.get_command(app)
    for name, cmd in root.commands.items():
        if hasattr(cmd, "commands"):
            for sub, c in cmd.commands.items():
                yield (name, sub), c
        else:
            yield (name,), cmd


def test_the_cli_is_one_module_per_group_of_commands():
    from cempack.interfaces import cli

    where = {path: cmd.callback.__module__ for path, cmd in _commands()}
    assert len(where) >= 16
    assert set(where.values()) <= {
        f"{cli.__name__}.{m}" for m in ("materials", "design", "concrete", "simulate", "study")
    }


def test_every_bracketed_word_of_a_help_text_is_shown():
    """rich markup once ate "[pack]" and "[mix]" from help texts ("Packing TOML file ( and a
    mix)"): every bracketed word of every command's and option's help must reach the
    screen."""
    import re

    from typer.testing import CliRunner

    from cempack.interfaces.cli import app

    runner = CliRunner()
    checked = 0
    for path, cmd in _commands():
        texts = [cmd.help or ""] + [getattr(p, "help", None) or "" for p in cmd.params]
        words = {w for t in texts for w in re.findall(r"\[[A-Za-z_.]+\]", t)}
        if not words:
            continue
        res = runner.invoke(app, [*path, "--help"], terminal_width=200, env={"COLUMNS": "200"})
        assert res.exit_code == 0, res.output
        shown = " ".join(res.output.split())
        for w in words:
            assert w in shown, f"cempack {' '.join(path)} --help drops {w}"
            checked += 1
    assert checked >= 5


def test_the_interfaces_keep_no_module_level_state():
    """No ``global`` rebinding in the interfaces: the app's project lives on the server's
    app state (pages.mount), not in a module variable."""
    offenders = [
        str(p.relative_to(ROOT))
        for p in (SRC / "interfaces").rglob("*.py")
        if any(isinstance(n, ast.Global) for n in ast.walk(ast.parse(p.read_text())))
    ]
    assert offenders == []


def test_the_web_app_is_one_module_per_page():
    pytest.importorskip("nicegui")
    from cempack.interfaces.app.pages import PAGES

    folder = SRC / "interfaces" / "app" / "pages"
    texts = {p.stem: p.read_text() for p in folder.glob("*.py")}
    for path, _title, _what in PAGES:
        owners = [m for m, t in texts.items() if f'@ui.page("{path}")' in t]
        assert len(owners) == 1, (path, owners)


def test_a_shared_parameter_fills_its_docstrings_as_numpydoc_reads_them():
    """cempack._docs writes a parameter shared by several functions once; the filled-in
    docstrings must read as if written out (names, types, descriptions, indentation)."""
    from numpydoc.docscrape import NumpyDocString

    from cempack._docs import PARAMETERS, shared
    from cempack.mix.cpm import cpm, packing_density

    for fn in (cpm, packing_density):
        doc = NumpyDocString(fn.__doc__)
        got = {p.name: (p.type, " ".join(p.desc)) for p in doc["Parameters"]}
        assert got["beta"] == ("array_like", "Residual packing densities of the classes (0..1).")
        assert got["K"] == ("float", "Compaction index (docs/cpm.md; 9 in the paper).")
        assert "%(" not in fn.__doc__

    def f(x):
        """Doc.

        Parameters
        ----------
        %(no_such_entry)s
        """

    with pytest.raises(KeyError, match="no_such_entry"):
        shared(f)
    assert all(not v.startswith(" ") for v in PARAMETERS.values())
