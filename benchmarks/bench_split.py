"""The split placement (algorithm ``split``, Dask tasks per subdomain) against the
single-machine placement on the same radii: the paper paste M_C28_0.60 in its box at
d_min 6 um (about 3.6e5 particles), walls, 1 um lattice.

Run: ``python benchmarks/bench_split.py [--d-min 6] [--workers 2] [--parts 2] [--d-max 250]``
(writes benchmarks/results/split_parts<parts>.json). Per run: wall time, candidates per
sphere, solid fraction, the mean distance to the nearest neighbour and the share of spheres
within 0.1 um of a neighbour, overlaps by the independent check. The two placements sample
close but not equal ensembles (docs/placement.md), so their statistics are compared, not
their packings. ``--d-max 250`` keeps the paper's 1000 um box with the PSDs cut at 250 um,
so that ``--parts 4`` (subdomains of 250 um) is possible.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from _common import write
from scipy.spatial import cKDTree

ROOT = Path(__file__).resolve().parents[1]


def _row(name, pk, wall):
    from cempack.simulation.packing import verify_packing

    t = cKDTree(pk.positions)
    d, j = t.query(pk.positions, k=2)
    gap = d[:, 1] - pk.radii - pk.radii[j[:, 1]]
    chk = verify_packing(pk.positions, pk.radii, pk.box_edge, pk.boundary)
    row = {
        "placement": name,
        "n_placed": pk.n,
        "n_requested": pk.n_requested,
        "solid_fraction": pk.packing_fraction,
        "seconds": wall,
        "attempts_per_sphere": pk.stats["attempts_per_sphere"],
        "nn_mean_um": float(d[:, 1].mean()),
        "share_within_0.1um": float((gap < 0.1).mean()),
        "overlapping_pairs": chk.n_overlapping_pairs,
    }
    print(
        f"{name}: {pk.n:,}/{pk.n_requested:,} placed, {wall:.1f} s, "
        f"{row['attempts_per_sphere']:.1f} candidates per sphere, NN {row['nn_mean_um']:.3f} um, "
        f"within 0.1 um {row['share_within_0.1um']:.4f}, overlaps {chk.n_overlapping_pairs}"
    )
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--d-min", type=float, default=6.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--parts", type=int, default=2)
    ap.add_argument("--d-max", type=float, default=None, help="PSD cut at the top (um)")
    args = ap.parse_args()
    from dataclasses import replace

    from cempack.io import load_pack_config
    from cempack.simulation import PackOptions, simulate

    spec, mix, _ = load_pack_config(ROOT / "examples" / "paper" / "M_C28_0.60.toml")
    opts = replace(PackOptions.from_spec(spec), d_min=args.d_min, on_jam="stop")
    if args.d_max is not None:  # the paper's box of several d_max: subdomains side by side
        opts = replace(opts, d_max=args.d_max, box_edge=1000.0)
    rows = []
    runs = [("rsa (one machine)", opts)]
    for sched in ("serial", "local"):
        split = {"resolution": 1.0, "parts": args.parts, "scheduler": sched,
                 "workers": args.workers}  # fmt: skip
        runs.append((f"split, {sched}", replace(opts, algorithm="split", options=split)))
    for name, o in runs:
        t = time.perf_counter()
        pk = simulate(mix, o).packing
        rows.append(_row(name, pk, time.perf_counter() - t))
    L = pk.box_edge
    out = write(f"split_parts{args.parts}", {"d_min_um": args.d_min, "d_max_um": args.d_max,
                "box_edge_um": L, "parts": args.parts, "workers": args.workers,
                "rows": rows})  # fmt: skip
    print(f"wrote {out}")


if __name__ == "__main__":
    sys.exit(main())
