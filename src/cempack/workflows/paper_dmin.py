"""How the paper's study changes with the PSD cut d_min (``cempack paper --d-min``;
docs/performance.md, "The whole PSD").

The paper cuts its PSDs at 6 um to keep the particle count finite; everything finer never
enters the packing. ``cempack paper --d-min 1`` reproduces the study with the whole PSDs and
also runs the standard cuts above it (:data:`D_MIN_SERIES`), so that the report shows, per cut
and paste, the simulated 100-NN PC distance :math:`\\bar d_{100}`, its Poisson baseline
:math:`b = c_{100}\\,(n_{PC})^{-1/3}` (number density alone) and their ratio, and over the
seven pastes the :math:`R^2` of strength on :math:`\\bar d_{100}` and on :math:`b`.

What it shows and does not: a ratio near 1 says the 100-NN distance is the PC number
density in disguise; a ratio below 1 says the arrangement (fine grains filling the gaps
between coarse ones) moves PC grains closer than random points of the same density. The
materials are illustrative curves, so the size of the change is that of these curves.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._summary import cell

__all__ = ["D_MIN_SERIES", "series_cuts", "cut_entry", "report_lines", "plot_series"]

#: The cuts (um) of the d_min series: the paper's 6 um, then finer, down to the whole PSD.
D_MIN_SERIES = (6.0, 3.0, 2.0, 1.0)


def series_cuts(d_min: float) -> tuple[float, ...]:
    """The cuts of :data:`D_MIN_SERIES` coarser than ``d_min``, which a study at ``d_min``
    runs besides its own (none at the paper's 6 um or above).

    Parameters
    ----------
    d_min : float
        The study's own cut (um).

    Returns
    -------
    tuple of float

    Examples
    --------
    >>> series_cuts(1.0)
    (6.0, 3.0, 2.0)
    >>> series_cuts(6.0)
    ()
    """
    return tuple(c for c in D_MIN_SERIES if c > d_min + 1e-12)


def _r2(x: list[float], y: list[float]) -> float | None:
    from ..strength.regression import linear_fit

    if len(x) < 3 or not all(math.isfinite(v) for v in x) or np.ptp(x) == 0:
        return None
    return linear_fit(x, y).r2


def cut_entry(
    d_min: float, pastes: list[dict[str, Any]], strengths: list[float], materials: list[dict]
) -> dict[str, Any]:
    """One cut of the series from the pastes' simulations at that cut.

    Parameters
    ----------
    d_min : float
        The cut (um).
    pastes : list of dict
        Per paste ``{"mix": name, "simulation": {...}}``, the simulation as in paper.json
        (its ``runs`` and their seed summary).
    strengths : list of float
        The pastes' compressive strengths (MPa, paper Table 4), in the same order.
    materials : list of dict
        The materials' rows at this cut (``role``, ``volume_share_above_d_min``).

    Returns
    -------
    dict
        ``d_min_um``; ``cement_volume_share`` (of the cement above the cut); per paste the
        particles placed, the solid fraction placed, :math:`\\bar d_{100}`, :math:`b` and
        their ratio (seed means); ``r2_strength_on_spacing`` and ``r2_strength_on_baseline``
        (None unless every paste completed); ``complete``.
    """
    rows = {}
    for p in pastes:
        sim = p["simulation"]
        runs = sim["runs"]
        row = {
            "n_placed": float(np.mean([r["n_placed"] for r in runs])),
            "n_pc": float(np.mean([r["n_pc"] for r in runs])),
            "realised_solid_fraction": float(np.mean([r["realised_solid_fraction"] for r in runs])),
            "jammed": any(r["jammed"] for r in runs),
            "complete": bool(sim.get("complete")),
        }
        for key in ("mean_um", "poisson_baseline_um", "ratio_to_baseline"):
            row[key] = sim.get(key)
        rows[p["mix"]] = row
    done = all(r["complete"] for r in rows.values())
    means = [r["mean_um"] for r in rows.values()]
    base = [r["poisson_baseline_um"] for r in rows.values()]
    cement = [m["volume_share_above_d_min"] for m in materials if m["role"] == "cement"]
    return {
        "d_min_um": float(d_min),
        "cement_volume_share": cement[0] if cement else None,
        "complete": done,
        "pastes": rows,
        "r2_strength_on_spacing": _r2(means, strengths) if done else None,
        "r2_strength_on_baseline": _r2(base, strengths) if done else None,
    }


def report_lines(series: list[dict[str, Any]]) -> list[str]:
    """The report's section on the d_min series (cuts coarsest first).

    Parameters
    ----------
    series : list of dict
        The :func:`cut_entry` of each cut.

    Returns
    -------
    list of str
    """
    cuts = sorted(series, key=lambda e: -e["d_min_um"])
    head = " | ".join(f"d_min {e['d_min_um']:g}" for e in cuts)
    lines = [
        "## The PSD cut d_min",
        "",
        "The paper cut its PSDs at 6 um. Per cut: particles placed, the solid fraction "
        "placed, the 100-NN PC distance, its ratio to the Poisson baseline (number density "
        "alone), and over the seven pastes the R2 of strength on the simulated spacing and "
        "on the baseline.",
        "",
        "| | " + head + " |",
        "|---|" + "---|" * len(cuts),
        "| cement volume in the packing | "
        + " | ".join(cell(e["cement_volume_share"], ".3f") for e in cuts)
        + " |",
        "| R2 strength on simulated spacing | "
        + " | ".join(cell(e["r2_strength_on_spacing"], ".3f") for e in cuts)
        + " |",
        "| R2 strength on Poisson baseline | "
        + " | ".join(cell(e["r2_strength_on_baseline"], ".3f") for e in cuts)
        + " |",
        "",
        "Per paste: particles placed / solid fraction placed / 100-NN mean (um) / ratio to "
        "the Poisson baseline.",
        "",
        "| mix | " + head + " |",
        "|---|" + "---|" * len(cuts),
    ]
    for mix in cuts[0]["pastes"]:
        cells = []
        for e in cuts:
            r = e["pastes"][mix]
            what = "" if r["complete"] else (" (jammed)" if r["jammed"] else " (incomplete)")
            cells.append(
                f"{r['n_placed']:,.0f} / {r['realised_solid_fraction']:.3f} / "
                f"{cell(r['mean_um'], '.2f')} / {cell(r['ratio_to_baseline'], '.3f')}{what}"
            )
        lines.append(f"| {mix} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "A ratio near 1 means the 100-NN distance is the PC number density in disguise; "
        "below 1, the fine grains' arrangement brings PC grains closer than random points of "
        "the same density. Seven pastes give wide R2 intervals (docs/spacing.md), and the "
        "material curves are illustrative.",
        "",
    ]
    return lines


def plot_series(series: list[dict[str, Any]], ax=None):
    """The ratio of the 100-NN PC distance to its Poisson baseline against d_min, one line
    per paste.

    Parameters
    ----------
    series : list of dict
        The :func:`cut_entry` of each cut.
    ax : matplotlib Axes, optional
        Where to draw (a new figure if None).

    Returns
    -------
    matplotlib Axes
    """
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6, 4))
    cuts = sorted(series, key=lambda e: e["d_min_um"])
    x = [e["d_min_um"] for e in cuts]
    for mix in cuts[0]["pastes"]:
        y = [e["pastes"][mix]["ratio_to_baseline"] for e in cuts]
        y = [math.nan if v is None else v for v in y]
        ax.plot(x, y, "o-", label=mix)
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_xticks(x, [f"{v:g}" for v in x])
    ax.set_xlabel("PSD cut d_min [µm]")
    ax.set_ylabel("100-NN PC distance / Poisson baseline")
    ax.legend(fontsize=7)
    return ax
