"""Speed of the packing engine at paper scale and against the paper's algorithm.

Run: ``python benchmarks/bench_pack.py [--mixes M_C28_0.60 ...] [--small-only | --no-small]
[--d-min 3]`` (writes benchmarks/results/pack.json, or pack_dmin<d>.json with --d-min).

1. Paper scale: each of the paper's pastes (``examples/paper/*.toml``: PD from Table 4,
   d_min 6 um, 1000 um cube, walls, 1 um lattice): population + placement + labels.
2. Small N: the literal paper algorithm (tests/naive.py) against the kernel on the same radii.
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
sys.path.insert(0, str(ROOT))

from cempack.io import load_pack_config  # noqa: E402
from cempack.simulation.packing import pack_spheres, verify_packing  # noqa: E402
from cempack.workflows.pipeline import pack_options, run_pack  # noqa: E402
from tests.naive import naive_pack  # noqa: E402

PASTES = [
    "M_C28_0.60",
    "M_C26_0.60",
    "M_C22_0.60",
    "M_C20_0.60",
    "M_C26_0.64",
    "M_C22_0.76",
    "M_C20_0.84",
]


def paper_scale(names: list[str], d_min: float | None = None) -> list[dict]:
    rows = []
    for name in names:
        spec, mix, _ = load_pack_config(ROOT / "examples" / "paper" / f"{name}.toml")
        if d_min is not None:  # finer cut: more particles, placed fraction closer to PD
            spec = spec.model_copy(update={"d_min": d_min})
        run = run_pack(mix, **pack_options(spec))
        pk = run.packing
        chk = verify_packing(pk.positions, pk.radii, pk.box_edge, pk.boundary)
        t = run.timings
        # fraction reached per size class (requested vs placed particles)
        per_class = np.bincount(
            run.population.class_index[pk.index], minlength=run.population.counts.shape[0]
        )
        rows.append(
            {
                "mix": name,
                "d_min_um": spec.d_min,
                "n_requested": run.population.n,
                "n_placed": pk.n,
                "requested_solid_fraction": run.population.target_fraction,
                "realised_solid_fraction": pk.packing_fraction,
                "jammed": pk.jammed,
                "jam": pk.jam,
                "seconds_population": t["population"],
                "seconds_placement": t["placement"],
                "seconds_labels": t["labels"],
                "seconds_total": t["total"],
                "particles_per_second": pk.n / t["total"],
                "attempts_per_particle": pk.stats["attempts_per_sphere"],
                "placed_per_class": per_class.tolist(),
                "requested_per_class": run.population.counts.sum(axis=1).tolist(),
                "overlaps": chk.n_overlapping_pairs,
            }
        )
        print(
            f"{name}: {pk.n:,}/{run.population.n:,} particles, solid fraction "
            f"{pk.packing_fraction:.4f}/{run.population.target_fraction:.4f}, "
            f"{t['total']:.1f} s ({pk.n / t['total']:,.0f} particles/s, "
            f"{pk.stats['attempts_per_sphere']:.1f} attempts/particle), "
            f"overlaps {chk.n_overlapping_pairs}",
            flush=True,
        )
    return rows


def small_n() -> list[dict]:
    rng = np.random.default_rng(0)
    out = []
    for n in (200, 1000, 3000):
        radii = np.concatenate([np.full(n // 20, 2.5), rng.uniform(0.6, 1.4, n - n // 20)])
        L = (np.sum(4 / 3 * np.pi * radii**3) / 0.25) ** (1 / 3)  # 25 % solid
        pack_spheres(radii, L, seed=0)  # warm up
        t0 = time.perf_counter()
        naive_pack(radii.tolist(), L, seed=1)
        t_naive = time.perf_counter() - t0
        t0 = time.perf_counter()
        reps = 20
        for s in range(reps):
            pack_spheres(radii, L, seed=s)
        t_fast = (time.perf_counter() - t0) / reps
        out.append(
            {
                "n": n,
                "seconds_naive": t_naive,
                "seconds_kernel": t_fast,
                "speedup": t_naive / t_fast,
            }
        )
        print(
            f"N={n}: naive {t_naive:.3f} s, kernel {t_fast * 1e3:.2f} ms, x{t_naive / t_fast:,.0f}",
            flush=True,
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mixes", nargs="*", default=PASTES)
    ap.add_argument("--small-only", action="store_true")
    ap.add_argument("--no-small", action="store_true", help="skip the naive-vs-kernel part")
    ap.add_argument("--d-min", type=float, default=None, help="override d_min (um)")
    args = ap.parse_args()
    data = {} if args.no_small else {"small_n": small_n()}
    if not args.small_only:
        data["paper_scale"] = paper_scale(args.mixes, args.d_min)
    data["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    name = "pack" if args.d_min is None else f"pack_dmin{args.d_min:g}"
    print(f"peak memory {data['peak_rss_mb']:.0f} MB -> {write(name, data)}")


if __name__ == "__main__":
    main()
