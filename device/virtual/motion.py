"""Motor-behaviour building blocks shared by the virtual subjects (precomputed per trial in numpy).

- Ornstein–Uhlenbeck wander: exact AR(1) discretisation x_{k+1} = a x_k + σ sqrt(1 − a²) w_k,
  a = exp(−T/τ), run with scipy.signal.lfilter (stationary std σ from the first sample).
- Physiological tremor: white noise band-passed around the subject's tremor frequency (±1.5 Hz,
  scipy Butterworth, zero-phase), scaled to the requested RMS.
- Minimum-jerk point-to-point profile (Flash & Hogan 1985): s(τ) = 10τ³ − 15τ⁴ + 6τ⁵.
- `CorrectingHand`: the per-sample part — the hand is the planned tip position plus a visual correction
  that integrates the tip error while the subject pushes against a constraint (time constant τ_c) and leaks
  away otherwise, plus tremor.  Hand-written (a few float operations per servo sample); no library models
  a human's hand.
"""

from __future__ import annotations

import math
from functools import cached_property, lru_cache

import numpy as np
from scipy import signal

from device.contract import FS, T


def ou_noise(rng: np.random.Generator, n: int, sigma: float, tau: float, *, dims: int = 2) -> np.ndarray:
    """Draw stationary Ornstein–Uhlenbeck samples at 1 kHz (exact discretisation).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the draws.
    n : int
        Samples.
    sigma : float
        Stationary standard deviation (in the unit of the output, e.g. m).
    tau : float
        Correlation time (s).
    dims : int, optional
        Columns; default 2.

    Returns
    -------
    numpy.ndarray
        Shape (n, dims).
    """
    a = float(np.exp(-T / max(tau, 1e-6)))
    w = rng.standard_normal((n, dims)) * sigma * np.sqrt(1.0 - a * a)
    w[0] = rng.standard_normal(dims) * sigma  # start in the stationary distribution
    return signal.lfilter([1.0], [1.0, -a], w, axis=0)


@lru_cache(maxsize=256)
def _bandpass(lo: float, hi: float) -> np.ndarray:
    """2nd-order Butterworth band-pass [lo, hi] Hz at 1 kHz as second-order sections (designed once per
    subject's tremor band: a cohort's trials reuse it)."""
    sos = signal.butter(2, [lo, hi], btype="bandpass", fs=1.0 / T, output="sos")
    sos.flags.writeable = False  # shared: callers take a copy
    return sos


def tremor(rng: np.random.Generator, n: int, rms: float, freq: float, *, dims: int = 2) -> np.ndarray:
    """Draw band-limited tremor (freq ± 1.5 Hz) with the given RMS per axis, at 1 kHz.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the draws.
    n : int
        Samples.
    rms : float
        RMS per axis (m).
    freq : float
        Centre frequency (Hz).
    dims : int, optional
        Columns; default 2.

    Returns
    -------
    numpy.ndarray
        Shape (n, dims) (m).
    """
    pad = 2000
    sos = _bandpass(max(freq - 1.5, 0.5), freq + 1.5).copy()  # scipy's filter wants a writeable array
    x = signal.sosfiltfilt(sos, rng.standard_normal((n + 2 * pad, dims)), axis=0)[pad : pad + n]
    return x * (rms / max(float(np.sqrt(np.mean(x * x))), 1e-30))


def min_jerk(tau: float) -> float:
    """Return the normalised minimum-jerk position 10τ³ − 15τ⁴ + 6τ⁵.

    Parameters
    ----------
    tau : float
        Normalised time, clipped to [0, 1].

    Returns
    -------
    float
        Position in [0, 1].
    """
    if tau <= 0.0:
        return 0.0
    if tau >= 1.0:
        return 1.0
    t3 = tau * tau * tau
    return t3 * (10.0 + tau * (-15.0 + 6.0 * tau))


def min_jerk_array(tau: np.ndarray) -> np.ndarray:
    """Vectorised `min_jerk`.

    Parameters
    ----------
    tau : numpy.ndarray
        Normalised times, clipped to [0, 1].

    Returns
    -------
    numpy.ndarray
        Positions in [0, 1].
    """
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))


def tip_xy(state) -> tuple[float, float]:
    """Return the tip position from the loop's state.

    Parameters
    ----------
    state : LoopState
        device/loop_state.py LoopState.

    Returns
    -------
    tuple of float
        (x, y) (m).
    """
    return state.x, state.y


