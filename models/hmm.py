"""HMM classifier (thesis §2.3.1, Fig. 2.32–2.33): two Gaussian HMMs on the 1-D force f̄, one fitted on
buffers of intentional training segments, one on unintentional ones (hmmlearn 0.3.3 GaussianHMM).

Training buffers are what the scorer sees: for each decision instant d = 35, 70, … ms (and the segment
end) the last ≤ 50 samples force[max(0, d−50):d].  hmmlearn's EM has known degeneracies (states that
collapse onto one value, NaN parameters), so: diagonal covariances with an explicit `min_covar`
(default 1e-4 N², i.e. σ ≥ 10 mN), `init_params=""` with our own seeded start (hmm_em `initial_parameters`:
k-means means, per-cluster variances, sticky transitions), several restarts (`n_restarts`, restart r
from a bootstrap k-means, seed + r) of `n_iter_restart` EM iterations each, non-finite fits discarded,
and the restart with the best training log-likelihood refined up to `n_iter` iterations (models/hmm_em.py:
the restarts and refinements are tasks, run in a process pool when `fit` is given one).  hmmlearn's
EM costs ~1 ms per 50-sample sequence per iteration (Python overhead per sequence), so each class trains
on at most `max_buffers` (600) randomly chosen buffers, seeded.  Default 9 states (thesis: 9 Gaussians);
`select_states_bic` offers the state count by BIC (hmmlearn's `bic`), and n_states="bic" lets each HMM
take the count with the lowest BIC among `bic_candidates`.

Scoring (reference-note decision): a decision every 35 ms on the sliding 50-sample buffer (before 50
samples, what there is; before the first decision, the prefix itself); between decisions the score
holds the last decision; score = φ_int − φ_unint (signed log-likelihood difference — Eq. 2.86's absolute
value would call strongly unintentional buffers intentional).  φ comes from `forward_loglik`, a
hand-written numba forward recursion (per-step log scaling: emissions in log space, shifted by their max,
then the scaled linear recursion) — ~20× cheaper than a call to hmmlearn's `score`, and tested
against it to 1e-8.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from concurrent.futures import Executor

import numba
import numpy as np
from hmmlearn.hmm import GaussianHMM

from models.base import BaseClassifier, prefix_lengths, split_by_label
from models.hmm_em import ClassFit, fit_classes
from models.segments import Segment

LOG_2PI = math.log(2.0 * math.pi)


@numba.njit(cache=True)
def emission_terms(variances):
    """Per state, the two constants of the Gaussian log-density: −½(log 2π + log σ²) and 1/(2σ²)."""
    k = variances.shape[0]
    norm = np.empty(k)
    half_inv = np.empty(k)
    for j in range(k):
        norm[j] = -0.5 * (LOG_2PI + math.log(variances[j]))
        half_inv[j] = 0.5 / variances[j]
    return norm, half_inv


@numba.njit(cache=True)
def forward_step(x, first, alpha, logb, new, log_start, trans, means, norm, half_inv):
    """One sample of the scaled forward recursion; return log p(x | the samples before) (−inf on underflow).

    Emissions in log space shifted by their max m, then α_t ∝ (α_{t−1} A) ⊙ exp(log b − m) (the start
    probabilities for the `first` sample), normalised by c; the log predictive density is log c + m.
    `alpha` (k,) is updated in place; `logb` and `new` (k,) are scratch; `norm`, `half_inv` from
    `emission_terms`.  The one implementation: `forward_loglik` sums it, models.hmm_sequential streams it."""
    k = log_start.shape[0]
    m = -np.inf
    for j in range(k):
        d = x - means[j]
        logb[j] = norm[j] - d * d * half_inv[j]
        if logb[j] > m:
            m = logb[j]
    c = 0.0
    if first:
        for j in range(k):
            alpha[j] = math.exp(log_start[j] + logb[j] - m)
            c += alpha[j]
    else:
        new[:] = 0.0
        for i in range(k):
            a = alpha[i]
            if a != 0.0:
                for j in range(k):
                    new[j] += a * trans[i, j]
        for j in range(k):
            alpha[j] = new[j] * math.exp(logb[j] - m)
            c += alpha[j]
    if c <= 0.0:
        return -np.inf
    for j in range(k):
        alpha[j] /= c
    return math.log(c) + m


@numba.njit(cache=True)
def forward_loglik(x, log_start, trans, means, variances):
    """log p(x) under a 1-D Gaussian HMM (start log-probs, transition matrix, per-state mean/variance)."""
    k = log_start.shape[0]
    alpha, logb, new = np.empty(k), np.empty(k), np.empty(k)
    norm, half_inv = emission_terms(variances)
    total = 0.0
    for t in range(x.shape[0]):
        step = forward_step(x[t], t == 0, alpha, logb, new, log_start, trans, means, norm, half_inv)
        if step == -np.inf:
            return -np.inf
        total += step
    return total


def decision_lengths(n: np.ndarray, n_total: int, step: int) -> np.ndarray:
    """Samples seen by the last decision at prefix length n: multiples of `step`; before the first
    decision the prefix itself; at (or beyond) the segment end the whole segment."""
    n = np.asarray(n, dtype=np.int64)
    d = np.where(n < step, n, (n // step) * step)
    return np.where(n >= n_total, n_total, d)


def decision_buffers(force: np.ndarray, buffer: int = 50, step: int = 35) -> list[np.ndarray]:
    """The buffers the scorer decides on over a whole segment (used as training observations)."""
    n = len(force)
    ends = sorted(set(range(step, n + 1, step)) | {n})
    return [force[max(0, e - buffer) : e] for e in ends]


def _subsample(buffers: list[np.ndarray], max_buffers: int, seed: int) -> list[np.ndarray]:
    if len(buffers) <= max_buffers:
        return buffers
    idx = np.sort(np.random.default_rng(seed).choice(len(buffers), max_buffers, replace=False))
    return [buffers[i] for i in idx]


def class_buffers(segments: Sequence[Segment], buffer: int, step: int) -> list[np.ndarray]:
    return [b for s in segments for b in decision_buffers(np.asarray(s.force, float), buffer, step)]


def select_states_bic(
    segments: Sequence[Segment],
    candidates: Sequence[int] = range(2, 13),
    buffer: int = 50,
    step: int = 35,
    *,
    seed: int = 0,
    max_buffers: int = 1000,
    executor: Executor | None = None,
    **fit_params,
) -> tuple[int, dict[int, float]]:
    """State count with the lowest BIC (hmmlearn `bic`) on the segments' buffers → (best, {n: BIC}); the
    candidates' EM restarts run on `executor` if given (models.hmm_em)."""
    params = {**HMMClassifier().get_params(), **fit_params}
    buffers = _subsample(class_buffers(segments, buffer, step), max_buffers, seed)
    fits = [ClassFit(buffers, int(n), seed, params) for n in candidates]
    models = fit_classes(fits, executor)
    bic = {f.n_states: float(model.bic(f.X, f.lengths)) for f, (model, _) in zip(fits, models)}
    return min(bic, key=bic.__getitem__), bic


