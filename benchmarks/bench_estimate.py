"""The memory and time estimates printed before a packing against what the packing then
takes: the paper paste M_C28_0.60 in the paper's 1000 um box at several d_min (6 um:
about 2e5 particles, 1 um: about 2.2e7), one fresh process per run so that each peak RSS
is its own.

Run: ``python benchmarks/bench_estimate.py [--d-min 6 3 2 1]`` (writes
benchmarks/results/estimate.json). Per run: the particles, the estimate of
:func:`cempack.simulation.estimate` (bytes, seconds), the peak RSS of the process
(``ru_maxrss``, imports included) and the wall time of the placement, and their ratios.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from _common import write

CONFIG = Path(__file__).resolve().parents[1] / "examples" / "paper" / "M_C28_0.60.toml"

CHILD = r"""
import json, resource, sys, time
from dataclasses import replace
from cempack.io import load_pack_config
from cempack.simulation import PackOptions, estimate, simulate
spec, mix, _ = load_pack_config(sys.argv[1])
opts = replace(PackOptions.from_spec(spec), d_min=float(sys.argv[2]))
est = estimate(mix, opts)
t0 = time.perf_counter()
sim = simulate(mix, opts)
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"d_min_um": float(sys.argv[2]), "n_placed": sim.packing.n,
                  "jammed": sim.packing.jammed, "estimate_bytes": est["bytes"],
                  "estimate_s": est["seconds"], "estimate_n": est["n_particles"],
                  "peak_rss_bytes": peak, "placement_s": sim.timings["placement"],
                  "total_s": wall}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--d-min", type=float, nargs="+", default=[6.0, 3.0, 2.0, 1.0])
    args = ap.parse_args()
    rows = []
    for d in args.d_min:
        out = subprocess.run([sys.executable, "-c", CHILD, str(CONFIG), str(d)],
                             capture_output=True, text=True, check=True)  # fmt: skip
        row = json.loads(out.stdout.strip().splitlines()[-1])
        row["memory_ratio"] = row["estimate_bytes"] / row["peak_rss_bytes"]
        row["time_ratio"] = row["estimate_s"] / row["total_s"]
        row["bytes_per_particle"] = row["peak_rss_bytes"] / max(row["n_placed"], 1)
        rows.append(row)
        print(
            f"d_min {d:g} um: {row['n_placed']:,} particles, peak {row['peak_rss_bytes'] / 1e9:.2f}"
            f" GB (estimate {row['estimate_bytes'] / 1e9:.2f}), {row['total_s']:.1f} s (estimate "
            f"{row['estimate_s']:.1f}), {row['bytes_per_particle']:.0f} B per particle"
        )
    print(write("estimate", {"config": CONFIG.name, "runs": rows}))


if __name__ == "__main__":
    main()
