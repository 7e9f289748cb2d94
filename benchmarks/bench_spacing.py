"""The k-NN PC spacing at paper scale: the cell-list kernel against scipy's k-d tree, and the
whole ``cempack spacing`` command against the ``cempack pack`` of the same paste.

Run: ``python benchmarks/bench_spacing.py [MIX]`` (default M_C28_0.60; writes
benchmarks/results/spacing.json). Min and median of 3 each; checks on the way that both
methods give the same statistics.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import times, write

from cempack.io import read_particles
from cempack.simulation.spacing import knn_spacing

ROOT = Path(__file__).resolve().parents[1]
CLI = str(Path(sys.executable).with_name("cempack"))


def main(name: str) -> None:
    cfg = ROOT / "examples" / "paper" / f"{name}.toml"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "pack"
        pack = times(
            lambda: subprocess.run(
                [CLI, "pack", str(cfg), "--out", str(out), "--json"],
                check=True,
                capture_output=True,
            )
        )
        cmd = times(
            lambda: subprocess.run(
                [CLI, "spacing", str(out), "--json"], check=True, capture_output=True
            )
        )
        parts = read_particles(out / "particles.parquet", material=False)
        L = float(json.loads((out / "summary.json").read_text())["box_edge_um"])
    sel = parts["is_pc"]
    x, r = parts["positions"][sel], parts["radii"][sel]
    res = {}
    for method in ("cells", "tree"):
        knn_spacing(x[:5000], 100, box_edge=L, radii=r[:5000], method=method)  # compile/warm
        got = {}

        def run(method=method, got=got):
            got["r"] = knn_spacing(x, 100, box_edge=L, radii=r, method=method)

        res[method] = times(run)
        res[method]["mean_um"] = got["r"].mean
        res[method]["guarded_mean_um"] = got["r"].guarded["mean_um"]
    same = abs(res["cells"]["mean_um"] - res["tree"]["mean_um"]) <= 1e-9 * res["tree"]["mean_um"]
    data = {
        "mix": name,
        "n_pc": int(x.shape[0]),
        "k": 100,
        "knn_spacing": res,
        "same_statistics": bool(same),
        "cli_pack": pack,
        "cli_spacing": cmd,
        "spacing_over_pack_median": cmd["median_s"] / pack["median_s"],
        "command": "python benchmarks/bench_spacing.py " + name,
    }
    path = write("spacing", data)
    print(f"{name}: {x.shape[0]:,} PC particles, k = 100")
    for m in ("cells", "tree"):
        print(f"  knn_spacing {m}: min {res[m]['min_s']:.2f} s, median {res[m]['median_s']:.2f} s")
    print(
        f"  cempack pack {pack['min_s']:.2f}/{pack['median_s']:.2f} s, cempack spacing "
        f"{cmd['min_s']:.2f}/{cmd['median_s']:.2f} s (min/median), ratio "
        f"{data['spacing_over_pack_median']:.2f}; same statistics: {same}"
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "M_C28_0.60")
