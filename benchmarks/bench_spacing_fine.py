"""The k-NN PC spacing of a packing with the fine PSD (issue 29, target 2): the paper paste
M_C28_0.60 packed as the study packs it at a small d_min, then the 100-NN statistics of its
PC particles by the cell kernel (min and median of 3).

Run: ``python benchmarks/bench_spacing_fine.py [--d-min 1] [--box 500] [--workers 2]``
(writes benchmarks/results/spacing_fine_d<d_min>_box<box>.json). The paper's own box at
d_min 1 um (``--box 1000``, 2.2e7 particles) takes about 10 min to pack on 2 cores; the
500 um box (2.9e6) about 1 min. The placement is timed once, for the record only.
"""

from __future__ import annotations

import argparse
import time

from _common import times, write

from cempack.simulation import PackOptions, simulate
from cempack.simulation.spacing import knn_spacing
from cempack.workflows.paper import paper_mix, paper_pack_options, paper_pastes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--d-min", type=float, default=1.0)
    ap.add_argument("--box", type=float, default=500.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--mix", default="M_C28_0.60")
    args = ap.parse_args()
    paste = {p.mix: p for p in paper_pastes()}[args.mix]
    opts = PackOptions.from_dict(paper_pack_options(paste, box_edge=args.box, d_min=args.d_min))
    t0 = time.perf_counter()
    sim = simulate(paper_mix(paste), opts)
    pack_s = time.perf_counter() - t0
    pk = sim.packing
    x, r = pk.positions[sim.is_pc], pk.radii[sim.is_pc]
    knn_spacing(x[:5000], 100, box_edge=pk.box_edge, radii=r[:5000], workers=args.workers)
    got = {}

    def run() -> None:
        got["r"] = knn_spacing(x, 100, box_edge=pk.box_edge, radii=r, workers=args.workers)

    spacing = times(run)
    res = got["r"]
    n_pc = int(x.shape[0])
    data = {
        "mix": args.mix,
        "d_min_um": args.d_min,
        "box_edge_um": pk.box_edge,
        "n_particles": int(pk.n),
        "n_pc": n_pc,
        "k": 100,
        "workers": args.workers,
        "pack_s": pack_s,
        "spacing": spacing,
        "us_per_point_thread": spacing["min_s"] * args.workers / n_pc * 1e6,
        "mean_um": res.mean,
        "command": (
            f"python benchmarks/bench_spacing_fine.py --d-min {args.d_min:g} --box {args.box:g} "
            f"--workers {args.workers} --mix {args.mix}"
        ),
    }
    path = write(f"spacing_fine_d{args.d_min:g}_box{args.box:g}", data)
    print(
        f"{args.mix} at d_min {args.d_min:g} um, box {pk.box_edge:g} um: {pk.n:,} particles "
        f"({n_pc:,} PC), packed in {pack_s:.1f} s; 100-NN spacing min {spacing['min_s']:.2f} s, "
        f"median {spacing['median_s']:.2f} s on {args.workers} threads "
        f"({data['us_per_point_thread']:.2f} us per point per thread); mean {res.mean:.4f} um"
    )
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
