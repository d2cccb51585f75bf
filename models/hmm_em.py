"""EM of one class's Gaussian HMM for models/hmm.py (thesis §2.3.1): seeded starts, restarts, refinement,
as tasks that an executor may run in other processes with the result they have here.

`ClassFit` is one class's fit: `n_restarts` short EM runs from seeded starts (`restart`, independent of each
other), then the best run refined and scored (`finish`).  `fit_classes` runs the restarts of every class
first, then their refinements, through `executor.submit` (a process pool: both classes' restarts at once)
or in this process; the tasks and their inputs are the same either way, so the fitted parameters are the
same bit for bit (tests/unit/test_hmm_em.py).

hmmlearn 0.3.3's EM normalises each sequence's posteriors with scipy.special.logsumexp, whose array-API
dispatch in scipy 1.17 costs ~56 µs of CPU a call on a (50, 9) array, 36 000 calls in a fit of 600 buffers
(bench/results/training_profile.txt).  `_GaussianHMM` does that normalisation with `logsumexp_rows` (~19
µs), hand-written: the same numpy operations in the same order as scipy's `_logsumexp` for a real 2-D array
(largest term split out, log1p of the rest), so its result is scipy's bit for bit — checked against scipy
on random arrays with ties, −inf and NaN, and a fit gives stock hmmlearn's parameters exactly.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future

import numpy as np
from hmmlearn.hmm import GaussianHMM
from scipy.cluster.vq import kmeans2


def logsumexp_rows(a: np.ndarray) -> np.ndarray:
    """scipy.special.logsumexp(a, axis=1, keepdims=True) of a real 2-D array, bit for bit, without scipy's
    array-API dispatch (see the module docstring).  scipy's sign handling is left out: for real input
    without weights every term is ≥ 0, so it changes nothing."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore", under="ignore"):
        a_max = np.max(a, axis=1, keepdims=True)
        is_max = a == a_max
        m = np.sum(is_max.astype(a.dtype), axis=1, keepdims=True)  # the largest terms, split out of the sum
        s = np.sum(np.exp(np.where(is_max, -np.inf, a) - a_max), axis=1, keepdims=True)
        s = np.where(s == 0, s, s / m)
        out = np.log1p(s) + np.log(m) + a_max
        finite = np.isfinite(out)
        if not finite.all():  # scipy's answer there: the direct log(sum(exp(a)))
            out = np.where(finite, out, np.log(np.sum(np.exp(a), axis=1, keepdims=True)))
        return out


class _GaussianHMM(GaussianHMM):
    """hmmlearn's GaussianHMM with the per-sequence posterior normalisation of `logsumexp_rows`."""

    def _compute_posteriors_log(self, fwdlattice, bwdlattice):  # hmmlearn 0.3.3 base.py, same arithmetic
        log_gamma = fwdlattice + bwdlattice
        if log_gamma.shape[1] == 1:
            log_gamma[:] = 0  # hmmlearn's log_normalize: one state
        else:
            log_gamma -= logsumexp_rows(log_gamma)
        with np.errstate(under="ignore"):
            return np.exp(log_gamma)


def initial_parameters(X: np.ndarray, n_states: int, seed: int, restart: int, *, min_covar: float):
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


def _short(params: dict) -> int:
    return min(params.get("n_iter_restart", 10), params["n_iter"])


def restart(X: np.ndarray, lengths: list[int], n_states: int, seed: int, *, r: int, params: dict):
    """Task: EM restart `r` (`n_iter_restart` iterations from its seeded start) → (model, log-likelihood);
    (None, None) when it degenerated."""
    model = _GaussianHMM(
        n_components=n_states,
        covariance_type="diag",
        min_covar=params["min_covar"],
        n_iter=_short(params),
        tol=params["tol"],
        random_state=seed + r,
        params="stmc",
        init_params="",
        implementation="log",
    )
    model.startprob_, model.transmat_, model.means_, model.covars_ = initial_parameters(
        X, n_states, seed, r, min_covar=params["min_covar"]
    )
    ll = _em(model, X, lengths)
    return (model, ll) if ll is not None else (None, None)


def finish(best: GaussianHMM, best_ll: float, X: np.ndarray, lengths: list[int], *, params: dict):
    """Task: the best restart refined for the remaining `n_iter` iterations (kept only if it does not lose
    likelihood) → (model, training log-likelihood).  hmmlearn's monitor counts a run that reached its
    iteration cap as converged, so a restart that used all `n_iter_restart` iterations is never refined
    here: with the defaults a fit is its restarts only.  Kept as it is (changing it changes every HMM)."""
    short = _short(params)
    if params["n_iter"] > short and not best.monitor_.converged:
        refined = copy.deepcopy(best)
        refined.n_iter = params["n_iter"] - short
        ll = _em(refined, X, lengths)
        if ll is not None and ll >= best_ll:
            best = refined
    return best, float(best.score(X, lengths))


Submit = Callable[..., Future]


def _here(fn, *args, **kwargs) -> Future:
    """Executor.submit's stand-in without an executor: runs the task now."""
    done: Future = Future()
    try:
        done.set_result(fn(*args, **kwargs))
    except BaseException as exc:  # re-raised by .result(), as from a pool
        done.set_exception(exc)
    return done


class ClassFit:
    """One class's HMM fit as tasks: the restarts, then `finish` on the best of them."""

    def __init__(self, buffers: Sequence[np.ndarray], n_states: int, seed: int, params: dict):
        self.X = np.concatenate(buffers).reshape(-1, 1)
        self.lengths = [len(b) for b in buffers]
        self.n_states, self.seed, self.params = n_states, seed, params
        self._runs: list[Future] = []
        self._final: Future | None = None

    def submit_restarts(self, submit: Submit) -> None:
        self._runs = [
            submit(restart, self.X, self.lengths, self.n_states, self.seed, r=r, params=self.params)
            for r in range(self.params["n_restarts"])
        ]

    def submit_finish(self, submit: Submit) -> None:
        best, best_ll = None, -np.inf
        for run in self._runs:  # in restart order: the first of equal likelihoods wins, as in a serial loop
            model, ll = run.result()
            if ll is not None and ll > best_ll:
                best, best_ll = model, ll
        if best is None:
            raise RuntimeError("hmm: every EM restart degenerated (non-finite parameters)")
        self._final = submit(finish, best, best_ll, self.X, self.lengths, params=self.params)

    def result(self) -> tuple[GaussianHMM, float]:
        assert self._final is not None, "submit_finish first"
        return self._final.result()


def fit_classes(fits: Sequence[ClassFit], executor: Executor | None = None) -> list[tuple[GaussianHMM, float]]:
    """(model, training log-likelihood) of each ClassFit: all restarts first, then all refinements, on
    `executor` (None: here, one after another)."""
    submit: Submit = executor.submit if executor is not None else _here
    for f in fits:
        f.submit_restarts(submit)
    for f in fits:
        f.submit_finish(submit)
    return [f.result() for f in fits]
