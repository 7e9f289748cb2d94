"""The package's structure: no import cycles, no global side effects on import, the
packing seam open to algorithms from outside, nothing that points outside the repository."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cempack.errors import CempackError
from cempack.simulation.packing import (
    Packing,
    algorithms,
    pack_spheres,
    register_algorithm,
    verify_packing,
)

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "cempack"


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _import_graph() -> dict[str, set[str]]:
    """Every import of a cempack module by a cempack module, wherever in the file it stands
    (function-level imports included): ``from X import name`` counts as an import of X.name
    when that is a module, else of X."""
    files = {_module_name(p): p for p in SRC.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for mod, path in files.items():
        pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")
                    base = base[: len(base) - node.level + 1]
                    src = ".".join(base + ([node.module] if node.module else []))
                else:
                    src = node.module or ""
                targets = [
                    f"{src}.{a.name}" if f"{src}.{a.name}" in files else src for a in node.names
                ]
            else:
                continue
            edges |= {t for t in targets if t in files and t != mod}
        graph[mod] = edges
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n) :] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_import_graph_has_no_cycle():
    graph = _import_graph()
    assert len(graph) > 20 and "cempack.simulation.packing.rsa" in graph
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_import_loads_no_matplotlib_and_changes_no_thread_count():
    code = (
        "import sys, numba; n = numba.get_num_threads(); import cempack, cempack.interfaces.cli; "
        "import cempack.workflows.pipeline, cempack.workflows.paper, cempack.workflows.sweep; "
        "import cempack.interfaces.plots; "
        "print('matplotlib' in sys.modules, numba.get_num_threads() == n)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.split() == ["False", "True"]


def test_no_library_module_chooses_a_matplotlib_backend():
    offenders = [
        str(p.relative_to(ROOT))
        for p in SRC.rglob("*.py")
        if "cli" not in p.relative_to(SRC).parts and "matplotlib.use(" in p.read_text()
    ]
    assert offenders == []


def test_nothing_in_the_repository_points_outside_it():
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    bad = []
    for name in tracked:
        if not name.endswith((".py", ".md", ".toml", ".csv", ".cfg", ".txt")) and name not in (
            "Makefile",
            ".ci/run",
        ):
            continue
        text = (ROOT / name).read_text(errors="replace")
        shared = "sha" + "red"  # spelt in two so that this file does not match itself
        for needle in (
            f"../{shared}",
            f"{shared}/reference",
            "design" + ".md",
            "reference" + "/cpm",
        ):
            if needle in text:
                bad.append(f"{name}: {needle}")
    assert bad == []


# ---------------------------------------------------------------------- the packing seam
def _cubic_lattice(radii, box_edge, *, boundary, seed, on_jam, threads, progress, spacing=None):
    """A toy algorithm from outside the package: spheres on a simple cubic lattice."""
    r = np.asarray(radii, dtype=float)
    a = spacing if spacing is not None else 2 * float(r.max())
    m = int(box_edge // a)
    if m**3 < r.size:
        raise CempackError(f"{r.size} spheres do not fit on a {m}^3 lattice")
    idx = np.arange(r.size)
    cells = np.stack([idx % m, (idx // m) % m, idx // m**2], axis=1)
    pos = (cells + 0.5) * (box_edge / m)
    if progress is not None:
        progress(r.size, r.size)
    return Packing(pos, r, idx.astype(np.int64), box_edge, boundary, None, seed, r.size)


@pytest.fixture
def toy():
    name = "test-cubic-lattice"
    register_algorithm(name, _cubic_lattice, options=("spacing",), description="toy", replace=True)
    yield name


def test_an_algorithm_registered_from_outside_packs_through_the_seam(toy):
    assert toy in algorithms()
    p = pack_spheres(np.full(27, 1.0), 9.0, algorithm=toy, spacing=3.0)
    assert p.n == 27 and verify_packing(p.positions, p.radii, 9.0).ok
    with pytest.raises(CempackError, match="does not take the option 'resolution'"):
        pack_spheres(np.full(8, 1.0), 9.0, algorithm=toy, resolution=1.0)
    with pytest.raises(CempackError, match="on_jam must be one of 'raise', 'stop'"):
        pack_spheres(np.full(8, 1.0), 9.0, algorithm=toy, on_jam="defer")


def test_a_registered_algorithm_runs_from_a_config(toy, tmp_path):
    from cempack.workflows.pipeline import run_pack_config

    cfg = tmp_path / "toy.toml"
    mat = (ROOT / "examples" / "materials" / "quartz_flour_w3.toml").resolve()
    cfg.write_text(
        "[pack]\npacking_density = 0.05\nd_min = 20.0\nd_max = 60.0\nbox_edge = 400.0\n"
        f'algorithm = "{toy}"\n\n[mix]\nname = "toy"\n'
        f'[[mix.components]]\nmaterial = "{mat.as_posix()}"\nfraction = 1.0\n'
    )
    run = run_pack_config(cfg)
    assert run.packing.n == run.population.n
    assert verify_packing(run.packing.positions, run.packing.radii, 400.0).ok


@pytest.mark.parametrize(
    ("algorithm", "option", "value"),
    [("dense", "resolution", 1.0), ("dense", "max_attempts", 10), ("rsa", "max_steps", 10)],
)
def test_an_option_an_algorithm_cannot_honour_is_an_error(algorithm, option, value):
    with pytest.raises(CempackError, match=f"'{algorithm}' does not take the option '{option}'"):
        pack_spheres(np.full(8, 1.0), 9.0, algorithm=algorithm, **{option: value})


def test_an_unknown_algorithm_lists_the_registered_ones():
    with pytest.raises(CempackError, match="'rsa', 'dense', 'auto'"):
        pack_spheres([1.0], 9.0, algorithm="magic")


def test_the_configuration_reference_is_generated_from_the_schemas():
    from cempack.config import FILES, reference_markdown

    text = (ROOT / "docs" / "configuration.md").read_text()
    assert text == reference_markdown(), "run: python -m cempack.config > docs/configuration.md"
    for model in FILES.values():
        for name, info in model.model_fields.items():
            assert info.description, f"{model.__name__}.{name} has no description"
            assert f"| `{name}` |" in text


def test_a_config_error_quotes_the_fields_description(tmp_path):
    from cempack.errors import ConfigError
    from cempack.io import load_pack_config

    cfg = tmp_path / "bad.toml"
    cfg.write_text('[pack]\npacking_density = 1.5\nmix = "m.toml"\n')
    with pytest.raises(ConfigError, match=r"pack\.packing_density' \(solid volume fraction"):
        load_pack_config(cfg)


def test_the_command_line_starts_without_the_numerical_stack():
    # `cempack --help` and `--version` must not pay for numba, scipy or numpy (issue 16: start
    # in 0.3 s); checked in a fresh interpreter
    import subprocess
    import sys

    code = (
        "import sys, cempack.interfaces.cli; "
        "print(','.join(m for m in ('numba', 'scipy', 'numpy', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
    import cempack

    assert callable(cempack.pack_spheres) and "knn_spacing" in dir(cempack)  # lazily loaded
