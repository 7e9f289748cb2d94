"""Speed of the CPM combination grid: the paper's five materials on a 2 % simplex grid.

Run: ``python benchmarks/bench_optimize.py`` (writes benchmarks/results/optimize.json).
"""

from __future__ import annotations

import time

from _common import write

from cempack.mix.materials import Mix
from cempack.mix.optimize import combination_grid, simplex_grid
from cempack.workflows.paper import load_paper_materials


def main() -> None:
    mats = load_paper_materials()
    combination_grid(mats, 0.25, 9.0)  # compile the kernels once
    t0 = time.perf_counter()
    grid = simplex_grid(len(mats), 0.02)
    t_grid = time.perf_counter() - t0
    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        res = combination_grid(mats, 0.02, 9.0)
        runs.append(time.perf_counter() - t0)
    ev = Mix(mats, [0.2] * 5).evaluator()
    best = min(runs)
    data = {
        "n_materials": len(mats),
        "step": 0.02,
        "n_blends": int(grid.shape[0]),
        "n_classes": int(ev.d.size),
        "seconds_enumerate": t_grid,
        "seconds_grid_total_best_of_3": best,
        "blends_per_second": grid.shape[0] / best,
        "densest": res.table(1)[0],
    }
    path = write("optimize", data)
    print(
        f"{data['n_blends']:,} blends x {data['n_classes']} classes: {best:.2f} s "
        f"({data['blends_per_second']:,.0f} blends/s); enumeration {t_grid:.2f} s -> {path}"
    )


if __name__ == "__main__":
    main()
