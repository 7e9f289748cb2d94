"""Configuration files (TOML) and tables (CSV): loading and validation.

Files are validated with pydantic models that forbid unknown keys, so a typo is an error, and
every error is turned into one sentence naming the file, the field and the value
(:class:`cempack.errors.ConfigError`). Relative paths in a file are relative to that file.

Material file (``examples/materials/*.toml``)::

    [material]
    name = "CEM I 52.5 R"
    density = 3.22          # g/cm3
    role = "cement"         # or "inert"
    [material.packing]
    measured = 0.56         # measured packing density ...
    K = 6.7                 # ... and the compaction index of its test (or: beta = 0.6)
    [material.psd]
    model = "rrsb"          # or: file = "cement.csv" (+ reader options), or sizes/passing
    x_prime = 11.0
    n = 1.0
    d_lo = 0.1
    d_hi = 100.0

Mix file (``examples/mixes/*.toml``)::

    [mix]
    name = "M_C28"
    K = 9.0
    [[mix.components]]
    material = "../materials/cem_i_52_5_r.toml"
    fraction = 0.28
"""

from __future__ import annotations

import csv
import difflib
import json
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import CempackError, ConfigError
from .materials import CLASSES_PER_DECADE, Material, Mix
from .psd import PSD, from_lognormal, from_rrsb, read_psd

__all__ = [
    "load_toml",
    "load_material",
    "load_mix",
    "load_optimize",
    "load_pack_config",
    "read_table",
    "write_json",
    "format_validation_error",
]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]


class PSDSpec(_Strict):
    """Where a material's PSD comes from: a model, a file, or inline values."""

    model: Literal["rrsb", "lognormal"] | None = None
    x_prime: Positive | None = None
    n: Positive | None = None
    d50: Positive | None = None
    sigma: Positive | None = None
    d_lo: Positive | None = None
    d_hi: Positive | None = None
    points: Annotated[int, Field(ge=3, le=10000)] = 60
    file: str | None = None
    size_col: int | str = 0
    passing_col: int | str | None = None
    share_col: int | str | None = None
    unit: Literal["auto", "percent", "fraction"] = "auto"
    share_bound: Literal["upper", "lower"] = "upper"
    delimiter: str | None = None
    decimal: Literal[".", ","] = "."
    size_unit: Literal["um", "mm"] = "um"
    sizes: list[float] | None = None
    passing: list[float] | None = None

    @model_validator(mode="after")
    def _one_source(self) -> PSDSpec:
        sources = [self.model is not None, self.file is not None, self.sizes is not None]
        if sum(sources) != 1:
            raise ValueError("give exactly one of model, file or sizes/passing")
        if self.model == "rrsb" and (self.x_prime is None or self.n is None):
            raise ValueError("model 'rrsb' needs x_prime and n")
        if self.model == "lognormal" and (self.d50 is None or self.sigma is None):
            raise ValueError("model 'lognormal' needs d50 and sigma")
        if self.model and (self.d_lo is None or self.d_hi is None):
            raise ValueError("a model PSD needs its range d_lo and d_hi (um)")
        if self.sizes is not None and (
            self.passing is None or len(self.passing) != len(self.sizes)
        ):
            raise ValueError("inline sizes need a passing list of the same length")
        return self

    def build(self, base: Path, name: str) -> PSD:
        """Make the PSD (file paths relative to ``base``)."""
        if self.model == "rrsb":
            return from_rrsb(self.x_prime, self.n, self.d_lo, self.d_hi, self.points, name=name)
        if self.model == "lognormal":
            return from_lognormal(self.d50, self.sigma, self.d_lo, self.d_hi, self.points, name)
        if self.file is not None:
            opts = self.model_dump(
                include={
                    "size_col",
                    "passing_col",
                    "share_col",
                    "unit",
                    "share_bound",
                    "delimiter",
                    "decimal",
                    "size_unit",
                }
            )
            return read_psd(base / self.file, name=name, **opts)
        sizes = np.asarray(self.sizes, dtype=float)
        passing = np.asarray(self.passing, dtype=float)
        if self.size_unit == "mm":
            sizes = sizes * 1000
        unit = self.unit
        if unit == "auto":
            unit = "percent" if passing.max() > 1 + 1e-9 else "fraction"
        return PSD(sizes, passing / (100.0 if unit == "percent" else 1.0), name=name)


