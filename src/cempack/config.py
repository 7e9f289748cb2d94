"""Every TOML schema of cempack in one place, each field described.

Files are validated with pydantic models that forbid unknown keys, so a typo is an error, and
every error becomes one sentence naming the file, the field, what the field is and the value
(:class:`cempack.errors.ConfigError`). The descriptions are the reference of the file
formats too: docs/configuration.md is generated from them (:func:`reference_markdown`) and a
test keeps the two equal. Defaults are the library's own constants, never repeated here as
literals. Relative paths in a file are relative to that file.

Tables: a material file ``[material]`` (:class:`MaterialSpec`), a mix file ``[mix]``
(:class:`MixSpec`), an optimisation ``[optimize]`` (:class:`OptimizeSpec`), a packing or run
config ``[pack]`` + a mix + ``[spacing]`` (:class:`PackFile`), a sweep ``[sweep]``
(:class:`SweepSpec`) and a least-PC search ``[optimize_pc]`` (:class:`OptimizePCSpec`).
"""

from __future__ import annotations

import difflib
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from ._defaults import K_MAX, K_NEIGHBOURS
from ._docs import shared
from .errors import CempackError, ConfigError
from .mix.cpm import DEFAULT_K
from .mix.materials import CLASSES_PER_DECADE as CPM_CLASSES_PER_DECADE
from .simulation.population import D_MIN, DEFAULT_CLASSES_PER_DECADE

__all__ = [
    "Strict", "PSDSpec", "PackingSpec", "MaterialSpec", "MaterialFile", "ComponentSpec", "MixSpec",
    "MixFile", "OptimizeMaterialSpec", "OptimizeSpec", "OptimizeFile", "PackSpec", "SpacingSpec",
    "InclusionSpec", "PackFile", "SweepTask", "SweepSpec", "SweepFile", "OptimizePCSpec",
    "ContainerSpec", "ConcreteSpec", "ConcreteFile", "OptimizePCFile", "load_toml", "validate",
    "format_validation_error", "reference_markdown", "FILES"]  # fmt: skip


class Strict(BaseModel):
    """Base of every schema: unknown keys are errors, no type is coerced (``"0.6"`` is not a
    number, ``true`` is not a lattice spacing), validated values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]


def _k_value(v: Any) -> Any:
    """A compaction index given as a placing process ('vibration', ...) becomes its number."""
    if isinstance(v, str):
        from .mix.cpm import compaction_index_for

        try:
            return compaction_index_for(v)
        except CempackError as exc:
            raise ValueError(str(exc)) from None
    return v


#: A compaction index K: a positive number or a placing process (cempack.mix.cpm.COMPACTION_INDEX).
KValue = Annotated[Positive, BeforeValidator(_k_value)]
Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
OpenFraction = Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)]


def _d(text: str, default: Any = ..., **kw: Any) -> Any:
    """A field with its description."""
    return Field(default, description=text, **kw)


# ---------------------------------------------------------------------- materials and mixes
class PSDSpec(Strict):
    """``[material.psd]``: where a material's PSD comes from (a model, a file, or inline)."""

    model: Literal["rrsb", "lognormal"] | None = _d(
        "a model curve: 'rrsb' (x_prime, n) or 'lognormal' (d50, sigma), over d_lo..d_hi", None
    )
    x_prime: Positive | None = _d("RRSB position parameter x' (um), 63.2 % passing", None)
    n: Positive | None = _d("RRSB uniformity exponent n", None)
    d50: Positive | None = _d("log-normal median diameter (um)", None)
    sigma: Positive | None = _d("log-normal geometric standard deviation of ln d", None)
    d_lo: Positive | None = _d("smallest size of a model curve (um)", None)
    d_hi: Positive | None = _d("largest size of a model curve (um), 100 % passing", None)
    points: Annotated[int, Field(ge=3, le=10000)] = _d("points of a model curve", 60)
    file: str | None = _d(
        "a PSD file (CSV/TSV or an instrument export), relative to this file", None
    )
    format: str | None = _d(
        "layout of the file (a name of docs/psd_formats.md; 'auto' or not given: detected); "
        "the keys below are the flags of `cempack psd` and read the file the same way",
        None,
    )
    size_col: int | str | None = _d(
        "size column of the file: index from 0 or header name (--size-col)", None
    )
    passing_col: int | str | None = _d("cumulative passing column, index or name", None)
    share_col: int | str | None = _d("per-class volume share column, index or name", None)
    retained_col: int | str | None = _d("cumulative retained column, index or name", None)
    density_col: int | str | None = _d(
        "q3 density column, index or name (per log of size unless its header says per um)", None
    )
    unit: Literal["auto", "percent", "fraction"] = _d("unit of the passing or share values", "auto")
    share_bound: Literal["upper", "lower"] | None = _d(
        "which class bound a share row's size is (default: the layout's; a plain table: upper)",
        None,
    )
    delimiter: str | None = _d("column separator of the file (detected if not given)", None)
    decimal: Literal[".", ","] | None = _d("decimal mark of the file (detected if not given)", None)
    size_unit: Literal["um", "mm"] | None = _d(
        "unit of the sizes (a file: from its header if not given; inline: um)", None
    )
    sizes: list[float] | None = _d("inline sizes (um, or size_unit)", None)
    passing: list[float] | None = _d("inline cumulative passing, one per size", None)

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


