"""Cohort wall time: a 2-worker Dask LocalCluster (127.0.0.1) vs the local process pool, in one run
(issue 18 §4).  Simulation only (device.virtual.cohort.simulate_cohort, no store); trial hashes compared.

    .venv/bin/python bench/bench_dask.py [--subjects 48] [--tasks 20] [--workers 2]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from backend.engine import dask_executor  # noqa: E402
from bench.header import header  # noqa: E402
from device.contract import COL  # noqa: E402
from device.default_protocol import DEFAULT_PROTOCOL  # noqa: E402
from device.virtual.cohort import simulate_cohort  # noqa: E402


def run(n: int, specs, ex) -> tuple[float, list[str]]:
    t0 = time.perf_counter()
    hashes = [
        hashlib.sha256(np.delete(a, COL["t_cpu"], axis=1).tobytes()).hexdigest()
        for _, _, a, _ in simulate_cohort(n, 1, specs, ex)
    ]
    return time.perf_counter() - t0, hashes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=48)
    ap.add_argument("--tasks", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    specs = list(DEFAULT_PROTOCOL)[: args.tasks]
    print(header())
    print(
        f"{args.subjects} subjects x {len(specs)} tasks, seed 1, {args.workers} workers; "
        f"load {os.getloadavg()[0]:.1f}, {os.cpu_count()} CPUs"
    )
    with ProcessPoolExecutor(args.workers) as ex:
        t_pool, h_pool = run(args.subjects, specs, ex)
    print(f"  local process pool: {t_pool:.1f} s wall")
    t0 = time.perf_counter()
    with dask_executor(workers=args.workers) as ex:
        t_start = time.perf_counter() - t0
        t_dask, h_dask = run(args.subjects, specs, ex)
    print(
        f"  Dask LocalCluster:  {t_dask:.1f} s wall (+ {t_start:.1f} s cluster start); "
        f"ratio {t_dask / t_pool:.2f}x; same trial hashes: {h_dask == h_pool}; load {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    main()