class PackingSpec(_Strict):
    """Packing data of a material: beta, or a measured packing density with its K."""

    beta: Annotated[float, Field(gt=0, lt=1)] | None = None
    measured: Annotated[float, Field(gt=0, lt=1)] | None = None
    K: Positive | None = None

    @model_validator(mode="after")
    def _either(self) -> PackingSpec:
        if (self.beta is None) == (self.measured is None):
            raise ValueError("give either beta or measured (with K)")
        if self.measured is not None and self.K is None:
            raise ValueError("a measured packing density needs the K of its test")
        return self


class MaterialSpec(_Strict):
    name: str = Field(min_length=1)
    density: Annotated[float, Field(gt=0.5, lt=25)]
    role: Literal["cement", "inert"]
    note: str = ""
    packing: PackingSpec
    psd: PSDSpec


class MaterialFile(_Strict):
    material: MaterialSpec


class ComponentSpec(_Strict):
    material: str
    fraction: Fraction


class MixSpec(_Strict):
    name: str = "mix"
    K: Positive = 9.0
    classes_per_decade: Annotated[int, Field(ge=1, le=100)] = CLASSES_PER_DECADE
    components: list[ComponentSpec] = Field(min_length=1)


class MixFile(_Strict):
    mix: MixSpec


class OptimizeMaterialSpec(_Strict):
    material: str
    min: Fraction = 0.0
    max: Fraction = 1.0
    fixed: Fraction | None = None

    @model_validator(mode="after")
    def _order(self) -> OptimizeMaterialSpec:
        if self.min > self.max:
            raise ValueError(f"min {self.min:g} is above max {self.max:g}")
        return self


class OptimizeSpec(_Strict):
    K: Positive = 9.0
    step: Annotated[float, Field(gt=0, le=0.5)] = 0.02
    top: Annotated[int, Field(ge=1)] = 10
    refine: bool = False
    classes_per_decade: Annotated[int, Field(ge=1, le=100)] = CLASSES_PER_DECADE
    materials: list[OptimizeMaterialSpec] = Field(min_length=2)


class OptimizeFile(_Strict):
    optimize: OptimizeSpec


def format_validation_error(exc: ValidationError, source: str) -> str:
    """One sentence for the first error of a pydantic validation: file, field, value."""
    errors = exc.errors()
    # a misspelt key shows up as an unknown field plus a missing one: report the cause
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        missing = [str(e["loc"][-1]) for e in errors if e["type"] == "missing"]
        close = difflib.get_close_matches(str(err["loc"][-1]), missing, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"{source}: unknown field {loc!r}{hint}"
    if err["type"] == "missing":
        return f"{source}: field {loc!r} is missing"
    value = err.get("input")
    shown = "" if isinstance(value, dict) else f" (got {value!r})"
    return f"{source}: field {loc!r}: {msg}{shown}"


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; errors name the file (and line for syntax errors)."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"no such file: {str(p)!r}") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {str(p)!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


def _validate(model: type[BaseModel], data: dict, source: str) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source)) from None


def material_from_spec(spec: MaterialSpec, base: Path) -> Material:
    """Build a :class:`Material` from a validated spec."""
    psd = spec.psd.build(base, spec.name)
    return Material(
        name=spec.name,
        density=spec.density,
        role=spec.role,
        psd=psd,
        beta=spec.packing.beta,
        packing_density=spec.packing.measured,
        packing_K=spec.packing.K,
        note=spec.note,
    )


def load_material(path: str | Path) -> Material:
    """Load a material TOML file (see the module docstring for the format)."""
    p = Path(path)
    spec = _validate(MaterialFile, load_toml(p), str(p)).material
    try:
        return material_from_spec(spec, p.parent)
    except CempackError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def resolve_material_path(ref: str, base: Path, field: str) -> Path:
    """A material reference: a path to a material TOML file, relative to ``base``."""
    cand = base / ref
    if not ref.endswith(".toml"):
        cand = base / f"{ref}.toml"
    if not cand.is_file():
        raise ConfigError(f"{field}: no material file {ref!r} (looked for {cand})")
    return cand


def load_mix(path: str | Path) -> tuple[Mix, float]:
    """Load a mix TOML file; returns the :class:`Mix` and its compaction index K."""
    p = Path(path)
    spec = _validate(MixFile, load_toml(p), str(p)).mix
    return mix_from_spec(spec, p.parent, str(p)), spec.K