class PackingSpec(Strict):
    """``[material.packing]``: the CPM's beta, or a measured packing density and its K."""

    beta: OpenFraction | None = _d("residual packing density beta of the CPM (0..1)", None)
    measured: OpenFraction | None = _d(
        "measured packing density of the material alone (0..1), with the K of its test", None
    )
    K: KValue | None = _d(
        "compaction index of the test that measured the density (a number or a process: "
        "'pouring', 'rodding', 'vibration', 'wet packing', 'vibration+compression')",
        None,
    )

    @model_validator(mode="after")
    def _either(self) -> PackingSpec:
        if (self.beta is None) == (self.measured is None):
            raise ValueError("give either beta or measured (with K)")
        if self.measured is not None and self.K is None:
            raise ValueError("a measured packing density needs the K of its test")
        return self


class MaterialSpec(Strict):
    """``[material]``: one granular raw material."""

    name: str = _d("name of the material", min_length=1)
    density: Annotated[float, Field(gt=0.5, lt=25)] = _d("particle density (g/cm3)")
    role: Literal[
        "cement", "inert", "slag", "fly_ash", "silica_fume", "limestone", "sand", "gravel"
    ] = _d(
        "'cement' (Portland cement, counted in the PC spacing), 'inert' filler, a "
        "supplementary material: 'slag', 'fly_ash', 'silica_fume', 'limestone', or an "
        "aggregate: 'sand', 'gravel' (density then the oven-dried particle density)"
    )
    k_value: Annotated[float, Field(ge=0, le=5, allow_inf_nan=False)] | None = _d(
        "k-value in the binder of the batch sheet (default by role: cement 1, slag 0.6, "
        "fly_ash 0.4, silica_fume 2, limestone and inert 0)",
        None,
    )
    note: str = _d("free text kept with the material", "")
    absorption: Annotated[float, Field(allow_inf_nan=False)] | None = _d(
        "aggregate: water absorption, % of the dry mass (EN 1097-6 WA24), 0..10", None
    )
    moisture: Annotated[float, Field(allow_inf_nan=False)] | None = _d(
        "aggregate: total moisture as batched, % of the dry mass (not given: SSD)", None
    )
    density_ssd: Positive | None = _d("aggregate: saturated surface-dry density (g/cm3)", None)
    shape: Literal["rounded", "crushed"] | None = _d(
        "aggregate: grain shape, for a default beta when [material.packing] is left out", None
    )
    type: str | None = _d("kind of material for default CO2 and price (docs/concrete.md)", None)
    co2: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = _d(
        "kg CO2-eq per tonne (A1-A3, e.g. from the EPD)", None
    )
    price: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = _d("price per tonne", None)
    co2_source: str = _d("where the CO2 factor comes from", "")
    packing: PackingSpec | None = _d(
        "packing data: [material.packing] (aggregates: or shape)", None
    )
    psd: PSDSpec = _d("particle size distribution: [material.psd]")

    @model_validator(mode="after")
    def _packing_or_shape(self) -> MaterialSpec:
        if self.packing is None and self.shape is None:
            raise ValueError("give [material.packing] (or, for an aggregate, its shape)")
        return self


