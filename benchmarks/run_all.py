"""Every performance benchmark in one go: ``make bench``.

Run: ``python benchmarks/run_all.py [--only NAME ...] [--with dense trust spacing_fine]``.
Runs each benchmark script as its own process (one after the other, so they do not compete
for the cores), then writes

* ``benchmarks/results/bench.json``: the machine (CPUs, those this process may use, numba
  threads), the versions, the git commit, and per benchmark its command, wall time, exit
  code, the last lines it printed and the JSON it wrote;
* ``benchmarks/results/bench.md``: the same as a markdown table.

Benchmarks never assert; a failed one is recorded with its exit code and the others go on.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from _common import RESULTS, machine

HERE = Path(__file__).resolve().parent
#: (name, arguments, the JSON file it writes)
BENCHMARKS = [
    ("optimize", ["bench_optimize.py"], "optimize.json"),
    ("pack", ["bench_pack.py", "--no-small"], "pack.json"),
    ("threads", ["bench_threads.py", "M_C28_0.60"], "threads.json"),
    ("shared", ["bench_shared.py"], "shared.json"),
    ("spacing", ["bench_spacing.py", "M_C28_0.60"], "spacing.json"),
    ("clearance", ["bench_clearance.py"], "clearance_d3_box1000.json"),
]
#: Long ones (each many minutes on 2 cores), run on request.
LONG = {
    "dense": ("dense", ["bench_dense.py", "--models-only"], "dense.json"),
    "trust": ("trust", ["bench_trust.py"], "trust.json"),
    "spacing_fine": ("spacing_fine", ["bench_spacing_fine.py"], "spacing_fine_d1_box500.json"),
}


def _versions() -> dict:
    import numba
    import numpy
    import pyarrow
    import scipy

    import cempack

    return {
        "cempack": cempack.__version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "pyarrow": pyarrow.__version__,
    }


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=HERE, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=HERE, capture_output=True, text=True,
        ).stdout.strip()  # fmt: skip
        return out + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", help="run only these benchmarks")
    ap.add_argument(
        "--with", nargs="*", default=[], choices=sorted(LONG), dest="long",
        help="also these long ones (the dense models, the physics checks)",
    )  # fmt: skip
    args = ap.parse_args(argv)
    todo = BENCHMARKS + [LONG[n] for n in args.long]
    if args.only:
        todo = [b for b in todo if b[0] in args.only]
    from cempack.limits import available_cpus

    rows = []
    for name, cmd, result in todo:
        print(f"== {name}: python benchmarks/{' '.join(cmd)}", flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, str(HERE / cmd[0]), *cmd[1:]], cwd=HERE, capture_output=True,
            text=True,
        )  # fmt: skip
        wall = time.perf_counter() - t0
        tail = (proc.stdout + proc.stderr).strip().splitlines()[-6:]
        print("\n".join(tail), flush=True)
        data = None
        if proc.returncode == 0 and (RESULTS / result).is_file():
            data = json.loads((RESULTS / result).read_text(encoding="utf-8"))
        rows.append(
            {
                "name": name,
                "command": f"python benchmarks/{' '.join(cmd)}",
                "wall_s": wall,
                "returncode": proc.returncode,
                "last_lines": tail,
                "result_file": f"benchmarks/results/{result}",
                "result": data,
            }
        )
    info = {
        "when": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "commit": _commit(),
        "machine": {**machine(), "cpus_available": available_cpus()},
        "versions": _versions(),
        "benchmarks": rows,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "bench.json").write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
    m = info["machine"]
    lines = [
        f"# cempack benchmarks, {info['when']}",
        "",
        f"commit {info['commit']}; {m['cpus_available']} of {m['cpus']} CPUs available, "
        f"numba threads {m['numba_threads']}; {m['platform']}; "
        + ", ".join(f"{k} {v}" for k, v in info["versions"].items()),
        "",
        "| benchmark | command | wall [s] | exit | what it printed last |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        last = " / ".join(s.strip() for s in r["last_lines"][-3:]).replace("|", "\\|")
        lines.append(
            f"| {r['name']} | `{r['command']}` | {r['wall_s']:.1f} | {r['returncode']} | {last} |"
        )
    (RESULTS / "bench.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"wrote {RESULTS / 'bench.json'} and {RESULTS / 'bench.md'}")
    return 0 if all(r["returncode"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