def load_optimize(path: str | Path) -> tuple[OptimizeSpec, list[Material]]:
    """Load an optimisation TOML file: the spec and its materials (in order)."""
    p = Path(path)
    spec = _validate(OptimizeFile, load_toml(p), str(p)).optimize
    mats = [
        load_material(
            resolve_material_path(m.material, p.parent, f"{p}: optimize.materials[{i}].material")
        )
        for i, m in enumerate(spec.materials)
    ]
    return spec, mats


class PackSpec(_Strict):
    """The ``[pack]`` table of a packing config."""

    mix: str | None = None
    packing_density: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)]
    d_min: Positive = 6.0
    d_max: Positive | None = None
    box_edge: Positive | None = None
    boundary: Literal["walls", "periodic"] = "walls"
    resolution: Positive | None = None
    diameters: Literal["representative", "continuous"] = "representative"
    classes_per_decade: Annotated[int, Field(ge=1, le=100)] = 10
    seed: Annotated[int, Field(ge=0)] = 0
    on_jam: Literal["raise", "stop"] = "raise"
    max_attempts: Annotated[int, Field(ge=1)] | None = None
    algorithm: Literal["rsa", "dense", "auto"] = "rsa"
    max_steps: Annotated[int, Field(ge=1)] | None = None


class SpacingSpec(_Strict):
    """The ``[spacing]`` table: k-NN PC spacing options."""

    k: Annotated[int, Field(ge=1, le=10_000)] = 100
    surface: bool = False
    cross: bool = False


class PackFile(_Strict):
    pack: PackSpec
    mix: MixSpec | None = None
    spacing: SpacingSpec = SpacingSpec()

    @model_validator(mode="after")
    def _one_mix(self) -> PackFile:
        if (self.pack.mix is None) == (self.mix is None):
            raise ValueError("give the mix either as pack.mix = 'file.toml' or as a [mix] table")
        return self


def mix_from_spec(spec: MixSpec, base: Path, source: str) -> Mix:
    """Build a :class:`Mix` from a validated ``[mix]`` table (materials relative to base)."""
    mats = []
    for i, comp in enumerate(spec.components):
        mats.append(
            load_material(
                resolve_material_path(
                    comp.material, base, f"{source}: mix.components[{i}].material"
                )
            )
        )
    try:
        return Mix(mats, [c.fraction for c in spec.components], spec.name, spec.classes_per_decade)
    except CempackError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def load_pack_config(path: str | Path) -> tuple[PackSpec, Mix, dict[str, Any]]:
    """Load a packing config: the ``[pack]`` spec, the mix, and the raw TOML (for records)."""
    spec, mix, raw = load_run_config(path)
    return spec.pack, mix, raw


def load_run_config(path: str | Path) -> tuple[PackFile, Mix, dict[str, Any]]:
    """Load a run config: all its tables (pack, spacing), the mix, and the raw TOML."""
    p = Path(path)
    raw = load_toml(p)
    spec = _validate(PackFile, raw, str(p))
    if spec.mix is not None:
        mix = mix_from_spec(spec.mix, p.parent, str(p))
    else:
        mix, _ = load_mix(p.parent / spec.pack.mix)
    return spec, mix, raw


def read_table(path: str | Path) -> dict[str, list[str]]:
    """Read a CSV file with a header (``#`` lines skipped) into columns of strings."""
    p = Path(path)
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.DictReader(ln for ln in fh if not ln.startswith("#")))
    except OSError as exc:
        raise CempackError(f"cannot read {str(p)!r}: {exc.strerror}") from None
    if not rows:
        raise CempackError(f"{p}: no data rows")
    return {k: [r[k] for r in rows] for k in rows[0]}


def numeric_column(table: dict[str, list[str]], name: str, source: str) -> np.ndarray:
    """A column of :func:`read_table` as floats; errors name the column and row."""
    if name not in table:
        raise CempackError(f"{source}: no column {name!r}; columns are {list(table)}")
    out = []
    for i, v in enumerate(table[name], start=2):
        try:
            out.append(float(v))
        except (TypeError, ValueError):
            raise CempackError(f"{source}, row {i}: {name} {v!r} is not a number") from None
    return np.asarray(out)


def _default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def to_json(data: Any) -> str:
    """JSON text of results holding numpy values."""
    return json.dumps(data, indent=2, default=_default, allow_nan=True)


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON (numpy values converted); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(to_json(data) + "\n")
    return p


