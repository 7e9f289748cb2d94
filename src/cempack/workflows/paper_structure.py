"""The structure measures of the paper's seven pastes over seeds, and how much of each
measure's correlation with strength the PC number density alone explains
(``cempack paper --structure``; docs/spacing.md, "Structure measures in the paper's study").

Per paste and measure (:data:`cempack.simulation.spacing.structure.MEASURES`, and the
simulated 100-NN PC distance): the mean and seed-to-seed standard deviation of the value,
its Poisson reference and its excess, and in how many seeds it survives the label shuffle.

Against strength, over the seven pastes, with ``b`` the analytic Poisson baseline of the
100-NN PC distance (number density alone, no packing):

- :math:`R^2` of strength on the measure, with a bootstrap 95 % interval (pastes drawn with
  replacement; seven points give a wide one);
- :math:`R^2` of the measure on ``b``: how much of the measure is number density;
- the partial correlation of the measure with strength given ``b``,
  :math:`r_{xy\\cdot b} = (r_{xy} - r_{xb} r_{yb}) / \\sqrt{(1 - r_{xb}^2)(1 - r_{yb}^2)}`:
  what the measure says about strength beyond number density (4 degrees of freedom with
  seven pastes: a value below about 0.8 is not distinguishable from 0 at the 5 % level).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._summary import mean_sd

__all__ = ["seed_entry", "summarise", "strength_analysis", "report_lines", "BOOTSTRAP"]

#: Bootstrap resamples of the seven pastes.
BOOTSTRAP = 2000
#: The spacing measure every structure measure is set against.
NN_KEY = "nn100_mean_um"


def seed_entry(sim: Any, shuffles: int, seed: int) -> dict[str, Any]:
    """The structure measures of one packing (:func:`structure_measures`) as a dict.

    Parameters
    ----------
    sim : Simulation
        A packed, labelled paste.
    shuffles : int
        Label shuffles.
    seed : int
        Seed of the points and the shuffles.

    Returns
    -------
    dict
    """
    from ..simulation.spacing.structure import structure_measures

    pk = sim.packing
    res = structure_measures(
        pk.positions, pk.radii, sim.is_pc, pk.box_edge, periodic=pk.boundary == "periodic",
        shuffles=shuffles, seed=seed,
    )  # fmt: skip
    return res.to_dict()


def summarise(runs: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per measure, over one paste's seeds: value, reference and excess (mean, sd) and the
    seeds in which the measure survives the label shuffle.

    Parameters
    ----------
    runs : list of dict
        The paste's ``runs`` entries of paper.json, each with its ``structure``.

    Returns
    -------
    dict
    """
    done = [r["structure"] for r in runs if "structure" in r]
    out: dict[str, dict[str, Any]] = {}
    for i, row in enumerate(done[0]["rows"] if done else []):
        rows = [d["rows"][i] for d in done]
        out[row["name"]] = {
            "value": mean_sd([r["value"] for r in rows]),
            "reference": mean_sd([r["reference"] for r in rows]),
            "excess": mean_sd([r["excess"] for r in rows]),
            "survives_shuffle": sum(bool(r["survives_shuffle"]) for r in rows),
            "seeds": len(rows),
        }
    return out


def _r2(x: np.ndarray, y: np.ndarray) -> float:
    """R^2 of the least-squares line of y on x (the squared Pearson correlation)."""
    if np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    return float(np.corrcoef(x, y)[0, 1] ** 2)


def _partial(x: np.ndarray, y: np.ndarray, b: np.ndarray) -> float:
    """Partial correlation of x and y given b (the module's formula)."""
    c = np.corrcoef(np.vstack([x, y, b]))
    rxy, rxb, ryb = c[0, 1], c[0, 2], c[1, 2]
    den = math.sqrt(max(0.0, (1 - rxb**2) * (1 - ryb**2)))
    return float((rxy - rxb * ryb) / den) if den > 0 else math.nan


