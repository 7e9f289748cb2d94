"""Time against N: the placement (1e4 to 2e6 spheres) and the dense algorithm (1e3 to 1e6),
with the exponent of a power law fitted to each.

Run: ``python benchmarks/bench_scaling.py [--plot FILE.png] [--max-rsa N] [--max-dense N]``
(writes benchmarks/results/scaling.json). Log-normal radii (median 1 um, sigma 0.3, seed 0)
in a box with walls sized for the solid fraction asked: 0.35 for the placement (blind draws
and free-region sampling both at work near the end), 0.55 for the dense algorithm. One run per
N (the largest take tens of seconds); the exponent is fitted to N >= 1e4.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import RESULTS, write

from cempack.simulation.packing import pack_spheres

RSA_N = [10_000, 30_000, 100_000, 300_000, 1_000_000, 2_000_000]
DENSE_N = [1_000, 3_000, 10_000, 30_000, 100_000, 300_000, 1_000_000]


def _radii(n: int) -> np.ndarray:
    return np.random.default_rng(0).lognormal(0.0, 0.3, n)


def _box(r: np.ndarray, fraction: float) -> float:
    return float((4.0 / 3.0 * np.pi * np.sum(r**3) / fraction) ** (1.0 / 3.0))


def _fit(rows: list[dict]) -> dict:
    big = [r for r in rows if r["n"] >= 10_000]
    if len(big) < 2:
        return {}
    slope, icpt = np.polyfit(np.log10([r["n"] for r in big]), np.log10([r["s"] for r in big]), 1)
    return {"exponent": float(slope), "log10_prefactor": float(icpt), "fitted_from_n": 10_000}


def run(algorithm: str, sizes: list[int], fraction: float) -> dict:
    pack_spheres(_radii(500), _box(_radii(500), fraction), algorithm=algorithm)  # compile
    rows = []
    for n in sizes:
        r = _radii(n)
        L = _box(r, fraction)
        t0 = time.perf_counter()
        p = pack_spheres(r, L, algorithm=algorithm, seed=0, on_jam="stop")
        s = time.perf_counter() - t0
        rows.append(
            {"n": n, "s": s, "placed": int(p.n), "fraction": float(p.packing_fraction),
             "per_million_s": s / n * 1e6}
        )  # fmt: skip
        print(f"{algorithm} N = {n:>9,}: {s:7.2f} s, fraction {p.packing_fraction:.4f}", flush=True)
    return {"fraction_asked": fraction, "runs": rows, "fit": _fit(rows)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plot", default=str(RESULTS / "scaling.png"))
    ap.add_argument("--max-rsa", type=int, default=RSA_N[-1])
    ap.add_argument("--max-dense", type=int, default=DENSE_N[-1])
    a = ap.parse_args()
    res = {
        "rsa": run("rsa", [n for n in RSA_N if n <= a.max_rsa], 0.35),
        "dense": run("dense", [n for n in DENSE_N if n <= a.max_dense], 0.55),
    }
    for k, v in res.items():
        if v["fit"]:
            print(f"{k}: time ~ N^{v['fit']['exponent']:.2f}")
    import matplotlib

    matplotlib.use("Agg")  # a script, not the library: it picks its backend
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 3.6), dpi=110)
    for k, v in res.items():
        n = np.array([r["n"] for r in v["runs"]])
        s = np.array([r["s"] for r in v["runs"]])
        lab = f"{k} (fraction {v['fraction_asked']:g})"
        if v["fit"]:
            lab += f": N^{v['fit']['exponent']:.2f}"
        ax.loglog(n, s, "o-", label=lab)
    ax.set_xlabel("spheres N")
    ax.set_ylabel("wall time [s], 2 threads")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.plot)
    res["plot"] = a.plot
    res["command"] = "python benchmarks/bench_scaling.py"
    print(f"wrote {write('scaling', res)} and {a.plot}")


if __name__ == "__main__":
    main()