class HMMClassifier(BaseClassifier):
    """Two Gaussian HMMs on the force f̄, one per class; score = φ_int − φ_unint (signed Eq. 2.86).

    Parameters
    ----------
    n_states : int or "bic"
        Hidden states per HMM (thesis: 9), or "bic" to let each HMM take the count with the lowest
        BIC among `bic_candidates`.
    buffer : int
        Samples in the sliding decision buffer (50 = 50 ms at 1 kHz).
    step : int
        Samples between decisions (35 = 35 ms).
    min_covar : float
        Floor of each state's variance, N².
    n_iter : int
        EM iterations in all (restart plus refinement).
    n_iter_restart : int
        EM iterations of each restart.
    tol : float
        EM convergence tolerance on the log-likelihood.
    n_restarts : int
        EM restarts; the best training log-likelihood wins.
    seed : int
        Seed of the starts, the bootstrap and the buffer subsample.
    max_buffers : int
        Training buffers per class at most (randomly chosen, seeded).
    bic_candidates : sequence of int
        State counts tried when `n_states="bic"`.

    Attributes
    ----------
    models_ : dict of str to GaussianHMM
        The fitted HMM of each class ("int", "unint").
    arrays_ : dict of str to tuple of ndarray
        Per class (log start probabilities, transition matrix, means, variances) for `forward_loglik`.
    n_states_ : dict of str to int
        The state count of each fitted HMM.
    """

    name = "hmm"
    parallel_fit = True  # fit takes `executor=`: the EM restarts of both classes run there

    def __init__(
        self,
        *,
        n_states: int | str = 9,
        buffer: int = 50,
        step: int = 35,
        min_covar: float = 1e-4,
        n_iter: int = 40,
        n_iter_restart: int = 10,
        tol: float = 1e-2,
        n_restarts: int = 3,
        seed: int = 0,
        max_buffers: int = 600,
        bic_candidates: Sequence[int] = (3, 5, 7, 9, 11),
    ):
        self.n_states = n_states
        self.buffer = buffer
        self.step = step
        self.min_covar = min_covar
        self.n_iter = n_iter
        self.n_iter_restart = n_iter_restart
        self.tol = tol
        self.n_restarts = n_restarts
        self.seed = seed
        self.max_buffers = max_buffers
        self.bic_candidates = bic_candidates
        super().__init__()

    def _validate_params(self) -> None:
        if self.n_states != "bic" and not (isinstance(self.n_states, numbers.Integral) and self.n_states >= 1):
            raise ValueError('n_states: must be a positive integer or "bic"')
        if self.n_states != "bic":
            self.n_states = int(self.n_states)
        self.bic_candidates = [int(v) for v in self.bic_candidates]

    def fit(self, segments: Sequence[Segment], executor: Executor | None = None) -> HMMClassifier:
        """Fit both class HMMs; with `executor` (e.g. a process pool) their EM restarts, then their
        refinements, run there at once — the same tasks as without it, so the same parameters."""
        p = self.get_params()
        pos, neg = split_by_label(segments)
        bic: dict[str, dict[int, float]] = {}
        fit_params = {k: p[k] for k in ("min_covar", "n_iter", "n_iter_restart", "tol", "n_restarts")}
        fits = {}
        for cls, segs, off in (("int", pos, 0), ("unint", neg, 1000)):
            n_states = p["n_states"]
            if n_states == "bic":  # each HMM gets the state count with the lowest BIC on its buffers
                n_states, bic[cls] = select_states_bic(
                    segs,
                    p["bic_candidates"],
                    p["buffer"],
                    p["step"],
                    seed=p["seed"] + off,
                    max_buffers=p["max_buffers"],
                    executor=executor,
                    **fit_params,
                )
            buffers = _subsample(class_buffers(segs, p["buffer"], p["step"]), p["max_buffers"], p["seed"] + off)
            fits[cls] = ClassFit(buffers, int(n_states), p["seed"] + off, p)
        fitted = dict(zip(fits, fit_classes(list(fits.values()), executor)))
        self.models_ = {cls: model for cls, (model, _) in fitted.items()}
        self.arrays_ = {cls: self._arrays(model) for cls, model in self.models_.items()}
        ll = {cls: score for cls, (_, score) in fitted.items()}
        states = {cls: f.n_states for cls, f in fits.items()}
        self.n_states_ = states
        self._fitted_metadata(
            segments,
            train_loglik=ll,
            n_states_fitted=states,
            bic={c: {str(k): v for k, v in b.items()} for c, b in bic.items()},
        )
        return self

    @staticmethod
    def _arrays(m: GaussianHMM) -> tuple[np.ndarray, ...]:
        with np.errstate(divide="ignore"):
            log_start = np.log(m.startprob_)
        return (
            log_start,
            np.ascontiguousarray(m.transmat_, float),
            m.means_[:, 0].astype(float).copy(),
            np.asarray(m.covars_, float).reshape(len(m.startprob_), -1)[:, 0].copy(),
        )

    def loglik(self, cls: str, buffer: np.ndarray) -> float:
        """Log-likelihood φ of a force buffer under one class's HMM (thesis Eq. 2.85).

        Parameters
        ----------
        cls : {"int", "unint"}
            Which HMM.
        buffer : ndarray
            Force samples f̄, N.

        Returns
        -------
        float
        """
        return float(forward_loglik(np.ascontiguousarray(buffer, float), *self.arrays_[cls]))

    def decision_score(self, buffer: np.ndarray) -> float:
        """Signed decision score φ_int − φ_unint of one buffer (Eq. 2.86 without the absolute value).

        Parameters
        ----------
        buffer : ndarray
            Force samples f̄, N.

        Returns
        -------
        float
            Positive when the intentional HMM explains the buffer better.
        """
        return self.loglik("int", buffer) - self.loglik("unint", buffer)

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        """The decision score held since the last decision at each time t (see `Classifier.score_over_time`)."""
        self._check_fitted()
        f = np.ascontiguousarray(segment.force, float)
        d = decision_lengths(prefix_lengths(times, len(f)), len(f), self.step)
        b = self.buffer
        cache = {int(e): self.decision_score(f[max(0, e - b) : e]) for e in np.unique(d)}
        return np.array([cache[int(e)] for e in d])

    def to_hmmlearn(self, cls: str) -> GaussianHMM:
        """A GaussianHMM carrying the stored parameters (e.g. after `load`)."""
        log_start, trans, means, var = self.arrays_[cls]
        m = GaussianHMM(n_components=len(means), covariance_type="diag", min_covar=self.min_covar)
        m.n_features = 1
        m.startprob_, m.transmat_ = np.exp(log_start), trans
        m.means_, m.covars_ = means.reshape(-1, 1), var.reshape(-1, 1)
        return m

    def _get_state(self) -> dict[str, np.ndarray]:
        names = ("log_start", "trans", "means", "var")
        return {f"{c}_{n}": a for c, arrs in self.arrays_.items() for n, a in zip(names, arrs)}

    def _set_state(self, arrays: dict[str, np.ndarray]) -> None:
        names = ("log_start", "trans", "means", "var")
        self.arrays_ = {
            c: tuple(np.ascontiguousarray(arrays[f"{c}_{n}"], float) for n in names) for c in ("int", "unint")
        }
        self.models_ = {c: self.to_hmmlearn(c) for c in ("int", "unint")}
        self.n_states_ = {c: len(self.arrays_[c][2]) for c in ("int", "unint")}
