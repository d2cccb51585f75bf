"""Velocity estimation: First-Order Adaptive Windowing (FOAW) and a plain finite difference.

FOAW (Janabi-Sharifi, Hayward & Chen, IEEE TCST 8(6), 2000; thesis §2.2.1.2.1, Eq. 2.7–2.13) is written
by hand here because no maintained library implements it.

Definition used (the thesis text, tested against `foaw_naive`):
  * for every window n in [n_min, n_max] take the end-fit line through y_k and y_{k−n}; the window passes
    when every sample in between lies within ±d of that line (Eq. 2.11);
  * the longest passing window is chosen (Eq. 2.11, n = max{…}); if even n_min fails, n_min is used.
    `first_failure=True` instead stops growing at the first failing window (the step list under
    Eq. 2.12), keeping the last passing one;
  * velocity = least-squares slope over the n+1 samples of that window (Eq. 2.13)
        v = (n Σ_{i=0}^{n} y_{k−i} − 2 Σ_{i=0}^{n} i·y_{k−i}) / (T n(n+1)(n+2)/6).
  * start-up: the history is filled with the first sample (so a constant start gives 0, not a spike).

Cheaper than the naive O(n²) check: the end-fit line has per-sample slope s_n = (y_k − y_{k−n})/n and
value y_k − s_n j at lag j, so "|y_{k−j} − (y_k − s_n j)| ≤ d for all 0 < j < n" is equivalent to
    max_{0<j<n} (y_k − y_{k−j} − d)/j  ≤  s_n  ≤  min_{0<j<n} (y_k − y_{k−j} + d)/j .
Both bounds are running max/min over j, so one pass j = 1..n_max decides every window; the sums of
Eq. 2.13 are accumulated in the same pass (taken relative to y_k, which leaves the slope unchanged since
the weights n − 2i sum to zero, and avoids cancellation).  Once the bounds cross no longer window can
pass, so the pass stops early.  The history is a doubled ring buffer (each sample written at p and p+L)
so the window is one contiguous run; the kernel is numba, compiled/warmed at construction.  A shortcut
comes first: a history within 0.45·d of y_k (a still or slow axis, the plane's z) passes every window, and
its sums need no bounds (`_foaw_axis`; the same result to the bit).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from device.contract import T as SAMPLE_T

SHORTCUT = 0.45  # the fast path's bound as a fraction of d (any value < 1/2 is exact; see _foaw_axis)


@njit(cache=True)
def _foaw_axis(buf, base, n_min, n_max, d, T, first_failure):
    """One axis: y_{k−j} = buf[base − j].  Returns (velocity, window).

    Fast path first: when every |diff_j| = |y_k − y_{k−j}| ≤ q = SHORTCUT·d (j ≤ n_max, SHORTCUT < 1/2) every
    window passes and the full pass below would pick n_max: for j < n the bounds are
    (diff_j − d)/j ≤ (q − d)/j ≤ (q − d)/n < −q/n ≤ s_n, and likewise s_n ≤ q/n < (d − q)/n ≤ (diff_j + d)/j,
    with a margin of (d − 2q)/n (10 % of d/n: far beyond rounding), and lo < 0 < hi never cross.  Its sums are
    accumulated in the same order, so the result is the same to the bit.  Otherwise (leaving as soon as one
    sample is further) the full pass."""
    yk = buf[base]
    q = SHORTCUT * d
    s0 = 0.0
    s1 = 0.0
    for n in range(1, n_max + 1):
        e = buf[base - n] - yk
        if abs(e) > q:
            break
        s0 += e
        s1 += n * e
    else:
        n = n_max
        return (n * s0 - 2.0 * s1) / (T * n * (n + 1) * (n + 2) / 6.0), n
    return _foaw_full(buf, base, n_min, n_max, d, T, first_failure)


@njit(cache=True)
def _foaw_full(buf, base, n_min, n_max, d, T, first_failure):
    """The full pass of `_foaw_axis` (the running bounds of the module docstring)."""
    yk = buf[base]
    lo = -math.inf
    hi = math.inf
    s0 = 0.0  # Σ_{i=0}^{n} (y_{k−i} − y_k)
    s1 = 0.0  # Σ_{i=0}^{n} i (y_{k−i} − y_k)
    best_n = n_min
    best_s0 = 0.0
    best_s1 = 0.0
    for n in range(1, n_max + 1):
        e = buf[base - n] - yk
        s0 += e
        s1 += n * e
        if n >= n_min:
            s = -e / n
            if lo <= s <= hi:
                best_n = n
                best_s0 = s0
                best_s1 = s1
            else:
                if n == n_min:
                    best_s0 = s0
                    best_s1 = s1
                if first_failure:
                    break
        diff = -e
        a = (diff - d) / n
        b = (diff + d) / n
        if a > lo:
            lo = a
        if b < hi:
            hi = b
        if lo > hi and n >= n_min:
            break
    n = best_n
    v = (n * best_s0 - 2.0 * best_s1) / (T * n * (n + 1) * (n + 2) / 6.0)
    return v, n


# Kernel state (few arrays: numba's per-argument dispatch cost matters at this scale):
#   buf (dims, 2L) doubled ring buffer; st int64 [head, n_min, n_max, first_failure, started, n per axis...];
#   par float64 [d, T].
_ST_WINDOWS = 5


@njit(cache=True, inline="always")
def _advance(buf, st):
    head = st[0] + 1
    if head >= buf.shape[1] // 2:
        head = 0
    st[0] = head
    return head


@njit(cache=True, inline="always")
def _push_axis(buf, st, par, a, head, x):
    """Write sample x of axis a at ring position head (both copies; whole history at start-up), estimate."""
    L = buf.shape[1] // 2
    if st[4] == 0:
        buf[a, :] = x
    buf[a, head] = x
    buf[a, head + L] = x
    v, n = _foaw_axis(buf[a], head + L, st[1], st[2], par[0], par[1], st[3] != 0)
    st[_ST_WINDOWS + a] = n
    return v


@njit(cache=True)
def _update3(buf, st, par, x0, x1, x2):
    head = _advance(buf, st)
    v = (
        _push_axis(buf, st, par, 0, head, x0),
        _push_axis(buf, st, par, 1, head, x1),
        _push_axis(buf, st, par, 2, head, x2),
    )
    st[4] = 1
    return v


@njit(cache=True)
def _update_any(buf, st, par, sample, out):
    head = _advance(buf, st)
    for a in range(buf.shape[0]):
        out[a] = _push_axis(buf, st, par, a, head, sample[a])
    st[4] = 1


def _check_params(n_min: int, n_max: int, d: float, T: float, dims: int) -> None:
    if int(n_min) != n_min or n_min < 1:
        raise ValueError(f"n_min: must be an integer ≥ 1, got {n_min!r}")
    if int(n_max) != n_max or n_max < n_min:
        raise ValueError(f"n_max: must be an integer ≥ n_min ({n_min}), got {n_max!r}")
    if not (math.isfinite(d) and d >= 0.0):
        raise ValueError(f"d: noise bound must be finite and ≥ 0 m, got {d!r}")
    if not (math.isfinite(T) and T > 0.0):
        raise ValueError(f"T: sampling period must be finite and > 0 s, got {T!r}")
    if int(dims) != dims or dims < 1:
        raise ValueError(f"dims: must be an integer ≥ 1, got {dims!r}")


class FOAW:
    """Per-axis FOAW velocity estimator for the 1 kHz loop (Eq. 2.11 window choice, Eq. 2.13 slope).

    Parameters
    ----------
    n_min, n_max : int
        Window bounds in samples (thesis: 50, 100).
    d : float
        Noise bound of the position samples, m (thesis: 0.6 mm).
    T : float
        Sampling period, s.
    dims : int
        Number of axes.
    first_failure : bool
        False (default): the longest passing window (Eq. 2.11).  True: stop at the first failing window
        (the step list under Eq. 2.12).  Both readings are explained in docs/method.md §3.
    """

    def __init__(
        self,
        n_min: int = 50,
        n_max: int = 100,
        d: float = 6e-4,
        T: float = SAMPLE_T,
        dims: int = 3,
        first_failure: bool = False,
    ):
        _check_params(n_min, n_max, d, T, dims)
        self.n_min, self.n_max, self.d, self.T, self.dims = int(n_min), int(n_max), float(d), float(T), int(dims)
        self.first_failure = bool(first_failure)
        self._buf = np.zeros((self.dims, 2 * (self.n_max + 1)))
        self._st = np.zeros(_ST_WINDOWS + self.dims, dtype=np.int64)
        self._st[1:4] = (self.n_min, self.n_max, int(self.first_failure))
        self._par = np.array([self.d, self.T])
        self._sample = np.zeros(self.dims)
        self._v = np.zeros(self.dims)
        if self.dims == 3:
            self.update = self._update3  # type: ignore[method-assign,assignment]  # the loop's case: floats in, tuple out, no array glue
        self.update((0.0,) * self.dims)  # compile / warm the kernel now, not at the first servo step
        self._st[4] = 0

    def reset(self, first_sample: tuple[float, ...] | None = None) -> None:
        """Start-up: fill the whole history with the first sample (now, or at the next update if None)."""
        self._st[4] = 0
        self._st[_ST_WINDOWS:] = self.n_max
        if first_sample is not None:
            if len(first_sample) != self.dims:
                raise ValueError(f"first_sample: expected {self.dims} values, got {len(first_sample)}")
            self._buf[:, :] = np.asarray(first_sample, dtype=float)[:, None]
            self._st[4] = 1

    def update(self, sample: tuple[float, ...]) -> tuple[float, ...]:
        """Push one position sample and estimate the velocity (Eq. 2.13).

        Parameters
        ----------
        sample : tuple of float
            Position per axis, m.

        Returns
        -------
        tuple of float
            Velocity per axis, m/s.
        """
        s = self._sample
        for a in range(self.dims):
            s[a] = sample[a]
        _update_any(self._buf, self._st, self._par, s, self._v)
        return tuple(self._v.tolist())

    def _update3(self, sample: tuple[float, float, float]) -> tuple[float, float, float]:
        return _update3(self._buf, self._st, self._par, sample[0], sample[1], sample[2])

    @property
    def last_window(self) -> tuple[int, ...]:
        """Window length n chosen per axis at the last update (samples)."""
        return tuple(self._st[_ST_WINDOWS:].tolist())


def foaw_naive(
    history: np.ndarray,
    n_min: int,
    n_max: int,
    d: float,
    *,
    T: float,
    first_failure: bool = False,
    return_window: bool = False,
):
    """Direct O(n²) FOAW on `history` (oldest first, history[-1] = y_k, at least n_max+1 samples).

    Checks Eq. 2.11 window by window with numpy and returns the Eq. 2.13 slope (and the window if
    `return_window`).  Written plainly, as the thesis would; the reference for tests and the bench.
    """
    _check_params(n_min, n_max, d, T, 1)
    y = np.asarray(history, dtype=float)[::-1]
    if y.ndim != 1 or y.size < n_max + 1:
        raise ValueError(f"history: need a 1-D array of at least n_max+1 = {n_max + 1} samples")
    chosen = n_min
    for n in range(n_min, n_max + 1):
        i = np.arange(1, n)
        line = y[0] + (y[n] - y[0]) * i / n
        if np.all(np.abs(y[i] - line) <= d):
            chosen = n
        elif first_failure:
            break
    n = chosen
    i = np.arange(n + 1)
    v = (n * np.sum(y[: n + 1]) - 2.0 * np.sum(i * y[: n + 1])) / (T * n * (n + 1) * (n + 2) / 6.0)
    return (float(v), n) if return_window else float(v)


class FiniteDifference:
    """Backward finite difference v = (y_k − y_{k−1}) / T (Eq. 2.9), same interface as FOAW."""

    def __init__(self, T: float = SAMPLE_T, dims: int = 3):
        _check_params(1, 1, 0.0, T, dims)
        self.T, self.dims = float(T), int(dims)
        self._prev: tuple[float, ...] | None = None
        self.last_window = (1,) * self.dims

    def reset(self, first_sample: tuple[float, ...]) -> None:
        if len(first_sample) != self.dims:
            raise ValueError(f"first_sample: expected {self.dims} values, got {len(first_sample)}")
        self._prev = tuple(float(v) for v in first_sample)

    def update(self, sample: tuple[float, ...]) -> tuple[float, ...]:
        if self._prev is None:
            self.reset(sample)
        prev, inv_T = self._prev, 1.0 / self.T
        self._prev = tuple(sample)
        return tuple([(s - p) * inv_T for s, p in zip(sample, prev)])  # type: ignore[arg-type]  # set by reset
