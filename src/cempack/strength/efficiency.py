r"""Optimisation of PC efficiency: the blend with the least Portland cement that still meets a
strength (or spacing) target.

The chain, each link from the earlier stages of cempack:

1. **Packing density** of every candidate blend on a simplex grid of the materials, by the CPM
   (:class:`cempack.mix.cpm.BlendEvaluator`), or a fixed paste PD.
2. **Predicted PC spacing**, instantly, from the analytic baseline: the number density of PC
   particles at or above ``d_min`` in the paste is

   .. math:: n_{pc} = PD\,f_{pc} \sum_k \frac{v_k}{\pi d_k^3/6},

   with :math:`v_k` the volume share of PC size class *k* (the population's classes), and the
   mean distance to the first *k* PC neighbours is the Poisson value
   :math:`\bar d(k) = \Gamma(k+4/3)/(\tfrac43 k\Gamma(k))\,(3/(4\pi n_{pc}))^{1/3}`, times a
   ratio simulated/baseline (close to 1, see :mod:`cempack.simulation.spacing`).
3. **Predicted strength** from a linear strength-spacing relation. By default it is fitted
   to the paper's seven pastes (Table 4 strengths) against *their* predicted spacing with the
   same materials, so that the relation and the candidates use one definition of spacing.
4. **Verification**: the best candidates are packed and their spacing simulated through the
   sweep engine (:mod:`cempack.workflows.sweep`), several seeds each.

Since the predicted spacing depends on the blend only through :math:`PD\,f_{pc}`, the least PC
for a target is reached by the densest blend at each PC fraction; the grid search finds it
with the material bounds respected.

Limits: the strength relation rests on seven pastes of one cement at PC fractions 0.20-0.28;
outside that range it is an extrapolation. The CPM gives the dry packing density, not the
paste PD of the compaction test; a fixed ``packing_density`` can be given instead. The example
PSDs are illustrative. What is predicted is the spacing statistic the paper correlates with
strength, not the strength mechanism.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import OptimizePCFile, OptimizePCSpec, load_toml, validate
from ..errors import CempackError
from ..io import load_material, resolve_material_path, write_toml
from ..mix.materials import Material, Mix
from ..mix.optimize import simplex_grid
from ..psd import geometric_edges
from ..simulation.population import D_MIN, DEFAULT_CLASSES_PER_DECADE
from ..simulation.spacing import K_NEIGHBOURS, poisson_mean_knn_distance
from .regression import LinearFit, linear_fit

__all__ = [
    "load_optimize_pc",
    "pc_number_per_volume",
    "predicted_spacing",
    "calibration_range",
    "extrapolation",
    "strength_relation",
    "optimize_pc",
    "PCOptimum",
]


def load_optimize_pc(path: str | Path) -> tuple[OptimizePCSpec, list[Material], list[Path]]:
    """Load an ``[optimize_pc]`` file: spec, materials and their files (in order).

    Parameters
    ----------
    path : str or Path
        TOML file with an [optimize_pc] table (docs/configuration.md).
    """
    p = Path(path)
    spec = validate(OptimizePCFile, load_toml(p), str(p)).optimize_pc
    files = [
        resolve_material_path(m.material, p.parent, f"{p}: optimize_pc.materials[{i}].material")
        for i, m in enumerate(spec.materials)
    ]
    mats = [load_material(f) for f in files]
    if sum(m.is_cement for m in mats) != 1:
        raise CempackError(f"{p}: exactly one material must be the cement (role = 'cement')")
    return spec, mats, files


def pc_number_per_volume(
    pc: Material,
    d_min: float,
    d_max: float | None = None,
    classes_per_decade: int = DEFAULT_CLASSES_PER_DECADE,
) -> float:
    """PC particles at or above ``d_min`` per um3 of PC solid, with the population's classes
    (representative diameters, as :func:`cempack.simulation.population.build_population`).

    Parameters
    ----------
    pc : Material
        The cement.
    d_min : float
        PSD cut (um).
    d_max : float, optional
        Upper cut (um); default the PSD's top.
    classes_per_decade : int
        Size classes per decade, as the population's.
    """
    hi = pc.psd.d_max if d_max is None else d_max
    if not hi > d_min:
        raise CempackError(f"the cement PSD ends at {hi:g} um, below d_min = {d_min:g} um")
    edges = geometric_edges(d_min, hi, classes_per_decade)
    q = pc.psd.passing_at(edges)
    d = np.sqrt(edges[:-1] * edges[1:])
    return float(np.sum(np.diff(q) / (np.pi / 6 * d**3)))


def predicted_spacing(
    pd_times_pc: np.ndarray | float, pc_per_volume: float, k: int = K_NEIGHBOURS, ratio: float = 1.0
) -> np.ndarray:
    """Predicted mean k-NN PC distance (um) for PD x f_pc (the Poisson baseline x ratio).

    Parameters
    ----------
    pd_times_pc : array_like or float
        Paste packing density times the solid PC fraction.
    pc_per_volume : float
        PC particles per um3 of PC solid (:func:`pc_number_per_volume`).
    k : int
        PC neighbours.
    ratio : float
        Simulated / Poisson spacing ratio.
    """
    x = np.asarray(pd_times_pc, dtype=float)
    n = x * pc_per_volume
    base1 = poisson_mean_knn_distance(1.0, k)  # n^(-1/3) scaling
    return ratio * base1 * n ** (-1.0 / 3.0)


def strength_relation(
    pc: Material, d_min: float = D_MIN, k: int = K_NEIGHBOURS, ratio: float = 1.0
) -> LinearFit:
    """Strength vs predicted spacing, fitted to the paper's seven pastes (Table 4 strengths,
    their measured PD and PC fraction, this cement's PSD). ``ratio`` scales the predicted
    spacings as for the candidates, so relation and candidates share one definition.

    Parameters
    ----------
    pc : Material
        The cement whose PSD sets the PC number density.
    d_min : float
        PSD cut (um).
    k : int
        PC neighbours.
    ratio : float
        Simulated / Poisson spacing ratio applied to the predictions.
    """
    from ..workflows.paper import paper_pastes

    pastes = paper_pastes()
    c = pc_number_per_volume(pc, d_min)
    xs = [float(predicted_spacing(p.pd_exp * p.pc_fraction, c, k, ratio)) for p in pastes]
    return linear_fit(
        xs,
        [p.cs_mpa for p in pastes],
        "predicted 100NN PC spacing [µm]",
        "compressive strength [MPa]",
    )


#: The cement, PC fractions and strengths of the paper's seven pastes (Tables 1-4).
PAPER_CEMENT = "CEM I 52.5 R"


def calibration_range(
    pc: Material, d_min: float = D_MIN, k: int = K_NEIGHBOURS, ratio: float = 1.0
) -> dict[str, Any]:
    """What the strength relation of :func:`strength_relation` was calibrated on: the
    paper's seven pastes, their cement, PC fractions, strengths and spacings.

    The spacings are those this run predicts for the seven pastes (at its ``d_min``, ``k``
    and simulated/baseline ``ratio``), not numbers of the paper: a run that recalibrates
    the ratio from its simulations, or uses another cut, states another range for the same
    seven pastes. ``data`` says so in words.

    Parameters
    ----------
    pc : Material
        The cement whose PSD sets the PC number density.
    d_min, k, ratio
        As for :func:`strength_relation`.

    Returns
    -------
    dict
    """
    from ..workflows.paper import paper_pastes

    pastes = paper_pastes()
    c = pc_number_per_volume(pc, d_min)
    xs = [float(predicted_spacing(p.pd_exp * p.pc_fraction, c, k, ratio)) for p in pastes]
    return {
        "data": (
            "the paper's seven pastes (Table 4 strengths at 28 days; their spacings as this "
            f"run predicts them: d_min {d_min:g} um, k = {k}, ratio {ratio:.4f} to the "
            "Poisson baseline)"
        ),
        "cement": PAPER_CEMENT,
        "pc_fraction": [min(p.pc_fraction for p in pastes), max(p.pc_fraction for p in pastes)],
        "strength_mpa": [min(p.cs_mpa for p in pastes), max(p.cs_mpa for p in pastes)],
        "spacing_um": [min(xs), max(xs)],
    }


def extrapolation(calibration: dict[str, Any], cand: dict[str, Any], pc: Material) -> list[str]:
    """Why a strength prediction for ``cand`` is an extrapolation (empty: within the
    calibration): another cement, a PC fraction or spacing outside the calibrated range, or
    a relation whose range is not known.

    Parameters
    ----------
    calibration : dict
        :func:`calibration_range`, or ``{"data": ...}`` for a given relation.
    cand : dict
        A candidate (``pc_fraction``, ``predicted_spacing_um``).
    pc : Material
        The cement of the blend.

    Returns
    -------
    list of str
    """
    out = []
    if "pc_fraction" not in calibration:
        return [f"the relation's calibration range is not known ({calibration['data']})"]
    if pc.name != calibration["cement"]:
        out.append(
            f"another cement ({pc.name!r}) than the calibration's ({calibration['cement']!r})"
        )
    lo, hi = calibration["pc_fraction"]
    if not lo - 1e-9 <= cand["pc_fraction"] <= hi + 1e-9:
        out.append(
            f"PC fraction {cand['pc_fraction']:.3f} outside the calibrated {lo:.2f}-{hi:.2f}"
        )
    lo, hi = calibration["spacing_um"]
    x = cand["predicted_spacing_um"]
    if not lo * (1 - 1e-9) <= x <= hi * (1 + 1e-9):
        out.append(f"spacing {x:.2f} um outside the calibrated {lo:.2f}-{hi:.2f} um")
    return out


@dataclass(frozen=True, eq=False)
class PCOptimum:
    """Result of :func:`optimize_pc`."""

    names: list[str]
    fractions: np.ndarray
    pc_fraction: float
    packing_density: float
    predicted_spacing_um: float
    predicted_strength_mpa: float | None
    relation: dict[str, Any] | None
    candidates: list[dict[str, Any]]
    verification: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return {
            "blend": dict(zip(self.names, (float(v) for v in self.fractions), strict=True)),
            "pc_fraction": self.pc_fraction,
            "packing_density": self.packing_density,
            "predicted_spacing_um": self.predicted_spacing_um,
            "predicted_strength_mpa": self.predicted_strength_mpa,
            "strength_relation": self.relation,
            "candidates": self.candidates,
            "verification": self.verification,
        }


def optimize_pc(spec: OptimizePCSpec, mats: list[Material]) -> PCOptimum:
    """The blend with the least PC meeting the target, by the analytic screen (no
    simulation; see :func:`verify_candidates`).

    Parameters
    ----------
    spec : cempack.config.OptimizePCSpec
        The search: target, bounds, grid step, K, d_min.
    mats : list of Material
        The materials, in the order of spec.materials.
    """
    ipc = next(i for i, m in enumerate(mats) if m.is_cement)
    lower = [m.min for m in spec.materials]
    upper = [m.max for m in spec.materials]
    fixed = {i: m.fixed for i, m in enumerate(spec.materials) if m.fixed is not None}
    grid = simplex_grid(len(mats), spec.step, lower, upper, fixed)
    if spec.packing_density == "cpm":
        ev = Mix(mats, [1.0 / len(mats)] * len(mats)).evaluator()
        _, pd = ev.evaluate(grid, spec.K)
    else:
        pd = np.full(grid.shape[0], float(spec.packing_density))
    c = pc_number_per_volume(mats[ipc], spec.d_min)
    f_pc = grid[:, ipc]
    with np.errstate(divide="ignore"):
        spacing = np.where(
            f_pc > 0,
            predicted_spacing(np.maximum(pd * f_pc, 1e-300), c, spec.k, spec.ratio_to_baseline),
            np.inf,
        )
    relation = None
    strength = None
    if spec.target_strength_mpa is not None:
        if spec.strength_intercept is not None:
            a, b = spec.strength_intercept, spec.strength_slope
            relation = {
                "intercept": a,
                "slope": b,
                "source": "given",
                "calibration": {"data": "given in the config; its range is not known"},
            }
        else:
            fit = strength_relation(mats[ipc], spec.d_min, spec.k, spec.ratio_to_baseline)
            a, b = fit.intercept, fit.slope
            relation = {
                **fit.to_dict(),
                "source": "paper's seven pastes, predicted spacing",
                "calibration": calibration_range(
                    mats[ipc], spec.d_min, spec.k, spec.ratio_to_baseline
                ),
            }
        if b >= 0:
            raise CempackError(
                f"the strength relation's slope is {b:g}; strength must fall as "
                "spacing grows for a minimum-PC search"
            )
        strength = a + b * spacing
        ok = strength >= spec.target_strength_mpa
    else:
        ok = spacing <= spec.max_spacing_um
    if not ok.any():
        best = int(np.argmin(spacing))
        what = (
            f"strength {strength[best]:.1f} MPa"
            if strength is not None
            else f"spacing {spacing[best]:.2f} um"
        )
        raise CempackError(
            f"no blend within the bounds meets the target; the best reaches {what}"
            f" at PC fraction {f_pc[best]:.3f}"
        )
    idx = np.flatnonzero(ok)
    # least PC first; at equal PC the densest (smallest spacing)
    order = idx[np.lexsort((spacing[idx], f_pc[idx]))]
    cands = []
    for r in order[: max(spec.verify, 5)]:
        cands.append(
            {
                "blend": dict(
                    zip([m.name for m in mats], (float(v) for v in grid[r]), strict=True)
                ),
                "pc_fraction": float(f_pc[r]),
                "packing_density": float(pd[r]),
                "predicted_spacing_um": float(spacing[r]),
                "predicted_strength_mpa": None if strength is None else float(strength[r]),
            }
        )
    if relation is not None:
        for cand in cands:
            cand["extrapolation"] = extrapolation(relation["calibration"], cand, mats[ipc])
    b0 = order[0]
    return PCOptimum(
        names=[m.name for m in mats],
        fractions=grid[b0],
        pc_fraction=float(f_pc[b0]),
        packing_density=float(pd[b0]),
        predicted_spacing_um=float(spacing[b0]),
        predicted_strength_mpa=None if strength is None else float(strength[b0]),
        relation=relation,
        candidates=cands,
    )


def verify_candidates(
    opt: PCOptimum,
    spec: OptimizePCSpec,
    material_files: list[Path],
    out: Path,
    scheduler: str | None = "serial",
) -> list[dict[str, Any]]:
    """Pack the first ``spec.verify`` candidates and simulate their PC spacing (sweep engine).

    Each candidate is written as a run config under ``out/configs`` and swept over
    ``verify_seeds`` seeds in a ``verify_box_edge`` container (PSDs cut at half the box).
    Returns per candidate: simulated spacing (the guard-zone mean, which like the prediction
    has no wall bias; the plain mean too), its seed-to-seed std, and the strength the
    relation predicts from the simulated spacing.
    """
    import pyarrow.parquet as pq

    from ..workflows.sweep import SweepSpec, run_sweep

    cfg_dir = out / "configs"
    cfg_dir.mkdir(parents=True, exist_ok=True)
    names = []
    for j, cand in enumerate(opt.candidates[: spec.verify]):
        components = [
            {"material": str(f.resolve()), "fraction": round(frac, 6)}
            for f, (_, frac) in zip(material_files, cand["blend"].items(), strict=True)
            if frac > 0
        ]
        path = write_toml(
            cfg_dir / f"candidate_{j}.toml",
            {
                "pack": {
                    "packing_density": round(cand["packing_density"], 6),
                    "d_min": spec.d_min,
                    "boundary": "walls",
                    "resolution": 1.0,
                },
                "mix": {"name": f"candidate {j}", "components": components},
            },
        )
        names.append(path.name)
    if not names:
        return []
    sweep = SweepSpec(
        configs=names,
        seeds=list(range(spec.verify_seeds)),
        box_edge=[spec.verify_box_edge],
        k=spec.k,
    )
    res = run_sweep(sweep, cfg_dir, out / "verification", scheduler=scheduler)
    rows = pq.read_table(res.results).to_pylist()
    out_rows = []
    rel = opt.relation
    for j, name in enumerate(names):
        mine = [r for r in rows if r["config"].endswith(name) and r["status"] == "ok"]
        # the guarded (bulk) mean compares with the prediction, which has no walls
        means = np.array([r["spacing_guarded_mean_um"] for r in mine])
        entry = {"candidate": j, "seeds_ok": len(mine), "box_edge_um": spec.verify_box_edge}
        failed = [r for r in rows if r["config"].endswith(name) and r["status"] != "ok"]
        if failed:  # why, in the words of the sweep's task (one line per distinct reason)
            entry["errors"] = sorted({str(r.get("error") or r["status"]) for r in failed})
        if mine:
            entry["simulated_spacing_um"] = float(means.mean())
            entry["simulated_plain_mean_um"] = float(np.mean([r["spacing_mean_um"] for r in mine]))
            entry["seed_to_seed_std_um"] = float(means.std(ddof=1)) if means.size > 1 else None
            entry["ratio_to_baseline"] = float(
                np.mean([r["spacing_ratio_to_baseline"] for r in mine])
            )
            if rel is not None:
                entry["strength_from_simulated_spacing_mpa"] = float(
                    rel["intercept"] + rel["slope"] * entry["simulated_spacing_um"]
                )
                entry["meets_target"] = bool(
                    entry["strength_from_simulated_spacing_mpa"] >= spec.target_strength_mpa
                )
            else:
                entry["meets_target"] = bool(entry["simulated_spacing_um"] <= spec.max_spacing_um)
        out_rows.append(entry)
    return out_rows


def optimize_pc_verified(
    spec: OptimizePCSpec,
    mats: list[Material],
    material_files: list[Path],
    out: Path,
    scheduler: str | None = "serial",
    rounds: int = 3,
) -> tuple[PCOptimum, list[dict[str, Any]]]:
    """Screen, verify by simulation, and recalibrate until the verified best meets the target.

    After each verification the ratio simulated/predicted spacing of the verified candidates
    replaces ``ratio_to_baseline`` and the screen is run again, so the prediction learns the
    packing's structure (hard spheres sit about 1 % farther apart than Poisson points).
    Returns the final optimum (its ``verification`` filled in) and the record of each round.
    """
    history = []
    ratio = spec.ratio_to_baseline
    for rnd in range(max(1, rounds)):
        cur = spec.model_copy(update={"ratio_to_baseline": ratio})
        opt = optimize_pc(cur, mats)
        ver = verify_candidates(opt, cur, material_files, out / f"round_{rnd}", scheduler)
        opt = PCOptimum(**{**opt.__dict__, "verification": ver})
        done = [v for v in ver if "simulated_spacing_um" in v]
        history.append(
            {
                "round": rnd,
                "ratio_to_baseline": ratio,
                "pc_fraction": opt.pc_fraction,
                "verified": bool(done and done[0]["meets_target"]),
            }
        )
        if not done or done[0]["candidate"] != 0 or done[0]["meets_target"]:
            break
        measured = np.mean(
            [
                v["simulated_spacing_um"] / opt.candidates[v["candidate"]]["predicted_spacing_um"]
                for v in done
            ]
        )
        ratio = float(ratio * measured)
    return opt, history
