"""Helpers shared by the benchmarks: machine description, repeated timings and JSON output."""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
#: Runs of each timing (benchmarks quote min and median).
REPEAT = 3


def times(fn, repeat: int = REPEAT) -> dict:
    """``fn()`` run ``repeat`` times: the min, median and every wall time (s)."""
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return {"min_s": min(ts), "median_s": statistics.median(ts), "all_s": ts}


def machine() -> dict:
    """What the numbers were measured on."""
    import numba
    import numpy

    return {
        "cpus": os.cpu_count(),
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
    }


def write(name: str, data: dict) -> Path:
    """Write ``benchmarks/results/NAME.json`` with the machine and a timestamp."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / f"{name}.json"
    payload = {
        "benchmark": name,
        "when": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "machine": machine(),
        **data,
    }
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")  # renamed into place whole
    tmp.write_text(json.dumps(payload, indent=2) + "\n")
    os.replace(tmp, out)
    return out
