"""The physics checks of issue 13, measured: saturation, jamming, relaxation.

Run: ``python benchmarks/bench_trust.py [--part saturation jamming timing lognormal relax]``
(writes benchmarks/results/trust.json).

- saturation: equal spheres in a periodic box, about 10,000 per run, 8 seeds: the placement's
  saturation density (mean +- standard error) and the spheres an independent check at the
  Voronoi vertices of the centres still fits (scipy, shares nothing with the placement).
- jamming: 20 runs of 1000 equal spheres at an unreachable target (0.70): jamming fraction,
  contact number of the non-rattlers and rattler share (cempack.simulation.packing.contact_network).
- timing: the dense algorithm at an unreachable target for 1000, 2000 and 4000 spheres.
- lognormal: log-normal radii against Desmond and Weeks (PRE 90, 022204, 2014).
- relax: near-contact fractions of dense packings at 0.30 and 0.45, before and after the
  hard-sphere Monte Carlo relaxation.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import write
from scipy.spatial import cKDTree

from cempack.simulation.packing import contact_network, pack_spheres, verify_packing
from cempack.simulation.packing.verify import free_voronoi_vertices


def saturation(seeds: int = 8) -> dict:
    L, r = 24.0, 0.5  # about 10,140 spheres at saturation
    runs = []
    for s in range(seeds):
        t = time.perf_counter()
        p = pack_spheres(np.full(12000, r), L, boundary="periodic", seed=s, on_jam="stop")
        runs.append(
            {
                "seed": s,
                "n": p.n,
                "fraction": p.packing_fraction,
                "criterion": p.jam["criterion"],
                "proven": p.jam["proven"],
                "unresolved_volume_um3": p.stats["unresolved_volume_um3"],
                "spheres_that_still_fit": len(free_voronoi_vertices(p.positions, r, L)),
                "seconds": time.perf_counter() - t,
            }
        )
        print(runs[-1], flush=True)
    f = np.array([x["fraction"] for x in runs])
    return {
        "runs": runs,
        "mean": float(f.mean()),
        "standard_error": float(f.std(ddof=1) / np.sqrt(f.size)),
        "reference": "0.38413 (Zhang and Torquato, PRE 88, 053312, 2013)",
    }


def _jam(n: int, seed: int, target: float, sigma: float = 0.0) -> dict:
    rng = np.random.default_rng(seed)
    radii = 0.5 * np.exp(rng.normal(0.0, sigma, n)) if sigma else np.full(n, 0.5)
    L = float((np.sum(4 / 3 * np.pi * radii**3) / target) ** (1 / 3))
    t = time.perf_counter()
    p = pack_spheres(radii, L, boundary="periodic", algorithm="dense", seed=seed, on_jam="stop")
    dt = time.perf_counter() - t
    net = contact_network(p.positions, p.radii, L, "periodic", gap=1e-3)
    d = radii - radii.mean()
    delta = float(np.sqrt(np.mean(d**2)) / radii.mean())
    skew = float(np.mean(d**3) / np.mean(d**2) ** 1.5) if sigma else 0.0
    return {
        "n": n,
        "seed": seed,
        "target": target,
        "sigma": sigma,
        "fraction": p.packing_fraction,
        "converged": p.jam["converged"] if p.jam else None,
        "bracket": p.jam["bracket"] if p.jam else None,
        "contact_number": net.contact_number,
        "rattler_fraction": net.rattler_fraction,
        "overlap_free": verify_packing(p.positions, p.radii, L, "periodic").ok,
        "steps": p.stats["steps"],
        "seconds": dt,
        "desmond_weeks": 0.634 + 0.0658 * delta + 0.0857 * skew * delta**2,
    }


def jamming(runs: int = 20) -> dict:
    out = []
    for s in range(runs):
        out.append(_jam(1000, s, 0.70))
        print(out[-1], flush=True)
    z = np.array([x["contact_number"] for x in out])
    ratt = np.array([x["rattler_fraction"] for x in out])
    f = np.array([x["fraction"] for x in out])
    return {
        "runs": out,
        "fraction": [float(f.min()), float(f.mean()), float(f.max())],
        "contact_number": [float(z.min()), float(z.mean()), float(z.max())],
        "rattler_fraction": [float(ratt.min()), float(ratt.mean()), float(ratt.max())],
        "reference": "O'Hern et al., PRE 68, 011306 (2003): phi_J about 0.639, z = 6",
    }


def timing() -> dict:
    out = []
    for n in (1000, 2000, 4000):
        for s in range(2):
            out.append(_jam(n, s, 0.70))
            print(out[-1], flush=True)
    return {"runs": out}


def lognormal() -> dict:
    out = []
    for sigma in (0.1, 0.2, 0.3, 0.4):
        for s in range(3):
            out.append(_jam(1000, s, 0.80, sigma))
            print(out[-1], flush=True)
    return {"runs": out}


def relax() -> dict:
    from cempack.simulation.packing import relax_sweeps

    out = []
    for phi in (0.30, 0.45):
        radii = np.full(2000, 0.5)
        L = float((np.sum(4 / 3 * np.pi * radii**3) / phi) ** (1 / 3))
        for s in range(2):
            p = pack_spheres(radii, L, boundary="periodic", algorithm="dense", seed=s)
            before = contact_network(p.positions, p.radii, L, "periodic", gap=0.01)
            t = time.perf_counter()
            q = relax_sweeps(p, seed=s)  # the default 500 sweeps
            dt = time.perf_counter() - t
            after = contact_network(q.positions, q.radii, L, "periodic", gap=0.01)
            d0, _ = cKDTree(p.positions, boxsize=L).query(p.positions, k=2)
            d1, _ = cKDTree(q.positions, boxsize=L).query(q.positions, k=2)
            out.append(
                {
                    "phi": phi,
                    "seed": s,
                    "near_contact_before": before.near_contact_fraction,
                    "near_contact_after": after.near_contact_fraction,
                    "mean_nn_distance_before_D": float(d0[:, 1].mean()),
                    "mean_nn_distance_after_D": float(d1[:, 1].mean()),
                    "acceptance": q.stats["relaxation"]["acceptance"],
                    "seconds": dt,
                }
            )
            print(out[-1], flush=True)
    return {
        "runs": out,
        "reference": "equilibrium hard spheres: near-contact (1 %) about 16 % and 40 %, mean "
        "nearest-neighbour distance 1.050 and 1.019 D at 0.30 and 0.45 (Torquato, Lu and "
        "Rubinstein 1990)",
    }


PARTS = {
    "saturation": saturation,
    "jamming": jamming,
    "timing": timing,
    "lognormal": lognormal,
    "relax": relax,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", nargs="+", choices=list(PARTS), default=list(PARTS))
    args = ap.parse_args()
    res = {name: PARTS[name]() for name in args.part}
    print(write("trust" if len(args.part) == len(PARTS) else "trust_" + "_".join(args.part), res))


if __name__ == "__main__":
    main()