def strength_analysis(
    values: dict[str, list[float]], baseline: list[float], strength: list[float], seed: int = 0
) -> dict[str, dict[str, Any]]:
    """The module's three numbers for each measure.

    Parameters
    ----------
    values : dict of str to list of float
        Per measure, its seed-mean value for each paste.
    baseline : list of float
        The Poisson baseline of the 100-NN PC distance for each paste (um).
    strength : list of float
        Each paste's compressive strength (MPa).
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    dict
        Per measure: ``r2_strength``, ``r2_strength_ci95``, ``r2_on_baseline``,
        ``partial_r_given_baseline``, ``n``.
    """
    b, y = np.asarray(baseline, dtype=float), np.asarray(strength, dtype=float)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, len(y), size=(BOOTSTRAP, len(y)))
    out = {}
    for name, v in values.items():
        x = np.asarray(v, dtype=float)
        boot = np.array([_r2(x[i], y[i]) for i in draws if np.unique(i).size >= 3])
        boot = boot[np.isfinite(boot)]
        ci = [float(q) for q in np.quantile(boot, [0.025, 0.975])] if boot.size else None
        out[name] = {
            "r2_strength": _r2(x, y),
            "r2_strength_ci95": ci,
            "r2_on_baseline": _r2(b, x),
            "partial_r_given_baseline": _partial(x, y, b),
            "n": int(x.size),
        }
    out["poisson_baseline_um"] = {
        "r2_strength": _r2(b, y),
        "r2_strength_ci95": None,
        "r2_on_baseline": 1.0,
        "partial_r_given_baseline": math.nan,
        "n": int(b.size),
    }
    return out


def study_section(rows: list[dict[str, Any]], strength: list[float]) -> dict[str, Any]:
    """paper.json's ``structure``: per paste the :func:`summarise` table, and over the
    pastes the :func:`strength_analysis` of every measure and of the simulated 100-NN mean.

    Parameters
    ----------
    rows : list of dict
        paper.json's ``pastes``, each with its ``simulation``.
    strength : list of float
        The pastes' strengths (MPa).

    Returns
    -------
    dict
    """
    per = {r["mix"]: summarise(r["simulation"]["runs"]) for r in rows}
    names = list(next(iter(per.values())).keys())
    values = {n: [per[r["mix"]][n]["value"]["mean"] for r in rows] for n in names}
    values[NN_KEY] = [r["simulation"]["mean_um"] for r in rows]
    baseline = [r["simulation"]["poisson_baseline_um"] for r in rows]
    return {"per_paste": per, "strength": strength_analysis(values, baseline, strength)}


def _g(v: Any, fmt: str = ".3g") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def report_lines(section: dict[str, Any]) -> list[str]:
    """The report's section on the structure measures (markdown lines).

    Parameters
    ----------
    section : dict
        paper.json's ``structure`` (:func:`study_section`).

    Returns
    -------
    list of str
    """
    per = section["per_paste"]
    first = next(iter(per.values()))
    seeds = next(iter(first.values()))["seeds"] if first else 0
    lines = [
        "## Structure measures: what the packing adds to number density",
        "",
        f"Each measure over {seeds} seeds per paste (mean +- seed-to-seed sd), its excess over "
        "the Poisson reference (the same measure for Poisson centres of the same number "
        "density and radii), and in how many seeds it moves under a label shuffle (PC labels "
        "re-drawn within each size class, positions kept). docs/spacing.md defines each.",
        "",
        "| paste | measure | value | excess over Poisson | survives shuffle |",
        "|---|---|---|---|---|",
    ]
    for mix, table in per.items():
        for name, m in table.items():
            lines.append(
                f"| {mix} | {name} | {_g(m['value']['mean'])} +- {_g(m['value']['sd'], '.2g')} "
                f"| {_g(m['excess']['mean'], '+.3g')} +- {_g(m['excess']['sd'], '.2g')} "
                f"| {m['survives_shuffle']} of {m['seeds']} |"
            )
    lines += [
        "",
        "Against strength over the seven pastes. R2 (95 % bootstrap interval): strength on the "
        "measure; R2 on baseline: the measure on the analytic Poisson baseline of the 100-NN "
        "PC distance (number density alone); partial r: the measure's correlation with "
        "strength once the baseline is accounted for (4 degrees of freedom: |r| below about "
        "0.8 is not distinguishable from 0).",
        "",
        "| measure | R2 strength | 95 % interval | R2 on baseline | partial r given baseline |",
        "|---|---|---|---|---|",
    ]
    for name, a in section["strength"].items():
        ci = a["r2_strength_ci95"]
        ci_s = "-" if ci is None else f"{ci[0]:.2f}-{ci[1]:.2f}"
        lines.append(
            f"| {name} | {_g(a['r2_strength'], '.3f')} | {ci_s} | "
            f"{_g(a['r2_on_baseline'], '.3f')} | {_g(a['partial_r_given_baseline'], '+.2f')} |"
        )
    lines += [
        "",
        "What this shows and does not: cempack labels grains PC at random within each size "
        "class, so a measure that survives the shuffle points to a finite-size or guard effect "
        "rather than to physics. A measure whose R2 on the baseline is near 1 is number "
        "density in disguise, however well it correlates with strength. Seven pastes cannot "
        "separate two predictors that move together; the intervals say how little they pin "
        "down.",
        "",
    ]
    return lines