class MaterialFile(Strict):
    """A material file."""

    material: MaterialSpec = _d("the material")


class ComponentSpec(Strict):
    """``[[mix.components]]``: one material of a mix."""

    material: str = _d(
        "material file, relative to this file ('.toml' may be left out), or the name of a file "
        "in the materials folder (CEMPACK_MATERIALS, `cempack material list`)"
    )
    fraction: Fraction = _d("solid volume fraction of the material in the mix (0..1)")


class MixSpec(Strict):
    """``[mix]``: a dry blend of materials."""

    name: str = _d("name of the mix", "mix")
    K: KValue = _d(
        "compaction index of the CPM, a number or a process (9: 'vibration+compression')",
        DEFAULT_K,
    )
    classes_per_decade: Annotated[int, Field(ge=1, le=100)] = _d(
        "CPM size classes per decade of size", CPM_CLASSES_PER_DECADE
    )
    components: list[ComponentSpec] = _d("the materials and their fractions", min_length=1)


class MixFile(Strict):
    """A mix file."""

    mix: MixSpec = _d("the mix")


class OptimizeMaterialSpec(Strict):
    """``[[optimize.materials]]``: a material of a blend search and its bounds."""

    material: str = _d(
        "material file, relative to this file, or the name of a file in the materials folder"
    )
    min: Fraction = _d("smallest fraction allowed (0..1)", 0.0)
    max: Fraction = _d("largest fraction allowed (0..1)", 1.0)
    fixed: Fraction | None = _d("a fixed fraction (e.g. the PC share)", None)

    @model_validator(mode="after")
    def _order(self) -> OptimizeMaterialSpec:
        if self.min > self.max:
            raise ValueError(f"min {self.min:g} is above max {self.max:g}")
        return self


class OptimizeSpec(Strict):
    """``[optimize]``: every blend on a simplex grid, ranked by CPM packing density."""

    K: KValue = _d("compaction index of the CPM, a number or a process", DEFAULT_K)
    step: Annotated[float, Field(gt=0, le=0.5)] = _d("grid step of the fractions", 0.02)
    top: Annotated[int, Field(ge=1)] = _d("blends to list", 10)
    refine: bool = _d("refine the best blend by SLSQP off the grid", False)
    classes_per_decade: Annotated[int, Field(ge=1, le=100)] = _d(
        "CPM size classes per decade of size", CPM_CLASSES_PER_DECADE
    )
    materials: list[OptimizeMaterialSpec] = _d("the materials of the blend", min_length=2)


class OptimizeFile(Strict):
    """An optimisation file."""

    optimize: OptimizeSpec = _d("the search")


# ---------------------------------------------------------------------- packing and spacing
class InclusionSpec(Strict):
    """``[[pack.inclusions]]``: an aggregate grain in place before the paste (a sphere)."""

    diameter: Positive = _d("diameter (um): at least the largest grain's")
    centre: Annotated[list[float], Field(min_length=3, max_length=3)] | None = _d(
        "centre x, y, z (um); default: the box centre (one inclusion only)", None
    )


