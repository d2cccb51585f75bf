"""Real-time block (Eq. 2.25–2.29): recover known m, q from noisy clocks; incremental equals batch."""

import math

import numpy as np
import pytest

from device.realtime import RealTimeFit, fit_realtime

T = 1e-3


def clocks(m, q, n, jitter, rng, t0=0.0):
    t_sim = t0 + np.arange(n) * T
    return t_sim, m * t_sim + q + rng.uniform(-jitter, jitter, n)


@pytest.mark.parametrize("m, q", [(1.0, 0.0), (1.0213, 0.37), (0.998, -2.5)])
def test_recovers_known_slope_and_offset_within_ls_standard_error(m, q):
    rng = np.random.default_rng(0)
    n, jitter = 10_000, 5e-5
    t_sim, t_real = clocks(m, q, n, jitter, rng)
    m_hat, q_hat = fit_realtime(t_sim, t_real)
    sigma = jitter / math.sqrt(3)  # std of U(−a, a)
    sxx = np.sum((t_sim - t_sim.mean()) ** 2)
    se_m = sigma / math.sqrt(sxx)
    se_q = sigma * math.sqrt(1 / n + t_sim.mean() ** 2 / sxx)
    assert abs(m_hat - m) < 6 * se_m
    assert abs(q_hat - q) < 6 * se_q
    ref = np.polyfit(t_sim, t_real, 1)
    assert (m_hat, q_hat) == pytest.approx(tuple(ref), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("t0", [0.0, 86_400.0])  # a CPU clock far from zero must not lose precision
def test_incremental_equals_batch_at_every_stage(t0):
    rng = np.random.default_rng(1)
    t_sim, t_real = clocks(1.013, 5.0 + t0, 20_000, 2e-4, rng, t0=t0)
    t_real[5000:5010] += 0.003  # a stall: late samples
    fit = RealTimeFit(T)
    for k, (x, y) in enumerate(zip(t_sim.tolist(), t_real.tolist()), start=1):
        fit.add(x, y)
        if k in (2, 10, 1000, 20_000):
            m, q = fit_realtime(t_sim[:k], t_real[:k])
            assert fit.m == pytest.approx(m, rel=1e-9)
            assert fit.q == pytest.approx(q, rel=1e-9, abs=1e-9)
            assert fit.dt_real == pytest.approx(m * T, rel=1e-9)
    assert fit.n == 20_000


def test_before_two_samples_and_bad_input():
    fit = RealTimeFit()
    assert math.isnan(fit.m)
    fit.add(1.0, 2.0)
    assert math.isnan(fit.m) and math.isnan(fit.dt_real)
    fit.add(1.001, 2.002)
    assert fit.m == pytest.approx(2.0) and fit.q == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="^t_real:"):
        fit_realtime(np.arange(3.0), np.arange(4.0))
    with pytest.raises(ValueError, match="^t_sim:"):
        fit_realtime(np.ones(5), np.arange(5.0))
    with pytest.raises(ValueError, match="^T:"):
        RealTimeFit(0.0)
