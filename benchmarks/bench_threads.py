"""Speed-up of the placement with 1 vs 2 (or N) threads at paper scale.

Run: ``python benchmarks/bench_threads.py [MIX ...] [--repeat 3]`` (writes
benchmarks/results/threads.json). Each thread count is timed ``repeat`` times, the counts
taking turns so that a drift of the machine's speed hits them alike; the speed-up is taken
from the minima (the median is recorded too). Checks on the way that the packings are
identical for every thread count.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numba
import numpy as np
from _common import write

from cempack.io import load_pack_config
from cempack.simulation.packing import pack_spheres
from cempack.simulation.population import build_population

ROOT = Path(__file__).resolve().parents[1]


def main(names: list[str], repeat: int) -> None:
    threads = sorted({1, numba.config.NUMBA_NUM_THREADS})
    rows = []
    for name in names:
        spec, mix, _ = load_pack_config(ROOT / "examples" / "paper" / f"{name}.toml")
        pop = build_population(mix, spec.packing_density, d_min=spec.d_min)
        pack_spheres(pop.radii[:2000], pop.box_edge, resolution=spec.resolution)  # warm up
        times, packs = {t: [] for t in threads}, {}
        for _ in range(repeat):
            for th in threads:
                t0 = time.perf_counter()
                packs[th] = pack_spheres(
                    pop.radii,
                    pop.box_edge,
                    seed=0,
                    resolution=spec.resolution,
                    on_jam="stop",
                    threads=th,
                )
                times[th].append(time.perf_counter() - t0)
        same = all(np.array_equal(packs[threads[0]].positions, packs[t].positions) for t in threads)
        p = packs[threads[-1]]
        row = {
            "mix": name,
            "n": p.n,
            "seconds": {str(t): times[t] for t in threads},
            "min_s": {str(t): min(times[t]) for t in threads},
            "median_s": {str(t): statistics.median(times[t]) for t in threads},
            "speedup": min(times[threads[0]]) / min(times[threads[-1]]),
            "speedup_of_medians": statistics.median(times[threads[0]])
            / statistics.median(times[threads[-1]]),
            "identical": same,
            "tracked_attempt_share": p.stats["tracked_attempts"] / p.stats["attempts"],
        }
        rows.append(row)
        print(
            f"{name}: {p.n:,} particles; "
            + ", ".join(
                f"{t} thread(s) {min(times[t]):.2f} s (median {statistics.median(times[t]):.2f})"
                for t in threads
            )
            + f"; speed-up x{row['speedup']:.2f} (of medians "
            f"x{row['speedup_of_medians']:.2f}); identical: {same}; share of attempts in "
            f"free-region sampling {row['tracked_attempt_share']:.2f}",
            flush=True,
        )
    print(write("threads", {"threads": threads, "repeat": repeat, "rows": rows}))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mixes", nargs="*", default=["M_C28_0.60", "M_C26_0.64", "M_C22_0.60"])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    main(args.mixes, args.repeat)