class PackSpec(Strict):
    """``[pack]``: a packing of a mix (population, placement, labels)."""

    mix: str | None = _d("a mix file, relative to this file (or give a [mix] table)", None)
    packing_density: OpenFraction = _d("solid volume fraction of the paste to pack (0..1)")
    d_min: Positive = _d("PSDs cut below this size (um)", D_MIN)
    d_max: Positive | None = _d("PSDs cut above this size (um); default: their top", None)
    box_edge: Positive | None = _d("edge of the cubic container (um); default 2 x d_max", None)
    boundary: Literal["walls", "periodic"] = _d("'walls' (the paper) or 'periodic'", "walls")
    resolution: Positive | None = _d(
        "lattice spacing of the centres (um; the paper: 1); continuous if not given", None
    )
    diameters: Literal["representative", "continuous"] = _d(
        "class diameters ('representative', the paper) or drawn within each class",
        "representative",
    )
    classes_per_decade: Annotated[int, Field(ge=1, le=100)] = _d(
        "particle size classes per decade of the population", DEFAULT_CLASSES_PER_DECADE
    )
    seed: Annotated[int, Field(ge=0, lt=2**63)] = _d("seed of every random stream", 0)
    on_jam: Literal["raise", "stop"] = _d(
        "when not every particle fits: 'raise' an error, or 'stop' and keep what fits", "raise"
    )
    algorithm: str = _d(
        "packing algorithm: 'rsa' (the paper), 'dense', 'auto', or a registered one", "rsa"
    )
    max_attempts: Annotated[int, Field(ge=1)] | None = _d(
        "candidates for one sphere (rsa, auto); default: the algorithm's", None
    )
    max_steps: Annotated[int, Field(ge=1)] | None = _d(
        "FIRE steps allowed (dense, auto); default: the algorithm's", None
    )
    truncation: Literal["drop", "renormalize"] = _d(
        "the PSD share below d_min (and above d_max): 'drop' it (the packing holds PD x the "
        "share within the cuts) or 'renormalize' the cut PSD to 100 % (docs/placement.md)",
        "drop",
    )
    relax_sweeps: Annotated[int, Field(ge=0, le=100_000)] = _d(
        "hard-sphere Monte Carlo sweeps at fixed density after the packing (0: none; about "
        "500 bring a dense packing to hard-sphere structure, docs/dense.md)",
        0,
    )
    inclusions: list[InclusionSpec] = _d(
        "aggregate grains the paste packs around (rsa only; docs/spacing.md)", []
    )
    options: dict[str, Any] = _d(
        "options of the algorithm, checked against what it declares (kind, bounds): e.g. "
        "resolution, max_attempts, tracking, group_ratio, chunk for rsa, max_steps for dense "
        "(docs/architecture.md)",
        default_factory=dict,
    )

    @field_validator("algorithm")
    @classmethod
    def _registered(cls, v: str) -> str:
        from .simulation.packing import algorithms

        if v not in algorithms():
            raise ValueError(f"must be one of {', '.join(repr(k) for k in algorithms())}")
        return v

    @model_validator(mode="after")
    def _algorithm_options(self) -> PackSpec:
        from .simulation.pack_label_measure import PackOptions

        try:  # the options of [pack] and [pack.options], checked against the declaration
            PackOptions.from_dict(self.model_dump())
        except CempackError as exc:
            raise ValueError(str(exc)) from None
        return self


class SpacingSpec(Strict):
    """``[spacing]``: the k-NN PC spacing of a run."""

    k: Annotated[int, Field(ge=1, le=K_MAX)] = _d("PC neighbours per PC particle", K_NEIGHBOURS)
    surface: bool = _d("surface gaps d - r_i - r_j instead of centre distances", False)
    cross: bool = _d("also the PC-to-filler distances", False)


class PackFile(Strict):
    """A packing or run config: ``[pack]``, a mix, and optionally ``[spacing]``."""

    pack: PackSpec = _d("the packing")
    mix: MixSpec | None = _d("the mix, unless pack.mix names a mix file", None)
    spacing: SpacingSpec = _d("spacing options", SpacingSpec())

    @model_validator(mode="after")
    def _one_mix(self) -> PackFile:
        if (self.pack.mix is None) == (self.mix is None):
            raise ValueError("give the mix either as pack.mix = 'file.toml' or as a [mix] table")
        return self


