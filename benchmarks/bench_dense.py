"""The dense packing (FIRE) on the paper's pastes and on model systems.

Run: ``python benchmarks/bench_dense.py [--mixes M_C28_0.60 ...] [--algorithms dense auto]
[--d-min 3] [--models-only | --no-models]`` (writes benchmarks/results/dense.json, or
dense_dmin<d>.json with --d-min).

1. Paper scale: each paste (``examples/paper/*.toml``: PD from Table 4, d_min 6 um, 1000 um
   cube, walls) packed by each algorithm; fraction reached vs requested, FIRE steps, wall time,
   overlaps counted by :func:`cempack.simulation.packing.verify_packing` (independent of the
   algorithm).
2. Models: the densest fraction the algorithm reaches (bisection of the radius scale from an
   unreachable target) for equal spheres and for 70/30 binary mixtures of size ratio 10,
   periodic boxes.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np
from _common import write

ROOT = Path(__file__).resolve().parents[1]

from cempack.io import load_pack_config  # noqa: E402
from cempack.simulation.packing import pack_spheres, verify_packing  # noqa: E402
from cempack.workflows.pipeline import pack_options, run_pack  # noqa: E402

PASTES = [
    "M_C28_0.60",
    "M_C26_0.60",
    "M_C22_0.60",
    "M_C20_0.60",
    "M_C26_0.64",
    "M_C22_0.76",
    "M_C20_0.84",
]


def paper_scale(names: list[str], algorithms: list[str], d_min: float | None) -> list[dict]:
    rows = []
    for name in names:
        spec, mix, _ = load_pack_config(ROOT / "examples" / "paper" / f"{name}.toml")
        upd = {}
        if d_min is not None:
            upd["d_min"] = d_min
        for alg in algorithms:
            opts = {**pack_options(spec), **upd, "algorithm": alg}
            if alg == "dense":
                opts["resolution"] = None  # dense positions are continuous
            run = run_pack(mix, **opts)
            pk = run.packing
            chk = verify_packing(pk.positions, pk.radii, pk.box_edge, pk.boundary)
            st = pk.stats
            row = {
                "mix": name,
                "algorithm": alg,
                "algorithm_used": st.get("algorithm", "rsa"),
                "d_min_um": opts["d_min"],
                "n_requested": run.population.n,
                "n_placed": pk.n,
                "requested_solid_fraction": run.population.target_fraction,
                "realised_solid_fraction": pk.packing_fraction,
                "placed_by_random_placement": st.get("placed_by_random_placement", pk.n),
                "placed_by_dense": st.get("placed_by_dense", 0),
                "fire_steps": st.get("steps"),
                "neighbour_list_builds": st.get("neighbour_list_builds"),
                "partial_list_updates": st.get("partial_list_updates"),
                "seconds_dense_start": st.get("start_seconds"),
                "seconds_dense_by_part": st.get("seconds_by_part"),
                "seconds_random_placement": st.get("random_placement", {}).get(
                    "wall_time_s", st.get("wall_time_s") if alg == "rsa" else None
                ),
                "seconds_placement": run.timings["placement"],
                "seconds_total": run.timings["total"],
                "overlaps": chk.n_overlapping_pairs,
                "outside": chk.n_outside,
            }
            rows.append(row)
            print(
                f"{name} {alg:5s}: {pk.n:,}/{run.population.n:,} particles, solid fraction "
                f"{pk.packing_fraction:.4f}/{run.population.target_fraction:.4f}, "
                f"{row['placed_by_dense']:,} by dense ({row['fire_steps']} steps), "
                f"{run.timings['total']:.1f} s, overlaps {chk.n_overlapping_pairs}, "
                f"outside {chk.n_outside}",
                flush=True,
            )
    return rows


def _densest(radii: np.ndarray, seed: int) -> dict:
    """Ask for 0.90 (unreachable): the bisection gives the densest fraction it reaches."""
    L = float((np.sum(4 / 3 * np.pi * radii**3) / 0.90) ** (1 / 3))
    t0 = time.perf_counter()
    p = pack_spheres(radii, L, boundary="periodic", algorithm="dense", seed=seed, on_jam="stop")
    t = time.perf_counter() - t0
    ok = verify_packing(p.positions, p.radii, L, "periodic").ok
    return {"fraction": p.packing_fraction, "seconds": t, "steps": p.stats["steps"], "ok": ok}


def models() -> list[dict]:
    out = []
    cases = {
        "equal spheres, N=1000": np.full(1000, 0.5),
        "binary 70/30 by volume, ratio 10, N=8591": np.concatenate(
            [np.full(20, 5.0), np.full(8571, 0.5)]
        ),
    }
    for label, radii in cases.items():
        for seed in range(3):
            r = _densest(radii, seed)
            out.append({"system": label, "seed": seed, **r})
            print(
                f"{label}, seed {seed}: densest {r['fraction']:.4f} "
                f"({r['steps']} steps, {r['seconds']:.1f} s, overlap-free {r['ok']})",
                flush=True,
            )
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mixes", nargs="*", default=PASTES)
    ap.add_argument("--algorithms", nargs="*", default=["dense", "auto"])
    ap.add_argument("--d-min", type=float, default=None, help="override d_min (um)")
    ap.add_argument("--models-only", action="store_true")
    ap.add_argument("--no-models", action="store_true")
    args = ap.parse_args()
    data: dict = {}
    if not args.no_models:
        data["models"] = models()
    if not args.models_only:
        data["paper_scale"] = paper_scale(args.mixes, args.algorithms, args.d_min)
    data["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    name = "dense" if args.d_min is None else f"dense_dmin{args.d_min:g}"
    print(f"peak memory {data['peak_rss_mb']:.0f} MB -> {write(name, data)}")


if __name__ == "__main__":
    sys.exit(main())
