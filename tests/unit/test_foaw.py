"""FOAW (Eq. 2.11 window choice + Eq. 2.13 least-squares slope) against closed forms and direct evaluation."""

import math

import numpy as np
import pytest

from device.foaw import FOAW, SHORTCUT, FiniteDifference, _foaw_axis, _foaw_full, foaw_naive

T = 1e-3
D = 6e-4


def run(est, ys):
    """Feed rows of ys (N, dims) and return velocities (N, dims) and windows (N, dims)."""
    vs, ns = [], []
    for row in ys.tolist():
        vs.append(est.update(tuple(row)))
        ns.append(est.last_window)
    return np.array(vs), np.array(ns)


def ls_weights(n):
    """Weights w_i of Eq. 2.13: v = Σ w_i y_{k−i}."""
    i = np.arange(n + 1)
    return (n - 2 * i) / (T * n * (n + 1) * (n + 2) / 6.0)


def test_ramp_gives_exact_velocity_and_longest_window():
    t = np.arange(3000) * T
    v_true = np.array([0.05, -0.02, 0.0])
    ys = 0.01 + t[:, None] * v_true[None, :]
    est = FOAW(dims=3)
    est.reset(tuple(ys[0]))
    vs, ns = run(est, ys[1:])
    # after the start-up history (n_max samples) is flushed, every axis sees the pure ramp
    np.testing.assert_allclose(vs[200:], np.broadcast_to(v_true, vs[200:].shape), rtol=1e-9, atol=1e-12)
    assert (ns[200:] == 100).all()


def test_constant_start_gives_zero_not_a_spike():
    for dims in (2, 3):  # generic kernel and the 3-axis fast path
        est = FOAW(dims=dims)
        vs, ns = run(est, np.full((30, dims), 0.037))
        assert np.all(vs == 0.0)
        est.reset()  # restart: the next sample refills the history
        vs, ns = run(est, np.full((30, dims), -0.02))
        assert np.all(vs == 0.0) and np.all(ns == 100)
    # a ramp starting from a far-from-zero position: the estimate never exceeds the true speed
    est = FOAW(dims=1)
    ys = 0.08 + 0.03 * np.arange(400)[:, None] * T
    vs, _ = run(est, ys)
    assert abs(vs[0, 0]) < 1e-12
    assert np.all(np.abs(vs) <= 0.03 * (1 + 1e-9))


def test_sinusoid_with_bounded_noise_within_derived_bound():
    """|v̂ − v| ≤ d Σ|w_i| + (max|x''|/2) Σ|w_i|(iT)².

    v̂ = Σ w_i y_{k−i}; the weights sum to 0 and are exact on lines, so with the Taylor remainder
    |x_{k−i} − x_k + iT x'_k| ≤ max|x''| (iT)²/2 and |c| ≤ d the error is bounded as above."""
    rng = np.random.default_rng(1)
    A, w = 0.02, 2 * math.pi * 1.0
    t = np.arange(4000) * T
    x = A * np.sin(w * t)
    y = x + rng.uniform(-D, D, t.size)
    est = FOAW(dims=1)
    est.reset((float(y[0]),))
    vs, ns = run(est, y[1:, None])
    v_true = A * w * np.cos(w * t[1:])
    M2 = A * w * w
    k0 = 101  # once the start-up fill has left the longest window
    errs = np.abs(vs[k0:, 0] - v_true[k0:])
    bounds = []
    for n in ns[k0:, 0]:
        wi = ls_weights(n)
        i = np.arange(n + 1)
        bounds.append(D * np.abs(wi).sum() + 0.5 * M2 * np.sum(np.abs(wi) * (i * T) ** 2))
    assert np.all(errs <= np.array(bounds))
    assert errs.max() < 0.06  # with n ≥ 50 the bound itself stays below 6 cm/s
    fd, _ = run(FiniteDifference(dims=1), y[1:, None])
    rms_foaw = np.sqrt(np.mean(errs**2))
    rms_fd = np.sqrt(np.mean((fd[k0:, 0] - v_true[k0:]) ** 2))
    assert rms_foaw < rms_fd / 20


def test_velocity_step_shrinks_window_then_grows_back():
    v1, v2, k_step = 0.01, 0.10, 500
    k = np.arange(1200)
    y = np.where(k < k_step, v1 * k * T, v1 * k_step * T + v2 * (k - k_step) * T)
    est = FOAW(dims=1)
    est.reset((0.0,))
    vs, ns = run(est, y[1:, None])
    ns, vs = ns[:, 0], vs[:, 0]
    idx = k[1:]
    before = (idx > 150) & (idx <= k_step)
    assert (ns[before] == 100).all()
    np.testing.assert_allclose(vs[before], v1, rtol=1e-9)
    after = (idx > k_step) & (idx <= k_step + 100)
    assert ns[after].min() == 50  # windows spanning the kink fail the ±d test
    k_min = idx[after][np.argmin(ns[after])]
    regrow = (idx >= k_min) & (idx <= k_step + 100)
    assert np.all(np.diff(ns[regrow]) >= 0)  # then it grows back ...
    late = idx > k_step + 100
    assert (ns[late] == 100).all()  # ... to the longest window, with the new exact slope
    np.testing.assert_allclose(vs[late], v2, rtol=1e-9)