# ---------------------------------------------------------------------- sweeps
class SweepTask(Strict):
    """``[[sweep.tasks]]``: one packing of a sweep, listed explicitly."""

    config: str = _d("run config, relative to the sweep file")
    packing_density: OpenFraction | None = _d("overrides pack.packing_density", None)
    d_min: Positive | None = _d("overrides pack.d_min (um)", None)
    box_edge: Positive | None = _d("overrides pack.box_edge (um), d_max = box_edge / 2", None)
    seed: Annotated[int, Field(ge=0, lt=2**63)] = _d("seed of the packing", 0)


#: Largest number of packings one sweep (or one least-PC verification) may plan.
MAX_SWEEP_TASKS = 10_000


class SweepSpec(Strict):
    """``[sweep]``: many packings, the cartesian product of configs and values."""

    configs: list[str] = _d("run configs, relative to the sweep file", default_factory=list)
    packing_density: list[OpenFraction] | None = _d("packing densities to vary", None)
    d_min: list[Positive] | None = _d("d_min values to vary (um)", None)
    box_edge: list[Positive] | None = _d("box edges to vary (um)", None)
    seeds: list[Annotated[int, Field(ge=0, lt=2**63)]] = _d(
        "seeds of each packing", default_factory=lambda: [0]
    )
    tasks: list[SweepTask] = _d("packings listed one by one", default_factory=list)
    k: Annotated[int, Field(ge=1, le=K_MAX)] = _d("PC neighbours per PC particle", K_NEIGHBOURS)
    write_particles: bool = _d("keep each packing's particles.parquet", False)
    threads_per_task: Annotated[int, Field(ge=1)] = _d("numba threads of each task", 1)

    @model_validator(mode="after")
    def _bounded(self) -> SweepSpec:
        n = self.n_tasks()
        if n > MAX_SWEEP_TASKS:
            raise ValueError(
                f"the sweep makes {n:,} packings, more than the {MAX_SWEEP_TASKS:,} a sweep may "
                "plan; split it into several sweeps"
            )
        return self

    def n_tasks(self) -> int:
        """The packings the sweep makes: the product of the lists, and those listed."""
        n = len(self.configs) * len(self.seeds)
        for values in (self.packing_density, self.d_min, self.box_edge):
            n *= len(values) if values else 1
        return n + len(self.tasks)


class SweepFile(Strict):
    """A sweep file."""

    sweep: SweepSpec = _d("the sweep")


# ---------------------------------------------------------------------- least PC
class OptimizePCSpec(Strict):
    """``[optimize_pc]``: the blend with the least PC that meets a strength or spacing target."""

    K: KValue = _d("compaction index of the CPM, a number or a process", DEFAULT_K)
    step: Annotated[float, Field(gt=0, le=0.5)] = _d("grid step of the fractions", 0.02)
    packing_density: Literal["cpm"] | OpenFraction = _d(
        "'cpm' (each blend's CPM packing density) or a fixed paste packing density", "cpm"
    )
    d_min: Positive = _d("PSDs cut below this size (um)", D_MIN)
    k: Annotated[int, Field(ge=1, le=K_MAX)] = _d("PC neighbours per PC particle", K_NEIGHBOURS)
    target_strength_mpa: Positive | None = _d("compressive strength to reach (MPa)", None)
    max_spacing_um: Positive | None = _d("largest mean k-NN PC spacing allowed (um)", None)
    strength_intercept: float | None = _d("a strength relation's intercept (MPa)", None)
    strength_slope: float | None = _d("a strength relation's slope (MPa/um)", None)
    ratio_to_baseline: Positive = _d("simulated / Poisson spacing ratio of the screen", 1.0)
    verify: Annotated[int, Field(ge=0, le=100)] = _d("best candidates verified by simulation", 2)
    verify_box_edge: Positive = _d("container of the verification packings (um)", 300.0)
    verify_seeds: Annotated[int, Field(ge=1, le=100)] = _d("seeds per verified candidate", 2)
    materials: list[OptimizeMaterialSpec] = _d("the materials of the blend", min_length=2)

    @model_validator(mode="after")
    def _target(self) -> OptimizePCSpec:
        if (self.target_strength_mpa is None) == (self.max_spacing_um is None):
            raise ValueError("give one target: target_strength_mpa or max_spacing_um")
        if (self.strength_intercept is None) != (self.strength_slope is None):
            raise ValueError("give both strength_intercept and strength_slope, or neither")
        return self


