"""FOAW per-sample cost for 3 axes as the 1 kHz loop calls it: aclab's one-pass numba FOAW vs the direct
O(n²) `foaw_naive` (window-by-window numpy check, as the thesis would write it) vs a finite difference.
Also the velocity RMS error on the same signal (slow 3-D sinusoid + uniform noise |c| ≤ d = 0.6 mm).
Timings: best batch mean (see best_batch_us).  Run: .venv/bin/python bench/bench_foaw.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bench.header import header  # noqa: E402
from device.foaw import FOAW, FiniteDifference, foaw_naive  # noqa: E402

T, D, N_MIN, N_MAX = 1e-3, 6e-4, 50, 100


def signal(n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * T
    amp, w = np.array([0.03, 0.02, 0.01]), np.array([2.0, 3.1, 1.3])
    x = amp * np.sin(w * t[:, None])
    return x + rng.uniform(-D, D, x.shape), amp * w * np.cos(w * t[:, None])


def best_batch_us(step, n: int, batch: int) -> float:
    """Best batch mean of step(k) over k = 0..n−1 (shared machine: the least disturbed batch; every row
    is measured the same way so the ratios are fair)."""
    best = float("inf")
    for b0 in range(0, n - batch + 1, batch):
        t0 = time.perf_counter()
        for k in range(b0, b0 + batch):
            step(k)
        best = min(best, (time.perf_counter() - t0) / batch)
    return best * 1e6


def run_estimator(est, ys: np.ndarray) -> tuple[float, np.ndarray]:
    rows = [tuple(r) for r in ys.tolist()]
    out = [None] * len(rows)

    def step(k):
        out[k] = est.update(rows[k])

    return best_batch_us(step, len(rows), 1000), np.array(out)


def run_naive(ys: np.ndarray) -> tuple[float, np.ndarray]:
    hist = np.concatenate([np.repeat(ys[:1], N_MAX, axis=0), ys])  # same start-up fill
    out = np.empty_like(ys)

    def step(k):
        h = hist[k : k + N_MAX + 1]
        for a in range(3):
            out[k, a] = foaw_naive(h[:, a], N_MIN, N_MAX, D, T=T)

    return best_batch_us(step, len(ys), 50), out


def main() -> None:
    print(header())
    rng = np.random.default_rng(0)
    ys, v = signal(20_000, rng)
    FOAW()  # compile/load the kernel outside the timings
    t_ours, v_ours = run_estimator(FOAW(N_MIN, N_MAX, D, T, dims=3), ys)
    t_fd, v_fd = run_estimator(FiniteDifference(T, dims=3), ys)
    n_naive = 400
    t_naive, v_naive = run_naive(ys[:n_naive])
    assert np.allclose(v_naive, v_ours[:n_naive], rtol=1e-9, atol=1e-12), "naive and incremental disagree"
    skip = N_MAX + 1

    def rms(vh):
        return float(np.sqrt(np.mean((vh[skip:] - v[skip : len(vh)]) ** 2))) * 1e3

    print(f"{'estimator (3 axes)':<26} {'µs/sample':>10} {'× ours':>8} {'RMS err mm/s':>13}")
    print(f"{'FOAW aclab (numba)':<26} {t_ours:>10.2f} {1.0:>8.2f} {rms(v_ours):>13.2f}")
    print(f"{'foaw_naive O(n²) numpy':<26} {t_naive:>10.1f} {t_naive / t_ours:>8.0f} {'(= ours)':>13}")
    print(f"{'FiniteDifference':<26} {t_fd:>10.2f} {t_fd / t_ours:>8.2f} {rms(v_fd):>13.2f}")


if __name__ == "__main__":
    main()