@pytest.mark.parametrize("first_failure", [False, True])
def test_incremental_equals_direct_evaluation_every_sample(first_failure):
    rng = np.random.default_rng(7 + first_failure)
    N = 1500
    vel = np.repeat(rng.normal(0, 0.08, N // 100 + 1), 100)[:N]  # piecewise-constant velocity
    x = np.cumsum(vel) * T + 0.02 * np.sin(np.arange(N) * T * 9)
    y = x + rng.uniform(-D, D, N) * rng.uniform(0.3, 1.2)
    est = FOAW(dims=1, first_failure=first_failure)
    est.reset((float(y[0]),))
    vs, ns = run(est, y[1:, None])
    hist = np.concatenate([np.full(100, y[0]), y])  # the start-up fill
    windows = set()
    for k in range(1, N):
        h = hist[k : k + 101]  # y_{k-100} .. y_k
        v_ref, n_ref = foaw_naive(h, 50, 100, D, T=T, first_failure=first_failure, return_window=True)
        assert ns[k - 1, 0] == n_ref, k
        assert vs[k - 1, 0] == pytest.approx(v_ref, rel=1e-9, abs=1e-12)
        slope = np.polyfit(np.arange(n_ref + 1) * T, h[-(n_ref + 1) :], 1)[0]
        assert vs[k - 1, 0] == pytest.approx(slope, rel=1e-9, abs=1e-9)
        windows.add(n_ref)
    assert 50 in windows and 100 in windows and len(windows) > 10  # the signal exercised the range


def test_axes_are_independent_and_match_single_axis():
    rng = np.random.default_rng(3)
    ys = np.cumsum(rng.normal(0, 2e-5, (600, 3)), axis=0) + rng.uniform(-D, D, (600, 3))
    v3, n3 = run(FOAW(dims=3), ys)
    for a in range(3):
        v1, n1 = run(FOAW(dims=1), ys[:, a : a + 1])
        np.testing.assert_array_equal(v3[:, a], v1[:, 0])
        np.testing.assert_array_equal(n3[:, a], n1[:, 0])


def test_finite_difference_is_backward_difference():
    ys = np.array([[0.0, 1.0], [0.001, 0.5], [0.003, 0.5]])
    vs, _ = run(FiniteDifference(dims=2), ys)
    np.testing.assert_allclose(vs, [[0.0, 0.0], [1.0, -500.0], [2.0, 0.0]])


@pytest.mark.parametrize(
    "kwargs, field",
    [({"n_min": 0}, "n_min"), ({"n_max": 10}, "n_max"), ({"d": -1.0}, "d"), ({"T": 0.0}, "T"), ({"d": math.nan}, "d")],
)
def test_bad_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        FOAW(**kwargs)


@pytest.mark.parametrize("scale", [0.0, 0.1, 0.5, 0.8, 0.9, 1.0, 2.0, 4.0])
def test_fast_path_equals_the_full_pass_to_the_bit(scale):
    """`_foaw_axis` takes a shortcut when the history stays within SHORTCUT·d of y_k (every window passes);
    on histories spread around that bound (uniform within ±scale·d/4, so differences up to scale·d/2) its
    velocity and window equal the full pass exactly."""
    d, n_min, n_max = 6e-4, 50, 100
    rng = np.random.default_rng(int(scale * 100))
    fast_taken = 0
    for trial in range(300):
        buf = 0.01 + rng.uniform(-1, 1, 2 * (n_max + 1)) * scale * d / 4
        if trial % 3 == 0:  # quantised readings (exact repeats, as encoders give)
            buf = np.round(buf / 1e-6) * 1e-6
        base = n_max + 1 + int(rng.integers(0, n_max))
        for ff in (False, True):
            a = _foaw_axis(buf, base, n_min, n_max, d, 1e-3, ff)
            b = _foaw_full(buf, base, n_min, n_max, d, 1e-3, ff)
            assert a == b
        fast_taken += bool(np.all(np.abs(buf[base - n_max : base] - buf[base]) <= SHORTCUT * d))
    # the shortcut is exercised: always when the spread is well inside the bound, never when far outside
    if scale <= 0.8:  # differences within 0.8 · d/2 < SHORTCUT · d
        assert fast_taken == 300
    if scale >= 4.0:
        assert fast_taken == 0