class OptimizePCFile(Strict):
    """A least-PC search file."""

    optimize_pc: OptimizePCSpec = _d("the search")


class ContainerSpec(Strict):
    """``[concrete.container]``: the mould or element whose walls the whole-mix CPM takes."""

    shape: Literal["cylinder", "box", "element"] = _d("'cylinder', 'box' or 'element'")
    diameter: Positive | None = _d("cylinder: inner diameter (mm)", None)
    height: Positive | None = _d("cylinder: filled height (mm)", None)
    sides: list[Positive] | None = _d("box: inner edges a, b, c (mm), c the height", None)
    hydraulic_radius: Positive | None = _d("element: volume / wall area (mm)", None)
    free_top: bool = _d("the top is a free surface, not a wall", True)


class ConcreteSpec(Strict):
    """``[concrete]``: a concrete per m3 (docs/concrete.md)."""

    name: str = _d("name of the concrete", "concrete")
    wc: Annotated[float, Field(gt=0, le=5)] = _d("free water/cement ratio by mass")
    air: Annotated[float, Field(ge=0, le=0.3)] = _d("air, volume fraction (0.02 = 2 %)", 0.02)
    cement: Positive | None = _d("Portland cement, kg/m3 (or paste_volume)", None)
    paste_volume: Positive | None = _d("paste (no air), dm3/m3 (or cement)", None)
    sp_percent: Annotated[float, Field(ge=0, le=10)] = _d("superplasticiser, % of cement", 0.0)
    sp_solids: Fraction = _d("solids share of the superplasticiser", 0.3)
    sp_density: Positive = _d("density of the superplasticiser (g/cm3)", 1.06)
    K: KValue = _d("compaction index of the whole-mix CPM (number or process)", DEFAULT_K)
    classes_per_decade: Annotated[int, Field(ge=1, le=100)] = _d(
        "CPM size classes per decade", CPM_CLASSES_PER_DECADE
    )
    batch_litres: Positive = _d("mixer batch (litres) for the per-batch column", 1000.0)
    strength_class: str | None = _d("declared strength class, e.g. 'C30/37'", None)
    strength_mpa: Positive | None = _d("measured strength (MPa), for the intensities", None)
    exposure: list[str] = _d("EN 206 exposure classes, e.g. ['XC4', 'XF1']", [])
    limits: str | None = _d("national exposure limits (TOML), relative to this file", None)
    water_co2: Annotated[float, Field(ge=0)] | None = _d("kg CO2-eq per t of water", None)
    sp_co2: Annotated[float, Field(ge=0)] | None = _d("kg CO2-eq per t of admixture", None)
    container: ContainerSpec | None = _d("the mould or element: [concrete.container]", None)
    powders: list[ComponentSpec] = _d("cement, additions, fillers by solid volume", min_length=1)
    aggregates: list[ComponentSpec] = _d("the aggregates by solid volume", min_length=1)


class ConcreteFile(Strict):
    """A concrete file (cempack concrete)."""

    concrete: ConcreteSpec = _d("the concrete")


#: Each file kind with its schema, for the reference (:func:`reference_markdown`).
FILES: dict[str, type[Strict]] = {
    "material file": MaterialFile,
    "mix file": MixFile,
    "optimisation file (cempack optimize)": OptimizeFile,
    "packing or run config (cempack pack, cempack run)": PackFile,
    "sweep file (cempack sweep)": SweepFile,
    "least-PC search (cempack optimize-pc)": OptimizePCFile,
    "concrete file (cempack concrete)": ConcreteFile,
}


