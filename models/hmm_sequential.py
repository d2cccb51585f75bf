"""A sequential test on the two parallel HMMs (issue 27): SPRT or CUSUM on their cumulative log-likelihood ratio.

The two class HMMs are those of models/hmm.py (fitted the same way, on the same 50-sample decision buffers).
Instead of a decision on the sliding buffer, each HMM's forward filter runs over the whole contact so far,
and each sample k adds the log-likelihood ratio of its one-step predictive densities

    λ_k = log p_int(f_k | f_<k) − log p_unint(f_k | f_<k),

    SPRT    Λ_n = Σ_{k<n} λ_k                  (Wald's sequential probability ratio, the log of p_int / p_unint)
    CUSUM   W_n = max(0, W_{n−1} + λ_{n−1})     (Page's cumulative sum: restarts when the evidence turns)

The score at t is the statistic after n = round(t·1000) samples; higher = more intentional.  The decision
threshold is chosen like every other recogniser's, on calibration subjects (models/evaluation/heldout.py);
`wald_bounds` gives the threshold Wald's approximations would set for error rates α, β, shown beside the
calibrated one: they assume independent samples from the true models, which 1 kHz force samples under a
misspecified HMM are not, so they are a reference, not the operating point.

models.hmm `forward_step` is the one forward recursion, one sample at a time: `forward_loglik` sums it,
offline scoring here (`cumulative_loglik`) and the live stream run it, and
Λ_n equals φ_int(f[:n]) − φ_unint(f[:n]) of `forward_loglik` (the tests hold it to 1e-9).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from models.base import BaseClassifier, prefix_lengths
from models.hmm import HMMClassifier, emission_terms, forward_step
from models.segments import Segment

STATISTICS = ("sprt", "cusum")


@njit(cache=True)
def cumulative_loglik(x, log_start, trans, means, variances):
    """log p(x[:n]) for n = 1 … len(x): the running sum of models.hmm `forward_step`."""
    k = log_start.shape[0]
    alpha, logb, new = np.zeros(k), np.zeros(k), np.zeros(k)
    norm, half_inv = emission_terms(variances)
    out = np.empty(x.shape[0])
    total = 0.0
    for t in range(x.shape[0]):
        total += forward_step(x[t], t == 0, alpha, logb, new, log_start, trans, means, norm, half_inv)
        out[t] = total
    return out


@njit(cache=True)
def statistic(llr_cum, cusum):
    """SPRT Λ_n (the cumulative ratio itself) or CUSUM W_n = max(0, W_{n−1} + λ_{n−1}) of it."""
    if not cusum:
        return llr_cum.copy()
    out = np.empty(llr_cum.shape[0])
    w, prev = 0.0, 0.0
    for t in range(llr_cum.shape[0]):
        lam = llr_cum[t] - prev
        prev = llr_cum[t]
        w = max(0.0, w + lam)
        out[t] = w
    return out


def wald_bounds(alpha: float, beta: float) -> tuple[float, float]:
    """Wald's approximate SPRT thresholds (A, B) = (log((1 − β)/α), log(β/(1 − α))), in nats.

    Parameters
    ----------
    alpha : float
        Tolerated share of unintentional contacts called intentional (1 − Sp), in (0, 1).
    beta : float
        Tolerated share of intentional contacts called unintentional, in (0, 1).

    Returns
    -------
    tuple of float
        Upper (decide "intentional" when Λ ≥ A) and lower (decide "unintentional" when Λ ≤ B) bounds.
    """
    if not (0 < alpha < 1 and 0 < beta < 1):
        raise ValueError(f"alpha, beta: must lie in (0, 1), got {alpha}, {beta}")
    return math.log((1 - beta) / alpha), math.log(beta / (1 - alpha))


class SequentialHMM(BaseClassifier):
    """SPRT / CUSUM on the log-likelihood ratio of the two class HMMs (see the module docstring).

    Parameters
    ----------
    statistic : {"sprt", "cusum"}
        Which sequential statistic.
    hmm : dict, optional
        Hyper-parameters of the two HMMs (models.hmm `HMMClassifier`); None: its defaults.

    Attributes
    ----------
    hmm_ : HMMClassifier
        The fitted pair of HMMs.
    """

    name = "hmm_sprt"

    def __init__(self, *, statistic: str = "sprt", hmm: dict | None = None):
        self.statistic = statistic
        self.hmm = hmm
        super().__init__()

    def _validate_params(self) -> None:
        if self.statistic not in STATISTICS:
            raise ValueError(f"statistic: must be one of {', '.join(STATISTICS)}, got {self.statistic!r}")
        if self.hmm is not None:
            if not isinstance(self.hmm, dict):
                raise ValueError("hmm: must be a dict of HMM hyper-parameters or None")
            HMMClassifier(**self.hmm)  # refuses unknown or bad HMM parameters, naming them
            self.hmm = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.hmm.items()}

    def fit(self, segments: Sequence[Segment]) -> SequentialHMM:
        """Fit the two class HMMs (models.hmm) on the training segments.

        Parameters
        ----------
        segments : sequence of Segment
            Labelled training segments (both classes).

        Returns
        -------
        self
        """
        self.hmm_ = HMMClassifier(**(self.hmm or {})).fit(segments)
        self._fitted_metadata(segments, statistic=self.statistic, hmm=self.hmm_.metadata)
        return self

    @classmethod
    def from_hmm(cls, hmm: HMMClassifier, statistic: str = "sprt") -> SequentialHMM:
        """The sequential test on an already fitted HMM pair (no second fit: the same HMMs, another decision).

        Parameters
        ----------
        hmm : HMMClassifier
            Fitted.
        statistic : {"sprt", "cusum"}

        Returns
        -------
        SequentialHMM
        """
        hmm._check_fitted()
        obj = cls(statistic=statistic, hmm=hmm.get_params())
        obj.hmm_ = hmm
        obj.metadata.update({k: v for k, v in hmm.metadata.items() if k not in ("classifier", "params")})
        obj.metadata.update(statistic=statistic, hmm=hmm.metadata)
        obj.n_train_ = hmm.n_train_
        return obj

    def llr(self, force: np.ndarray) -> np.ndarray:
        """Cumulative log-likelihood ratio Λ_n, n = 1 … len(force) (nats).

        Parameters
        ----------
        force : numpy.ndarray
            f̄ samples, N.

        Returns
        -------
        numpy.ndarray
        """
        f = np.ascontiguousarray(force, dtype=np.float64)
        a = self.hmm_.arrays_
        return cumulative_loglik(f, *a["int"]) - cumulative_loglik(f, *a["unint"])

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        """The sequential statistic after round(t·1000) samples at each t (causal)."""
        self._check_fitted()
        n = prefix_lengths(times, segment.n)
        f = np.asarray(segment.force, dtype=np.float64)[: int(n.max())]
        return statistic(self.llr(f), self.statistic == "cusum")[n - 1]

    def stream(self) -> SequentialHMMStream:
        """A live scorer of one contact at a time (models.online OnlineScorer uses it)."""
        self._check_fitted()
        return SequentialHMMStream(self)

    def _get_state(self) -> dict[str, np.ndarray]:
        return self.hmm_._get_state()

    def _set_state(self, arrays: dict[str, np.ndarray]) -> None:
        self.hmm_ = HMMClassifier(**(self.hmm or {}))
        self.hmm_._set_state(arrays)
        self.hmm_.n_train_ = 0


class SequentialHMMStream:
    """Push samples of the open contact, read the statistic so far (two forward steps per sample)."""

    needs_row = False

    def __init__(self, model: SequentialHMM):
        self._arrays = []  # per class: (log start, transitions, means, *emission_terms(variances)), once
        for log_start, trans, means, variances in (model.hmm_.arrays_["int"], model.hmm_.arrays_["unint"]):
            self._arrays.append((log_start, trans, means, *emission_terms(variances)))
        self._cusum = model.statistic == "cusum"
        self._alpha = [np.zeros(len(a[0])) for a in self._arrays]
        self._logb = [np.zeros(len(a[0])) for a in self._arrays]
        self._new = [np.zeros(len(a[0])) for a in self._arrays]
        self.reset()

    def reset(self) -> None:
        self._n, self._cum, self._prev, self._w = 0, [0.0, 0.0], 0.0, 0.0

    def push(self, fbar: float, penetration: float, row=None) -> None:
        first = self._n == 0
        for c in (0, 1):
            self._cum[c] += forward_step(
                float(fbar), first, self._alpha[c], self._logb[c], self._new[c], *self._arrays[c]
            )
        llr = self._cum[0] - self._cum[1]
        self._w = max(0.0, self._w + (llr - self._prev))
        self._prev = llr
        self._n += 1

    def score(self) -> float:
        """Equal to `score_over_time(prefix, [n / 1000])` of the samples pushed since the reset."""
        if self._n < 1:
            raise ValueError("stream: no sample since the last reset")
        return self._w if self._cusum else self._cum[0] - self._cum[1]
