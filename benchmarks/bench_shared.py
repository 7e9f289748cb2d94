"""The paper-scale placement on a shared machine: one other CPU-bound job running.

Run: ``python benchmarks/bench_shared.py [MIX] [--d-min UM] [--jobs N]`` (default the 2e6
particles of M_C28_0.60 at d_min 3 um, one competing job; writes
benchmarks/results/shared.json). Times the placement on one thread with the machine quiet,
with the default thread count quiet, then with the default and with an explicit thread
count for every CPU while ``N`` busy loops run (wall and CPU seconds of this process, and
the fewest threads the placement chose, ``stats['threads_fewest']``). The target of issue
16: with one competing job, no worse than twice the one-thread time.
"""

from __future__ import annotations

import argparse
import hashlib
import subprocess
import sys
import time
from pathlib import Path

from _common import write

from cempack.io import load_pack_config
from cempack.limits import available_cpus
from cempack.simulation.packing import pack_spheres
from cempack.simulation.population import build_population

ROOT = Path(__file__).resolve().parents[1]


def _timed(radii, L, resolution, threads):
    t0, c0 = time.perf_counter(), time.process_time()
    p = pack_spheres(radii, L, seed=0, resolution=resolution, on_jam="stop", threads=threads)
    return {
        "threads": threads,
        "wall_s": time.perf_counter() - t0,
        "cpu_s": time.process_time() - c0,
        "threads_fewest": p.stats.get("threads_fewest", p.stats["threads"]),
        "sha_positions": hashlib.sha256(p.positions.tobytes()).hexdigest()[:16],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mix", nargs="?", default="M_C28_0.60")
    ap.add_argument("--d-min", type=float, default=3.0)
    ap.add_argument("--jobs", type=int, default=1, help="competing busy loops")
    args = ap.parse_args()
    spec, mix, _ = load_pack_config(ROOT / "examples" / "paper" / f"{args.mix}.toml")
    pop = build_population(mix, spec.packing_density, d_min=args.d_min)
    radii, L = pop.radii, pop.box_edge
    pack_spheres(radii[:2000], L, resolution=spec.resolution)  # compile outside the timings
    runs = {"one_thread_quiet": _timed(radii, L, spec.resolution, 1)}
    runs["default_quiet"] = _timed(radii, L, spec.resolution, None)
    burners = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.jobs)
    ]
    try:
        time.sleep(1.0)
        runs["default_shared"] = _timed(radii, L, spec.resolution, None)
        runs["all_cpus_shared"] = _timed(radii, L, spec.resolution, available_cpus())
    finally:
        for b in burners:
            b.kill()
            b.wait()
    one = runs["one_thread_quiet"]["wall_s"]
    for name, r in runs.items():
        r["x_one_thread_quiet"] = r["wall_s"] / one
        print(
            f"{name}: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU, "
            f"{r['wall_s'] / one:.2f} x one thread quiet; fewest threads {r['threads_fewest']}",
            flush=True,
        )
    same = len({r["sha_positions"] for r in runs.values()}) == 1
    print(f"{args.mix} d_min {args.d_min:g} um, {radii.size:,} particles; identical: {same}")
    out = {
        "mix": args.mix,
        "d_min_um": args.d_min,
        "n": int(radii.size),
        "competing_jobs": args.jobs,
        "runs": runs,
        "identical": same,
        "target_met": bool(runs["default_shared"]["wall_s"] <= 2 * one),
    }
    print(write("shared", out))


if __name__ == "__main__":
    main()
