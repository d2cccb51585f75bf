"""Closest point per servo sample: the thesis's brute force (nearest of all M stored samples, numpy) vs
aclab's exact BVH query (device/geometry.py), both called from Python as the 1 kHz loop calls them.

Path: a smooth 3-turn spiral filling a workspace-sized box (≈ 1 m long), M samples.  Queries:
  * "tracking": a tip following the path at ~0.1 m/s with a slowly varying offset within ±1.5 mm (a
    subject around a 1 mm tube, the default tube radius), 1 kHz steps;
  * "random": independent uniform points over the workspace (no warm start helps).
Timings: best batch mean of several (see per_call_us).  Exactness is checked by tests/unit/test_geometry.py.
Run: .venv/bin/python bench/bench_closest_point.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bench.header import header  # noqa: E402
from device.constraints import GuidanceConstraint, RegionalConstraint  # noqa: E402
from device.geometry import Polyline, Wall  # noqa: E402


def spiral(M: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, M)
    r = 0.3 + 0.7 * s
    return np.column_stack([0.08 * r * np.cos(6 * np.pi * s), 0.06 * r * np.sin(6 * np.pi * s)])


def tracking_queries(path: np.ndarray, n: int, rng) -> np.ndarray:
    idx = np.linspace(0.1, 0.1 + n * 1e-4 / 1.0, n) % 1.0 * (len(path) - 1)  # ~0.1 m/s along a ~1 m path
    base = path[idx.astype(int)]
    offset = 0.0015 * np.sin(np.arange(n) * 2e-3)[:, None] * np.array([[0.8, -0.6]])  # within ±1.5 mm
    return base + offset + rng.normal(0, 2e-5, (n, 2))


def per_call_us(fn, pts: np.ndarray, batch: int, reps: int) -> float:
    """Best-of-`reps` mean over consecutive batches (the machine is shared: the best batch is the one
    least disturbed; every column is measured the same way, so the ratios are fair)."""
    xs, ys = pts[:, 0].tolist(), pts[:, 1].tolist()
    best = float("inf")
    for r in range(reps):
        i0 = (r * batch) % max(1, len(xs) - batch)
        bx, by = xs[i0 : i0 + batch], ys[i0 : i0 + batch]
        t0 = time.perf_counter()
        for x, y in zip(bx, by):
            fn(x, y)
        best = min(best, (time.perf_counter() - t0) / len(bx))
    return best * 1e6


def main() -> None:
    print(header())
    rng = np.random.default_rng(0)
    print(
        f"{'M':>7} {'build ms':>9} {'brute µs':>9} {'ours track µs':>14} {'ours rand µs':>13} "
        f"{'ratio track':>12} {'ratio rand':>11}"
    )
    Polyline(spiral(100))  # load/compile the kernel outside the timings
    for M in (1_000, 10_000, 100_000):
        pts = spiral(M)
        t0 = time.perf_counter()
        poly = Polyline(pts)
        build_ms = (time.perf_counter() - t0) * 1e3
        track = tracking_queries(pts, 40_000, rng)
        rand = np.column_stack([rng.uniform(-0.09, 0.09, 40_000), rng.uniform(-0.07, 0.07, 40_000)])
        brute = per_call_us(poly.closest_bruteforce, track, 200 if M <= 10_000 else 50, 20)
        ours_t = per_call_us(poly.closest, track, 1000, 40)
        ours_r = per_call_us(poly.closest, rand, 1000, 40)
        print(
            f"{M:>7} {build_ms:>9.1f} {brute:>9.2f} {ours_t:>14.3f} {ours_r:>13.3f} "
            f"{brute / ours_t:>11.0f}× {brute / ours_r:>10.0f}×"
        )

    # the force laws as the loop calls them (guidance includes its closest-point query), M = 10k
    pts = spiral(10_000)
    track = tracking_queries(pts, 40_000, rng)
    guidance = GuidanceConstraint(Polyline(pts), 1e-3, 800.0, 2.0)
    regional = RegionalConstraint([Wall(0.0, 0.0, 1.0, 0.0)], 800.0, 2.0)
    regional.active = 0
    t_g = per_call_us(lambda x, y: guidance.force(x, y, 0.05, 0.0), track, 1000, 40)
    t_r = per_call_us(lambda x, y: regional.force(x, y, 0.05, 0.0), track, 1000, 40)
    t_0 = per_call_us(lambda x, y: None, track, 1000, 40)  # the lambda's own cost, subtracted
    print(
        f"GuidanceConstraint.force (closest + Eq. 2.16–2.18), M = 10k: {t_g - t_0:.3f} µs; "
        f"RegionalConstraint.force (Eq. 2.19): {t_r - t_0:.3f} µs"
    )


if __name__ == "__main__":
    main()
