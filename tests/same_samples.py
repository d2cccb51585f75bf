"""The compiled step against the reference loop: the same samples in every simulated channel (t_cpu, the
wall clock, is the only channel that may differ), NaNs in the same places, the rest within 1e-9."""

from __future__ import annotations

import numpy as np

from device.recorder import COL

STABLE = [i for i in range(len(COL)) if i != COL["t_cpu"]]  # t_cpu is the only non-simulated channel


def assert_same_samples(fast: np.ndarray, ref: np.ndarray) -> None:
    """Same shape, NaN where the other is NaN, and max |fast − ref| ≤ 1e-9 over the stable channels."""
    assert fast.shape == ref.shape
    a, b = fast[:, STABLE], ref[:, STABLE]
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(a)
    assert np.max(np.abs(a[ok] - b[ok])) <= 1e-9
