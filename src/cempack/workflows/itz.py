"""The interfacial transition zone of a paste around an aggregate grain (``cempack itz``).

A run config's paste is packed around its ``[[pack.inclusions]]`` (or one inclusion of the
diameter given, at the box centre) for several seeds; each packing gives the profiles against
the distance from the aggregate surface
(:func:`cempack.simulation.spacing.profiles.inclusion_profiles`) and the ITZ width, where a
profile returns within 5 % of the bulk. The study reports every width and first-layer number
as the mean and the seed-to-seed standard deviation, since one packing's width is mostly its
noise (docs/spacing.md, "Profiles around an aggregate").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CempackError

__all__ = ["ItzStudy", "run_itz", "itz_setup", "itz_study", "ITZ_KEYS"]

#: The profiles whose ITZ width the study reports.
ITZ_KEYS = ("solid_fraction", "pc_share", "pc_number_density", "number_density")


def _mean_sd(values: list[float]) -> dict[str, float]:
    """Mean and sample standard deviation of the finite values, and how many were finite."""
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    return {
        "mean": float(v.mean()) if v.size else math.nan,
        "sd": float(v.std(ddof=1)) if v.size > 1 else math.nan,
        "n_finite": int(v.size),
    }


@dataclass(frozen=True)
class ItzStudy:
    """Profiles around an aggregate for several seeds.

    Attributes
    ----------
    seeds : list of int
        The seeds packed.
    profiles : list of SurfaceProfiles
        One per seed.
    inclusions : list of list of float
        The inclusions, rows (x, y, z, r) in um.
    packings : list of dict
        Per seed: particles placed, solid fraction of the paste, seconds.
    files : dict of str to Path
        What was written.
    """

    seeds: list[int]
    profiles: list[Any]
    inclusions: list[list[float]]
    packings: list[dict[str, Any]]
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def widths(self) -> dict[str, dict[str, float]]:
        """Per profile, the ITZ width's mean and seed-to-seed sd (um); a seed whose profile
        does not return within its depth counts as not finite."""
        return {k: _mean_sd([p.itz_width_um[k] for p in self.profiles]) for k in ITZ_KEYS}

    @property
    def width_of_mean(self) -> dict[str, float]:
        """Per profile, the ITZ width of the seed-mean relative profile (um): the noise of
        one packing's slabs, often near the 5 % tolerance itself, falls as 1/sqrt(seeds)."""
        from ..simulation.spacing.profiles import itz_width

        t = self.profiles[0].t_um
        return {k: itz_width(t, self.mean_profile(k)[0], 1.0) for k in ITZ_KEYS}

    @property
    def first_layer(self) -> dict[str, dict[str, float]]:
        """Per first-layer number (:attr:`SurfaceProfiles.first_layer`), mean and sd."""
        keys = self.profiles[0].first_layer.keys()
        return {k: _mean_sd([p.first_layer[k] for p in self.profiles]) for k in keys}

    def mean_profile(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        """Mean and seed-to-seed sd per slab of the profile ``key`` over its bulk value.

        Parameters
        ----------
        key : str
            A profile of :class:`~cempack.simulation.spacing.profiles.SurfaceProfiles`
            (``solid_fraction``, ``pc_share``, ``pc_number_density``, ``number_density``).

        Returns
        -------
        mean, sd : ndarray
        """
        rel = np.array([np.asarray(getattr(p, key)) / p.bulk[key] for p in self.profiles])
        sd = rel.std(axis=0, ddof=1) if len(rel) > 1 else np.full(rel.shape[1], np.nan)
        return rel.mean(axis=0), sd

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly record: seeds, inclusions, widths, first layer, every profile."""
        return {
            "seeds": self.seeds,
            "inclusions_um": self.inclusions,
            "itz_width_um": self.widths,
            "itz_width_of_mean_profile_um": self.width_of_mean,
            "first_layer": self.first_layer,
            "packings": self.packings,
            "profiles": [p.to_dict() for p in self.profiles],
            "files": {k: str(v) for k, v in self.files.items()},
        }

    def table(self) -> tuple[list[str], list[list[str]]]:
        """Columns and rows: per slab the mean relative profiles (over the bulk) +- sd."""
        p0 = self.profiles[0]
        cols = ["t [um]", "solid fraction / bulk", "PC share / bulk", "PC centres / bulk"]
        parts = [self.mean_profile(k) for k in ("solid_fraction", "pc_share", "pc_number_density")]
        rows = []
        for i, t in enumerate(p0.t_um):
            cells = [f"{m[i]:.3f} +- {s[i]:.3f}" for m, s in parts]
            rows.append([f"{t:g}-{t + p0.bin_um:g}", *cells])
        return cols, rows

    def plot(self, ax: Any = None) -> Any:
        """The mean relative profiles with their seed-to-seed sd as bands, and the 5 % band.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (default: a new figure's).

        Returns
        -------
        matplotlib Axes
        """
        from ..simulation.spacing.profiles import ITZ_TOLERANCE

        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(6, 3.6)).subplots()
        p0 = self.profiles[0]
        t = np.asarray(p0.t_um) + p0.bin_um / 2
        for key, label in (("solid_fraction", "solid fraction"), ("pc_share", "PC share of solids"),
                           ("number_density", "grain centres per um3")):  # fmt: skip
            m, s = self.mean_profile(key)
            ax.plot(t, m, marker=".", label=label)
            if np.isfinite(s).all():
                ax.fill_between(t, m - s, m + s, alpha=0.2)
        ax.axhspan(1 - ITZ_TOLERANCE, 1 + ITZ_TOLERANCE, color="0.9", zorder=0)
        ax.set_xlabel("distance from the aggregate surface (um)")
        ax.set_ylabel("over the bulk value")
        ax.set_title(f"{len(self.seeds)} seeds, mean +- sd")
        ax.legend(fontsize=8)
        return ax


def itz_setup(
    config: str | Path, seed: int | None = None, diameter: float | None = None
) -> tuple[Any, Any]:
    """The mix and packing options of an ITZ study of ``config``: the config's inclusions,
    or one of ``diameter`` (um) at the box centre; refused when neither gives one.

    Parameters
    ----------
    config : str or Path
        A run or packing config.
    seed : int, optional
        First seed (default: the config's).
    diameter : float, optional
        One inclusion of this diameter, for a config without one.

    Returns
    -------
    mix : Mix
    options : PackOptions
    """
    from ..io import load_pack_config
    from ..simulation.pack_label_measure import PackOptions

    spec, mix, _ = load_pack_config(config)
    opts = PackOptions.from_spec(spec).with_seed(seed)
    if diameter is not None:
        if opts.inclusions:
            raise CempackError(
                "the config has [[pack.inclusions]] already; leave out --diameter or them"
            )
        if not (isinstance(diameter, (int, float)) and math.isfinite(diameter) and diameter > 0):
            raise CempackError(f"--diameter must be a positive size in um, got {diameter!r}")
        return mix, replace(opts, inclusions=({"diameter": float(diameter), "centre": None},))
    if not opts.inclusions:
        raise CempackError(
            "no aggregate to pack around: add [[pack.inclusions]] (diameter, centre) to the "
            "config or give --diameter"
        )
    return mix, opts


def run_itz(
    config: str | Path,
    out: str | Path | None = None,
    *,
    seeds: int = 5,
    seed: int | None = None,
    diameter: float | None = None,
    bin_um: float = 2.0,
    depth_um: float | None = None,
    n_points: int = 200_000,
    threads: int | None = None,
    max_memory_gb: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> ItzStudy:
    """Pack the config's paste around its aggregate for ``seeds`` seeds and profile each.

    Parameters
    ----------
    config : str or Path
        A run or packing config (``[pack]``, a mix).
    out : str or Path, optional
        Output folder (``itz.json``, ``itz_profiles.csv``, ``itz_profiles.png``,
        ``itz_section.png``), written as one unit; None: nothing written.
    seeds : int
        Packings, seeds ``seed, seed + 1, ...``.
    seed : int, optional
        First seed (default: the config's).
    diameter : float, optional
        One inclusion of this diameter (um) at the box centre, for a config without one.
    bin_um, depth_um, n_points
        As for :func:`~cempack.simulation.spacing.profiles.inclusion_profiles`.
    threads, max_memory_gb
        As for :func:`~cempack.simulation.simulate`.
    progress : callable, optional
        ``progress(text)`` before each seed.

    Returns
    -------
    ItzStudy
    """
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= 100:
        raise CempackError(f"--seeds must be a whole number from 1 to 100, got {seeds!r}")
    mix, opts = itz_setup(config, seed, diameter)
    profile = {"bin_um": bin_um, "depth_um": depth_um, "n_points": n_points}
    study, last = itz_study(mix, opts, seeds, profile, threads, max_memory_gb, progress)
    if out is None:
        return study
    return replace(study, files=_write(study, last, Path(out)))


def itz_study(
    mix: Any,
    opts: Any,
    seeds: int,
    profile: dict[str, Any] | None = None,
    threads: int | None = None,
    max_memory_gb: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[ItzStudy, Any]:
    """Pack ``mix`` with ``opts`` (which hold the inclusions) for seeds ``opts.seed, ...``
    and profile each packing around its inclusions.

    Parameters
    ----------
    mix : Mix
        The paste.
    opts : PackOptions
        Its packing, with ``inclusions``.
    seeds : int
        Packings.
    profile : dict, optional
        Keywords of :func:`~cempack.simulation.spacing.profiles.inclusion_profiles`
        (``bin_um``, ``depth_um``, ``n_points``).
    threads, max_memory_gb
        As for :func:`~cempack.simulation.simulate`.
    progress : callable, optional
        ``progress(text)`` before each seed.

    Returns
    -------
    study : ItzStudy
    last : Simulation
        The last seed's packing (for a section picture).
    """
    from ..simulation.pack_label_measure import simulate
    from ..simulation.spacing.profiles import inclusion_profiles

    kw = dict(profile or {})
    profiles, packings, used, last = [], [], [], None
    for s in range(opts.seed, opts.seed + seeds):
        if progress is not None:
            progress(f"seed {s} ({s - opts.seed + 1} of {seeds})")
        sim = simulate(mix, replace(opts, seed=s), threads=threads, max_memory_gb=max_memory_gb)
        pk = sim.packing
        profiles.append(
            inclusion_profiles(
                pk.positions, pk.radii, sim.is_pc, pk.inclusions, pk.box_edge,
                periodic=pk.boundary == "periodic", seed=s, **kw,
            )
        )  # fmt: skip
        packings.append(
            {"seed": s, "n_placed": pk.n, "solid_fraction": pk.packing_fraction,
             "jammed": pk.jammed, "seconds": sim.timings["total"]}
        )  # fmt: skip
        used.append(s)
        last = sim
    return ItzStudy(used, profiles, last.packing.inclusions.tolist(), packings), last


def _write(study: ItzStudy, sim: Any, out: Path) -> dict[str, Path]:
    """The study's files, written into ``out`` as one unit."""
    from .._files import OutputFolder
    from ..interfaces.plots import plot_cross_section, save_figure
    from ..io import write_json, write_text

    with OutputFolder(out) as d:
        cols, rows = study.table()
        lines = [",".join(cols)] + [",".join(r) for r in rows]
        paths = {
            "profiles_csv": write_text(d / "itz_profiles.csv", "\n".join(lines) + "\n"),
            "profiles_png": save_figure(study.plot(), d / "itz_profiles.png"),
        }
        pk = sim.packing
        ax = plot_cross_section(
            pk.positions, pk.radii, sim.material, pk.box_edge, z=float(pk.inclusions[0, 2]),
            names=list(sim.population.materials), inclusions=pk.inclusions,
        )  # fmt: skip
        paths["section_png"] = save_figure(ax, d / "itz_section.png")
        record = study.to_dict()
        record["files"] = sorted(["itz.json", *(p.name for p in paths.values())])
        paths["json"] = write_json(d / "itz.json", record)
    return {k: out / p.name for k, p in paths.items()}