# ---------------------------------------------------------------------- loading
def _field_description(model: type[BaseModel], loc: tuple) -> str | None:
    """The description of the field at ``loc`` (a pydantic error location) in ``model``."""
    cur: Any = model
    desc = None
    for part in loc:
        if isinstance(part, int) or cur is None:
            continue
        fields = getattr(cur, "model_fields", None)
        if not fields or part not in fields:
            return desc
        info = fields[part]
        desc = info.description
        cur = _model_of(info.annotation)
    return desc


def _model_of(annotation: Any) -> Any:
    """The Strict model inside an annotation (X, X | None, list[X]), if any."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        m = _model_of(arg)
        if m is not None:
            return m
    return None


def format_validation_error(
    exc: ValidationError, source: str, model: type[BaseModel] | None = None
) -> str:
    """One sentence for the first error of a pydantic validation: file, field, what the field
    is, value.

    Parameters
    ----------
    exc : pydantic.ValidationError
        The error.
    source : str
        The file (or other source) for the message.
    model : type, optional
        The schema validated, for the field's description.

    Returns
    -------
    str
    """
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
    desc = _field_description(model, tuple(err["loc"])) if model is not None else None
    what = f" ({desc})" if desc else ""
    if err["type"] == "missing":
        return f"{source}: field {loc!r}{what} is missing"
    value = err.get("input")
    shown = "" if isinstance(value, dict) else f" (got {value!r})"
    return f"{source}: field {loc!r}{what}: {msg}{shown}"


@shared
def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file; errors name the file (and the line for syntax errors).

    Parameters
    ----------
    %(file)s

    Returns
    -------
    dict
    """
    from .limits import read_input_text

    p = Path(path)
    try:
        text = read_input_text(p, "TOML file")
    except CempackError as exc:
        raise ConfigError(str(exc)) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    except RecursionError:  # tomllib reads nested arrays and tables recursively
        raise ConfigError(
            f"{p}: its arrays or tables are nested too deeply to be a cempack config"
        ) from None


def validate(model: type[Strict], data: dict[str, Any], source: str) -> Any:
    """``model`` validated from ``data``, or a :class:`ConfigError` of one sentence.

    Parameters
    ----------
    model : type
        One of the schemas of this module.
    data : dict
        The parsed TOML.
    source : str
        The file, for the message.

    Returns
    -------
    model instance
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source, model)) from None


def reference_markdown() -> str:
    """The reference of every file format, key by key, from the schemas' descriptions
    (docs/configuration.md).

    Returns
    -------
    str
        Markdown.
    """
    lines = [
        "# Configuration files",
        "",
        "Generated from `cempack.config` (`python -m cempack.config > docs/configuration.md`);",
        "a test keeps it equal to the schemas. Unknown keys are errors. Lengths in um,",
        "densities in g/cm3, fractions 0..1. Relative paths are relative to the file.",
        "",
    ]
    seen: set[type] = set()

    def table(model: type[BaseModel], prefix: str) -> None:
        if model in seen and prefix:
            return
        seen.add(model)
        lines.extend([f"### `{prefix or '(top level)'}`", "", (model.__doc__ or "").strip(), ""])
        lines.extend(["| key | default | meaning |", "|---|---|---|"])
        subs = []
        for name, info in model.model_fields.items():
            if info.is_required():
                default = "required"
            elif info.default_factory is not None:
                default = f"`{info.default_factory()!r}`"
            else:
                default = f"`{info.default!r}`"
            sub = _model_of(info.annotation)
            if sub is not None:
                default = "table" if info.is_required() else "optional table"
                subs.append((sub, f"{prefix}.{name}" if prefix else name))
            lines.append(f"| `{name}` | {default} | {info.description} |")
        lines.append("")
        for sub, path in subs:
            table(sub, path)

    for title, model in FILES.items():
        lines.extend([f"## {title[0].upper()}{title[1:]}", ""])
        table(model, "")
    return "\n".join(lines).rstrip() + "\n"


if __name__ == "__main__":  # pragma: no cover
    print(reference_markdown(), end="")
