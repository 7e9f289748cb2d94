"""The placement's exact neighbour search alone (``_locality.clearance``), on a frozen packing:
a measurement steadier than a whole placement, for comparing versions of the search.

The paper paste is packed as the study packs it; then, for each share of its spheres (largest
first, as the placement has them at that point), a grid and exclusion voxels of those spheres
are built, and uniform candidates for the next sphere's radius that the voxel test passes (as
in the placement's pretest) are searched one by one on one thread: min and median of 5.
Whole placements on this shared machine vary by 20-40 % from run to run; this loop, which
allocates nothing and runs on one thread, by 7-16 % at d_min 3 um (more in the paper's box
at d_min 1 um, whose 22 million spheres do not stay in the caches). It does not show what a
change does to the whole placement: the voxel updates, the hand-out and the threads are not
in it.

Run: ``python benchmarks/bench_clearance.py [--d-min 3] [--box 1000] [--queries 300000]``
(writes benchmarks/results/clearance_d<d_min>_box<box>.json). d_min 3 um in the paper's box
packs in about 15 s; the search loops take about 2 s each.
"""

from __future__ import annotations

import argparse

import numba as nb
import numpy as np
from _common import times, write

from cempack.simulation import PackOptions, simulate
from cempack.simulation.packing._locality import clearance
from cempack.simulation.packing._primitives import Voxels
from cempack.simulation.packing._rsa_kernels import _draw_blind, _voxel_of, place_fixed
from cempack.simulation.packing.core import linked_grid
from cempack.simulation.packing.rsa import voxel_grid
from cempack.workflows.paper import paper_mix, paper_pack_options, paper_pastes

REPEAT = 5


@nb.njit(cache=True)
def _candidates(vox, r, m, seed, L):
    """m uniform centres for radius r (walls) whose voxel is not excluded for r."""
    state = np.array([seed], dtype=np.uint64)
    out = np.empty((m, 3))
    n = 0
    while n < m:
        x, y, z = _draw_blind(state, r, L, False, 0.0)
        if vox.t[_voxel_of(x, y, z, vox.vs, vox.nv)] >= r:
            out[n, 0], out[n, 1], out[n, 2] = x, y, z
            n += 1
    return out


@nb.njit(cache=True)
def _search(grid, pos, rad, L, r, cand):
    """The exact search of every candidate; returns how many fit."""
    fit = 0
    for i in range(cand.shape[0]):
        c = clearance(cand[i, 0], cand[i, 1], cand[i, 2], r, r, pos, rad, grid, L, False)
        fit += c >= r
    return fit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--d-min", type=float, default=3.0)
    ap.add_argument("--box", type=float, default=1000.0)
    ap.add_argument("--mix", default="M_C28_0.60")
    ap.add_argument("--queries", type=int, default=300_000)
    ap.add_argument("--shares", type=float, nargs="+", default=[0.5, 0.95])
    args = ap.parse_args()
    paste = {p.mix: p for p in paper_pastes()}[args.mix]
    opts = PackOptions.from_dict(paper_pack_options(paste, box_edge=args.box, d_min=args.d_min))
    pk = simulate(paper_mix(paste), opts).packing
    order = np.argsort(-pk.radii, kind="stable")
    pos = np.ascontiguousarray(pk.positions[order])
    rad = np.ascontiguousarray(pk.radii[order])
    L = float(pk.box_edge)
    nv, vs, _ = voxel_grid(L, float(rad[-1]), 0.0, False, rad.size)
    rows = []
    for share in args.shares:
        k = int(share * rad.size)
        r = float(rad[k])
        grid = linked_grid(float(rad[0]), float(rad[-1]), L, rad.size)
        vox = Voxels(np.full(nv**3, np.inf, np.float32), nv, vs, vs)
        place_fixed(pos, rad, k, grid, vox, r, L, False)  # the first k, as if placed
        cand = _candidates(vox, r, args.queries, 1, L)
        _search(grid, pos, rad, L, r, cand[:100])  # compiled before the timing
        got: dict[str, int] = {}

        def run(grid=grid, r=r, cand=cand, got=got) -> None:
            got["fit"] = _search(grid, pos, rad, L, r, cand)

        t = times(run, REPEAT)
        rows.append(
            {
                "share_placed": share,
                "spheres_placed": k,
                "radius_um": r,
                "searches": args.queries,
                "fit": int(got["fit"]),
                **t,
                "ns_per_search": t["min_s"] / args.queries * 1e9,
            }
        )
        print(
            f"{share:.2f} of {rad.size:,} placed, r {r:.3f} um: {args.queries:,} searches, "
            f"{got['fit']:,} fit; min {t['min_s']:.3f} s, median {t['median_s']:.3f} s "
            f"({rows[-1]['ns_per_search']:.0f} ns per search, one thread)"
        )
    data = {
        "mix": args.mix,
        "d_min_um": args.d_min,
        "box_edge_um": L,
        "n_particles": int(rad.size),
        "voxels_per_axis": nv,
        "rows": rows,
        "command": (
            f"python benchmarks/bench_clearance.py --d-min {args.d_min:g} --box {args.box:g} "
            f"--mix {args.mix} --queries {args.queries} "
            f"--shares {' '.join(f'{x:g}' for x in args.shares)}"
        ),
    }
    print(f"wrote {write(f'clearance_d{args.d_min:g}_box{args.box:g}', data)}")


if __name__ == "__main__":
    main()