# ---------------------------------------------------------------------- particle files
def write_particles(
    path: str | Path,
    positions: np.ndarray,
    radii: np.ndarray,
    material: np.ndarray,
    material_names: list[str],
    is_pc: np.ndarray,
    metadata: dict[str, Any] | None = None,
) -> Path:
    """Write particles to Parquet: columns x, y, z, r (um), material, is_pc.

    ``material`` holds indices into ``material_names`` (stored dictionary-encoded).
    ``metadata`` is stored as JSON in the file's schema metadata under ``cempack``.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    mat = pa.DictionaryArray.from_arrays(
        pa.array(np.asarray(material, dtype=np.int32)), pa.array(material_names)
    )
    table = pa.table(
        {
            "x": positions[:, 0],
            "y": positions[:, 1],
            "z": positions[:, 2],
            "r": radii,
            "material": mat,
            "is_pc": np.asarray(is_pc, dtype=bool),
        }
    )
    if metadata is not None:
        table = table.replace_schema_metadata({"cempack": to_json(metadata)})
    pq.write_table(table, p)
    return p


def read_particles(path: str | Path) -> dict[str, Any]:
    """Read a particle file written by :func:`write_particles` (Parquet or CSV).

    Returns a dict with ``positions`` (N, 3), ``radii``, ``material`` (names), ``is_pc`` and
    ``metadata`` (the stored JSON, if any).
    """
    p = Path(path)
    if not p.is_file():
        raise CempackError(f"no particle file {str(p)!r}")
    if p.suffix == ".csv":
        table = read_table(p)
        pos = np.column_stack([numeric_column(table, c, str(p)) for c in ("x", "y", "z")])
        return {
            "positions": pos,
            "radii": numeric_column(table, "r", str(p)),
            "material": np.asarray(table.get("material", [""] * len(pos))),
            "is_pc": np.asarray([v.lower() in ("1", "true") for v in table["is_pc"]]),
            "metadata": {},
        }
    import pyarrow.parquet as pq

    try:
        t = pq.read_table(p)
    except Exception as exc:  # pyarrow raises several types for a bad file
        raise CempackError(f"{p}: not a readable Parquet particle file ({exc})") from None
    for c in ("x", "y", "z", "r", "is_pc"):
        if c not in t.column_names:
            raise CempackError(f"{p}: particle file lacks column {c!r}")
    meta = t.schema.metadata or {}
    return {
        "positions": np.column_stack([t[c].to_numpy() for c in ("x", "y", "z")]),
        "radii": t["r"].to_numpy(),
        "material": np.asarray(t["material"].to_pylist())
        if "material" in t.column_names
        else np.full(t.num_rows, ""),
        "is_pc": t["is_pc"].to_numpy(zero_copy_only=False),
        "metadata": json.loads(meta[b"cempack"]) if b"cempack" in meta else {},
    }


def write_particles_csv(path: str | Path, positions, radii, material_names_per_particle, is_pc):
    """Write particles as CSV (x, y, z, r, material, is_pc)."""
    p = Path(path)
    with p.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["x", "y", "z", "r", "material", "is_pc"])
        for (x, y, z), r, m, pc in zip(
            positions, radii, material_names_per_particle, is_pc, strict=True
        ):
            w.writerow([f"{x:.6f}", f"{y:.6f}", f"{z:.6f}", f"{r:.6f}", m, int(pc)])
    return p


def write_vtu(path: str | Path, positions, radii, material, is_pc) -> Path:
    """Write particles as a VTK unstructured grid of vertices (meshio) for ParaView.

    Point data: ``radius`` (um), ``diameter``, ``material`` (index) and ``is_pc`` (0/1). In
    ParaView: Glyph filter, glyph type Sphere, scale by ``diameter`` with scale factor 1
    (the sphere glyph has diameter 1), colour by ``is_pc``.
    """
    import meshio

    p = Path(path)
    n = len(radii)
    mesh = meshio.Mesh(
        points=np.asarray(positions, dtype=float),
        cells=[("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))],
        point_data={
            "radius": np.asarray(radii, dtype=float),
            "diameter": 2 * np.asarray(radii, dtype=float),
            "material": np.asarray(material, dtype=np.int32),
            "is_pc": np.asarray(is_pc, dtype=np.int8),
        },
    )
    meshio.write(p, mesh, binary=True)
    return p
