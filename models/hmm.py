"""HMM classifier (thesis §2.3.1, Fig. 2.32–2.33): two Gaussian HMMs on the 1-D force f̄, one fitted on
buffers of intentional training segments, one on unintentional ones (hmmlearn 0.3.3 GaussianHMM).

Training buffers are what the scorer sees: for each decision instant d = 35, 70, … ms (and the segment
end) the last ≤ 50 samples force[max(0, d−50):d].  hmmlearn's EM has known degeneracies (states that
collapse onto one value, NaN parameters), so: diagonal covariances with an explicit `min_covar`
(default 1e-4 N², i.e. σ ≥ 10 mN), `init_params=""` with our own seeded start (`_initial_parameters`:
k-means means, per-cluster variances, sticky transitions), several restarts (`n_restarts`, restart r
from a bootstrap k-means, seed + r) of `n_iter_restart` EM iterations each, non-finite fits discarded,
and the restart with the best training log-likelihood refined up to `n_iter` iterations.  hmmlearn's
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

import copy
import math
import numbers
import warnings
from collections.abc import Sequence

import numba
import numpy as np
from hmmlearn.hmm import GaussianHMM
from scipy.cluster.vq import kmeans2

from models.base import BaseClassifier, prefix_lengths, split_by_label
from models.segments import Segment

LOG_2PI = math.log(2.0 * math.pi)


@numba.njit(cache=True)
def forward_loglik(x, log_start, trans, means, variances):
    """log p(x) under a 1-D Gaussian HMM (start log-probs, transition matrix, per-state mean/variance)."""
    k = log_start.shape[0]
    alpha = np.empty(k)
    logb = np.empty(k)
    new = np.empty(k)
    norm = np.empty(k)
    half_inv = np.empty(k)
    for j in range(k):
        norm[j] = -0.5 * (LOG_2PI + math.log(variances[j]))
        half_inv[j] = 0.5 / variances[j]
    total = 0.0
    for t in range(x.shape[0]):
        m = -np.inf
        for j in range(k):
            d = x[t] - means[j]
            logb[j] = norm[j] - d * d * half_inv[j]
            if logb[j] > m:
                m = logb[j]
        c = 0.0
        if t == 0:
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
        total += math.log(c) + m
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


def _initial_parameters(X: np.ndarray, n_states: int, seed: int, restart: int, min_covar: float):
    """Controlled EM start: k-means means (scipy kmeans2 from the data's quantiles; restart > 0: of a
    bootstrap resample — scikit-learn's KMeans thread start-up costs more than the fit here), per-cluster
    variances, uniform start probabilities, a sticky transition matrix (0.9 on the diagonal) — the force
    changes slowly at 1 kHz.  hmmlearn's default start (every state at the data variance) often lets EM
    collapse several states onto one mean."""
    rng = np.random.default_rng(seed + 7919 * restart)
    data = X if restart == 0 else X[rng.integers(0, len(X), len(X))]
    n_clusters = min(n_states, len(np.unique(data)))
    start = np.quantile(data[:, 0], (np.arange(n_clusters) + 0.5) / n_clusters).reshape(-1, 1)
    centres, _ = kmeans2(data, start, iter=20, minit="matrix", missing="warn")
    means = np.sort(centres[:, 0])
    if n_clusters < n_states:  # fewer distinct values than states: spread the rest over the data range
        means = np.sort(np.concatenate([means, rng.uniform(X.min(), X.max(), n_states - n_clusters)]))
    nearest = np.argmin(np.abs(X - means[None, :]), axis=1)
    var = np.array([X[nearest == k, 0].var() if np.any(nearest == k) else X.var() for k in range(n_states)])
    trans = np.full((n_states, n_states), 0.1 / max(n_states - 1, 1))
    np.fill_diagonal(trans, 0.9 if n_states > 1 else 1.0)
    return np.full(n_states, 1.0 / n_states), trans, means.reshape(-1, 1), (var + min_covar).reshape(-1, 1)


def _em(model: GaussianHMM, X: np.ndarray, lengths: list[int]) -> float | None:
    """Run hmmlearn's EM; the final training log-likelihood, or None when the fit degenerated."""
    with warnings.catch_warnings():
        # log(0) of an emptied state ("invalid value encountered in log"): such a fit is refused below as
        # degenerate.  Only this category, only here; hmmlearn's logger is left as the application set it.
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            model.fit(X, lengths)
        except (ValueError, np.linalg.LinAlgError):
            return None
    finite = all(np.all(np.isfinite(a)) for a in (model.startprob_, model.transmat_, model.means_, model.covars_))
    ll = model.monitor_.history[-1] if model.monitor_.history else -np.inf
    return float(ll) if finite and np.isfinite(ll) else None


def _fit_one(buffers: list[np.ndarray], n_states: int, seed: int, params: dict) -> tuple[GaussianHMM, float]:
    """Short EM runs from `n_restarts` starts (`n_iter_restart` iterations each), then the best one
    refined for the remaining `n_iter` iterations; returns (model, training log-likelihood)."""
    X = np.concatenate(buffers).reshape(-1, 1)
    lengths = [len(b) for b in buffers]
    short = min(params.get("n_iter_restart", 10), params["n_iter"])
    best, best_ll = None, -np.inf
    for r in range(params["n_restarts"]):
        model = GaussianHMM(
            n_components=n_states,
            covariance_type="diag",
            min_covar=params["min_covar"],
            n_iter=short,
            tol=params["tol"],
            random_state=seed + r,
            params="stmc",
            init_params="",
            implementation="log",
        )
        model.startprob_, model.transmat_, model.means_, model.covars_ = _initial_parameters(
            X, n_states, seed, r, params["min_covar"]
        )
        ll = _em(model, X, lengths)
        if ll is not None and ll > best_ll:
            best, best_ll = model, ll
    if best is None:
        raise RuntimeError("hmm: every EM restart degenerated (non-finite parameters)")
    if params["n_iter"] > short and not best.monitor_.converged:
        refined = copy.deepcopy(best)
        refined.n_iter = params["n_iter"] - short
        ll = _em(refined, X, lengths)
        if ll is not None and ll >= best_ll:
            best, best_ll = refined, ll
    return best, float(best.score(X, lengths))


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
    seed: int = 0,
    max_buffers: int = 1000,
    **fit_params,
) -> tuple[int, dict[int, float]]:
    """State count with the lowest BIC (hmmlearn `bic`) on the segments' buffers → (best, {n: BIC})."""
    params = {**HMMClassifier().get_params(), **fit_params}
    buffers = _subsample(class_buffers(segments, buffer, step), max_buffers, seed)
    X = np.concatenate(buffers).reshape(-1, 1)
    lengths = [len(b) for b in buffers]
    bic = {}
    for n in candidates:
        model, _ = _fit_one(buffers, int(n), seed, params)
        bic[int(n)] = float(model.bic(X, lengths))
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

    def fit(self, segments: Sequence[Segment]) -> HMMClassifier:
        p = self.get_params()
        pos, neg = split_by_label(segments)
        ll: dict[str, float] = {}
        states: dict[str, int] = {}
        bic: dict[str, dict[int, float]] = {}
        self.models_, self.arrays_ = {}, {}
        fit_params = {k: p[k] for k in ("min_covar", "n_iter", "n_iter_restart", "tol", "n_restarts")}
        for cls, segs, off in (("int", pos, 0), ("unint", neg, 1000)):
            n_states = p["n_states"]
            if n_states == "bic":  # each HMM gets the state count with the lowest BIC on its buffers
                n_states, bic[cls] = select_states_bic(
                    segs, p["bic_candidates"], p["buffer"], p["step"], p["seed"] + off, p["max_buffers"], **fit_params
                )
            buffers = _subsample(class_buffers(segs, p["buffer"], p["step"]), p["max_buffers"], p["seed"] + off)
            model, ll[cls] = _fit_one(buffers, int(n_states), p["seed"] + off, p)
            self.models_[cls] = model
            self.arrays_[cls] = self._arrays(model)
            states[cls] = int(n_states)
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