def force_xy(state) -> tuple[float, float]:
    """Return the constraint force the subject feels, from the loop's state.

    Parameters
    ----------
    state : LoopState
        device/loop_state.py LoopState.

    Returns
    -------
    tuple of float
        (fx, fy) (N).
    """
    return state.fx, state.fy


class CorrectingHand:
    """Hand = planned tip + visual correction + tremor.  Subclasses fill `_plan(k, t, state)`.

    While `pushing` is true the subject pushes against the constraint with an effort that grows with how
    far the tip is from where they want it: the desired force is f_des = min(push_force, k_effort·|plan −
    tip|) (k_effort = inf: always push_force) (a person pushes harder the further they still have to go, never beyond a comfortable force).
    Below it the correction integrates the tip's error, c ← c + (plan − tip)·T/τ_c, so the force rises over
    ~τ_c; above it the hand yields along the felt force f, c ← c + f (1 − f_des/|f|)·T/(τ_y K_YIELD).
    If the tip still is not there, the subject slowly pushes harder: f_des grows by the factor
    (1 + time pushing / `escalation`) (escalation = inf: never).
    When `frozen` the correction is kept as it is (the subject holds the push they needed);
    when neither, the correction decays, c ← c (1 − T/τ_leak): an operator does not fight a helpful
    constraint.

    Parameters
    ----------
    tremor_xy : numpy.ndarray
        Shape (n, 2), tremor per sample (m).
    correction_tau : float
        Correction time constant τ_c (s).
    push_force : float
        Comfortable push force (N).
    effort_stiffness : float
        k_effort (N/m); inf: always push_force.
    leak_tau : float, optional
        τ_leak (s); default 0.25.
    escalation : float, optional
        Escalation time (s); default inf (never).
    """

    K_YIELD = 400.0  # N/m, hand gives way by (excess force)/K_YIELD … (≈ the hand coupling stiffness)
    TAU_YIELD = 0.1  # s  … within this time constant

    def __init__(
        self,
        tremor_xy: np.ndarray,
        correction_tau: float,
        push_force: float,
        effort_stiffness: float,
        leak_tau: float = 0.25,
        escalation: float = math.inf,
    ):
        self.tremor_xy = np.asarray(tremor_xy, dtype=float)
        self._n = len(self.tremor_xy)
        self._gain = T / correction_tau
        self._yield = T / (self.TAU_YIELD * self.K_YIELD)
        self._leak = 1.0 - T / leak_tau
        self._fmax = float(push_force)
        self._keff = float(effort_stiffness)
        self._esc = T / escalation
        self._pushed = 0.0
        self.cx = 0.0
        self.cy = 0.0
        self.pushing = False
        self.frozen = False  # not pushing and frozen: the hand keeps its correction (holding a push)
        self.intent = -1

    @cached_property
    def _tx(self) -> list:
        """Tremor x per sample as a list (the per-sample Python path indexes lists fastest; made on first use,
        so a trial on the compiled step, which takes `tremor_xy` as it is, never pays for it)."""
        return self.tremor_xy[:, 0].tolist()

    @cached_property
    def _ty(self) -> list:
        """Tremor y per sample as a list (see `_tx`)."""
        return self.tremor_xy[:, 1].tolist()

    def _plan(self, k: int, t: float, state) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def hand(self, t: float, state) -> tuple[float, float, int]:
        """Return the hand position: plan + correction + tremor (the HandInput protocol).

        Parameters
        ----------
        t : float
            Simulated time (s).
        state : LoopState
            The latest sample (tip in m, force in N).

        Returns
        -------
        tuple of (float, float, int)
            (hx, hy) (m) and the intent label (+1 / −1).
        """
        k = int(t * FS + 0.5)
        px, py = self._plan(k, t, state)
        if self.pushing:
            x, y = tip_xy(state)
            ex, ey = px - x, py - y
            if ex == ex and ey == ey:  # NaN guard
                fx, fy = force_xy(state)
                f = math.sqrt(fx * fx + fy * fy)
                f_des = self._fmax
                if self._keff < math.inf:
                    f_des = min(f_des, self._keff * math.sqrt(ex * ex + ey * ey))
                self._pushed += self._esc
                f_des *= 1.0 + self._pushed
                if f < f_des:
                    self.cx += ex * self._gain
                    self.cy += ey * self._gain
                else:
                    g = (1.0 - f_des / f) * self._yield
                    self.cx += fx * g
                    self.cy += fy * g
        elif not self.frozen:
            self._pushed = 0.0
            self.cx *= self._leak
            self.cy *= self._leak
        k = k if k < self._n else self._n - 1
        return px + self.cx + self._tx[k], py + self.cy + self._ty[k], self.intent
