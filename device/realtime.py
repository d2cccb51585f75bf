"""Real-time block (thesis §2.2.1.2.5, Eq. 2.25–2.29): how the CPU clock relates to the simulation clock.

Fit y_real = m·x_sim + q by linear least squares on A = [x_sim 1] (Eq. 2.27–2.28, solved with
numpy's lstsq instead of forming (AᵀA)⁻¹Aᵀb of Eq. 2.26); the real sampling interval is
ΔT_real = m·ΔT_sim (Eq. 2.29).  m = 1 means the loop kept real time, m > 1 that it ran slower.

`RealTimeFit` is the O(1)-per-sample version for the servo loop: running means and co-moments updated
Welford-style (no large sums that cancel over a long trial), giving the same m, q as the batch fit.
"""

from __future__ import annotations

import math

import numpy as np

from device.contract import T as SAMPLE_T


def fit_realtime(t_sim: np.ndarray, t_real: np.ndarray) -> tuple[float, float]:
    """Fit t_real = m·t_sim + q by least squares (Eq. 2.27–2.28).

    Parameters
    ----------
    t_sim : numpy.ndarray
        Simulated clock per sample (s); at least two distinct values, finite.
    t_real : numpy.ndarray
        CPU clock per sample (s), same length, finite.

    Returns
    -------
    m : float
        Slope (dimensionless; 1 = real time, > 1 slower).
    q : float
        Offset (s).

    Raises
    ------
    ValueError
        On different lengths, fewer than two samples, non-finite values or a constant `t_sim`.
    """
    x = np.asarray(t_sim, dtype=float).ravel()
    y = np.asarray(t_real, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"t_real: length {y.size} differs from t_sim's {x.size}")
    if x.size < 2:
        raise ValueError("t_sim: need at least two samples")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("t_sim, t_real: must be finite")
    if np.ptp(x) == 0.0:
        raise ValueError("t_sim: all samples equal, the slope is undefined")
    x0, y0 = x[0], y[0]  # shift to the first sample: same slope, better conditioning for long clocks
    A = np.column_stack([x - x0, np.ones_like(x)])
    (m, c), *_ = np.linalg.lstsq(A, y - y0, rcond=None)
    return float(m), float(c + y0 - m * x0)


class RealTimeFit:
    """Incremental Eq. 2.28 fit: add(t_sim, t_real) per sample; m, q, dt_real = m·T (NaN until 2 samples).

    Parameters
    ----------
    T : float, optional
        Simulated sampling period ΔT_sim (s), finite and > 0; default the servo period.

    Raises
    ------
    ValueError
        If `T` is not finite and positive.
    """

    def __init__(self, T: float = SAMPLE_T):
        if not (math.isfinite(T) and T > 0.0):
            raise ValueError(f"T: sampling period must be finite and > 0 s, got {T!r}")
        self.T = float(T)
        self.reset()

    def reset(self) -> None:
        """Forget all samples."""
        self.n = 0
        self._x0 = self._y0 = 0.0  # first sample (offsets keep the moments small)
        self._mx = self._my = 0.0  # running means of the offset clocks
        self._cxx = self._cxy = 0.0  # co-moments Σ(x − x̄)², Σ(x − x̄)(y − ȳ)

    def add(self, t_sim: float, t_real: float) -> None:
        """Add one sample (Welford-style update of means and co-moments).

        Parameters
        ----------
        t_sim : float
            Simulated time (s).
        t_real : float
            CPU time (s).
        """
        if self.n == 0:
            self._x0, self._y0 = t_sim, t_real
        x, y = t_sim - self._x0, t_real - self._y0
        self.n = n = self.n + 1
        dx = x - self._mx
        self._mx += dx / n
        self._my += (y - self._my) / n
        self._cxx += dx * (x - self._mx)
        self._cxy += dx * (y - self._my)

    @property
    def m(self) -> float:
        """float: Slope m of t_real = m·t_sim + q (dimensionless); NaN before two distinct samples."""
        return self._cxy / self._cxx if self._cxx > 0.0 else math.nan

    @property
    def q(self) -> float:
        """float: Offset q of t_real = m·t_sim + q (s); NaN before two distinct samples."""
        m = self.m
        return self._y0 + self._my - m * self._mx - m * self._x0

    @property
    def dt_real(self) -> float:
        """float: Real sampling interval ΔT_real = m·ΔT_sim (Eq. 2.29), s."""
        return self.m * self.T
