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
from ..simulation.spacing.profiles import WIDTH_KEYS
from ._summary import mean_sd

__all__ = [
    "ItzStudy", "run_itz", "itz_setup", "itz_study", "paper_itz", "paper_itz_lines", "ITZ_KEYS",
    "PAPER_ITZ_BOX",
]  # fmt: skip

#: The profiles whose ITZ width the study reports: those of every profile.
ITZ_KEYS = WIDTH_KEYS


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
        return {k: mean_sd([p.itz_width_um[k] for p in self.profiles]) for k in ITZ_KEYS}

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
        return {k: mean_sd([p.first_layer[k] for p in self.profiles]) for k in keys}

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
        from ..simulation.spacing.profiles import PLOTTED, relative_axes

        ax = relative_axes(ax, "aggregate surface")
        p0 = self.profiles[0]
        t = np.asarray(p0.t_um) + p0.bin_um / 2
        for key, label in PLOTTED:
            m, s = self.mean_profile(key)
            ax.plot(t, m, marker=".", label=label)
            if np.isfinite(s).all():
                ax.fill_between(t, m - s, m + s, alpha=0.2)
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


#: The ITZ study of the paper's pastes: a periodic box of this edge (um), PSDs cut at a
#: fifth of it less (d_max = edge / 4.8: a periodic box needs every diameter <= edge / 2, and
#: the aggregate takes half the edge), one aggregate grain of half the edge at the centre.
PAPER_ITZ_BOX = 600.0


def paper_itz(
    pastes: list[Any],
    mixes: list[Any],
    pack_keys: list[dict[str, Any]],
    *,
    seeds: int = 5,
    box_edge: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The ITZ of each of the paper's pastes around one aggregate grain (``cempack paper
    --itz``): per paste the ITZ widths (of the seed-mean profile, and per seed) and the first
    layer, the paper's PD and lattice, in the periodic box of :data:`PAPER_ITZ_BOX`.

    Parameters
    ----------
    pastes : list of PaperPaste
        The pastes.
    mixes : list of Mix
        Their mixes (:func:`cempack.workflows.paper.paper_mix`).
    pack_keys : list of dict
        Their ``[pack]`` keys (:func:`cempack.workflows.paper.paper_pack_options`): PD,
        d_min, lattice; the box, its boundary, the cut and the aggregate are set here.
    seeds : int
        Packings per paste.
    box_edge : float, optional
        The periodic box (um; default :data:`PAPER_ITZ_BOX`).
    progress : callable, optional
        ``progress(text)`` before each packing.

    Returns
    -------
    dict
        ``box_edge_um``, ``d_max_um``, ``aggregate_diameter_um``, ``seeds`` and ``pastes``
        (per paste: fillers, widths, width of the mean profile, first layer, mean solid
        fraction of the paste).
    """
    from ..simulation.pack_label_measure import PackOptions

    L = PAPER_ITZ_BOX if box_edge is None else float(box_edge)
    d_max, D = L / 4.8, L / 2
    out = {"box_edge_um": L, "d_max_um": d_max, "aggregate_diameter_um": D, "seeds": seeds,
           "pastes": {}}  # fmt: skip
    for p, mix, given in zip(pastes, mixes, pack_keys, strict=True):
        keys = dict(given, seed=0, box_edge=L, boundary="periodic", d_max=d_max,
                    inclusions=({"diameter": D, "centre": None},))  # fmt: skip
        opts = PackOptions.from_dict(keys)

        def say(text: str, name: str = p.mix) -> None:
            if progress is not None:
                progress(f"ITZ of {name}, {text}")

        st, _ = itz_study(mix, opts, seeds, {"bin_um": 2.0}, progress=say)
        out["pastes"][p.mix] = {
            "fillers": [
                m.name
                for m, f in zip(mix.materials, mix.fractions, strict=True)
                if not m.is_cement and f > 0
            ],  # fmt: skip
            "itz_width_um": st.widths,
            "itz_width_of_mean_profile_um": st.width_of_mean,
            "first_layer": st.first_layer,
            "solid_fraction": float(np.mean([k["solid_fraction"] for k in st.packings])),
            "jammed_seeds": int(sum(k["jammed"] for k in st.packings)),
        }
    return out


def _um(v: float) -> str:
    """A width for the report: whole um, or 'no return' / '-' where there is none."""
    return f"{v:.0f}" if math.isfinite(v) else "-"


def paper_itz_lines(section: dict[str, Any]) -> list[str]:
    """The report's section on the ITZ of the paper's pastes (markdown lines).

    Parameters
    ----------
    section : dict
        paper.json's ``itz`` (:func:`paper_itz`).

    Returns
    -------
    list of str
    """
    lines = [
        "## The ITZ around an aggregate grain",
        "",
        f"Each paste at its PD around one aggregate grain of {section['aggregate_diameter_um']:g}"
        f" um in a periodic {section['box_edge_um']:g} um box (PSDs cut at "
        f"{section['d_max_um']:g} um), {section['seeds']} seeds. Width: where the seed-mean "
        "profile returns within 5 % of the bulk, - where it does not within the profile's depth "
        "(per seed: mean +- sd over the seeds that return, and how many do). "
        "First layer: grains within 2 um of the aggregate, their PC share by number against "
        'the bulk\'s (docs/spacing.md, "Profiles around an aggregate").',
        "",
        "| paste | fillers | width, solid fraction [um] | width, PC share [um] "
        "| grains per 1000 um2 | PC share first layer / bulk |",
        "|---|---|---|---|---|---|",
    ]
    for mix, e in section["pastes"].items():
        w, wm, fl = e["itz_width_um"], e["itz_width_of_mean_profile_um"], e["first_layer"]
        cells = []
        for key in ("solid_fraction", "pc_share"):
            cells.append(f"{_um(wm[key])} (per seed {_um(w[key]['mean'])} +- "
                         f"{_um(w[key]['sd'])}, {w[key]['n_finite']} of {section['seeds']} "
                         "return)")  # fmt: skip
        share = fl["pc_number_share"]["mean"] / fl["pc_number_share_bulk"]["mean"]
        lines.append(
            f"| {mix} | {', '.join(e['fillers'])} | {cells[0]} | {cells[1]} "
            f"| {fl['grains_per_1000um2']['mean']:.2f} | {share:.3f} |"
        )
    lines += [
        "",
        "What this shows and does not: the zone is the packing's wall effect around a sphere "
        "(no hydration, no water films, no bleeding, spherical grains); its widths have the "
        "scale of the 15-50 um measured in real concretes by backscattered-electron imaging, "
        "which says the wall effect has the right size, not that the model predicts an ITZ. "
        "PC labels are drawn at random within each size class, so any PC excess or deficit "
        "near the aggregate comes from the sizes of the cement and the fillers alone.",
        "",
    ]
    return lines
