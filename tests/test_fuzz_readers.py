"""Every reader and config loader, fed random bytes, random TOML and random CSV: it returns a
result or raises CempackError (one sentence naming the file or field), never another
exception (hypothesis)."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cempack.config import load_toml
from cempack.errors import CempackError
from cempack.io import (
    load_material,
    load_mix,
    load_optimize,
    load_pack_config,
    load_run_config,
    read_particles,
    read_table,
)
from cempack.mix.compaction import read_compaction
from cempack.psd import read_psd
from cempack.psd.formats import read_instrument
from cempack.strength.efficiency import load_optimize_pc
from cempack.workflows.pipeline import spacing_of_files
from cempack.workflows.sweep import load_sweep

from .conftest import EXAMPLES

TOML_LOADERS = [
    load_toml,
    load_material,
    load_mix,
    load_optimize,
    load_pack_config,
    load_run_config,
    load_sweep,
    load_optimize_pc,
]
TABLE_READERS = [read_psd, read_instrument, read_table, read_compaction, read_particles]
SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

# keys the loaders know, so that random documents get past the first check now and then
KEYS = [
    "pack", "mix", "material", "psd", "packing", "components", "sweep", "optimize",
    "optimize_pc", "spacing", "name", "density", "role", "fraction", "packing_density",
    "d_min", "d_max", "box_edge", "boundary", "resolution", "seed", "seeds", "on_jam",
    "algorithm", "model", "x_prime", "n", "d_lo", "d_hi", "points", "file", "configs", "k",
    "measured", "K", "materials", "step", "sizes_um", "passing", "cement", "walls", "rrsb",
]  # fmt: skip
scalars = st.one_of(
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from(["cement", "inert", "walls", "periodic", "rrsb", "rsa", "../x.toml", ""]),
)
toml_docs = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=6), inner, max_size=5),
    ),
    max_leaves=25,
).filter(lambda d: isinstance(d, dict))


def _write(data: bytes, suffix: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix="cempack-fuzz-"))
    p = d / f"input{suffix}"
    p.write_bytes(data)
    return p


def _only_cempack_errors(fn, path: Path) -> None:
    try:
        fn(path)
    except CempackError as exc:
        assert str(exc).strip(), "an error must say what is wrong"


@SETTINGS
@given(data=st.binary(max_size=600))
def test_random_bytes_into_every_toml_loader(data):
    p = _write(data, ".toml")
    for fn in TOML_LOADERS:
        _only_cempack_errors(fn, p)


@SETTINGS
@given(doc=toml_docs)
def test_random_toml_into_every_toml_loader(doc):
    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):  # NaN in an array and the like: not TOML tomli-w writes
        return
    p = _write(text.encode(), ".toml")
    for fn in TOML_LOADERS:
        _only_cempack_errors(fn, p)


cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-5, 200).map(str),
    st.sampled_from(["", "um", "%", "Size [um]", "x", "y", "z", "r", "is_pc", "1,5", "-", "nan"]),
    st.text(max_size=6),
)
csv_text = st.builds(
    lambda rows, sep, header: (
        (header + "\n" if header else "") + "\n".join(sep.join(r) for r in rows)
    ),
    st.lists(st.lists(cells, min_size=1, max_size=5), max_size=12),
    st.sampled_from([",", ";", "\t", " "]),
    st.sampled_from(
        ["", "# export", "size,passing", "x,y,z,r,is_pc", "pressure_mpa,volume_solids,volume_water"]
    ),
)


@SETTINGS
@given(data=st.binary(max_size=600))
def test_random_bytes_into_every_table_reader(data):
    for suffix in (".csv", ".parquet"):
        p = _write(data, suffix)
        for fn in TABLE_READERS:
            _only_cempack_errors(fn, p)


@SETTINGS
@given(text=csv_text, encoding=st.sampled_from(["utf-8", "utf-8-sig", "cp1252", "utf-16"]))
def test_random_csv_into_every_table_reader(text, encoding):
    try:
        data = text.encode(encoding)
    except UnicodeEncodeError:
        return
    p = _write(data, ".csv")
    for fn in TABLE_READERS:
        _only_cempack_errors(fn, p)


@SETTINGS
@given(data=st.one_of(st.binary(max_size=300), toml_docs.map(lambda d: json.dumps(d).encode())))
def test_random_summary_json_beside_real_particles(data, tmp_path_factory):
    # a real packing folder whose summary.json is replaced by random bytes or random JSON
    base = _packed_folder(tmp_path_factory)
    folder = Path(tempfile.mkdtemp(prefix="cempack-fuzz-"))
    (folder / "particles.parquet").write_bytes((base / "particles.parquet").read_bytes())
    (folder / "summary.json").write_bytes(data)
    _only_cempack_errors(lambda f: spacing_of_files(f, k=3), folder)


_PACKED: list[Path] = []


def _packed_folder(tmp_path_factory) -> Path:
    if not _PACKED:
        from cempack.io import load_pack_config
        from cempack.workflows.pipeline import pack_options, run_pack, write_pack_outputs

        spec, mix, _ = load_pack_config(EXAMPLES / "paper" / "M_C28_0.60.toml")
        opts = pack_options(spec)
        opts.update(box_edge=100.0, d_max=50.0)
        out = tmp_path_factory.mktemp("packed")
        write_pack_outputs(run_pack(mix, **opts), out)
        _PACKED.append(out)
    return _PACKED[0]
