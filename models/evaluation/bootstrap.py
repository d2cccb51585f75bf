"""Intervals within one split: a cluster bootstrap over subjects (scipy.stats.bootstrap on subject ids).

Segments of one subject are correlated, so resampling segments would understate the spread.  We resample
*subjects* with replacement (scipy's `bootstrap` draws the subject ids; the statistic gathers each drawn
subject's segments, duplicates included) and take percentile intervals.  The statistic is one vector of
every figure of every classifier plus every paired difference, so all intervals come from the same
resamples.  Figures per classifier (models.evaluation.trigger / .active):

    tmin[level]     trigger t_min, s; "never" is censored at CENSOR_T (one grid step past the last time)
    latency[level]  trigger median detection latency, s (censored the same way)
    false_alarm[level]
    auc[t]          active-convention AUC at the ROC times (NaN = too few in contact)
    auc_gain        auc[0.25 s] − auc[0.1 s] (later ROC times have too few unintentional contacts left)
and per ordered pair (a, b): d_tmin[level] = tmin_a − tmin_b, d_auc[t] = auc_a − auc_b.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from models.evaluation.active import MIN_ACTIVE, active_mask
from models.evaluation.roc import SP_LEVELS, auc_over_time
from models.evaluation.thesis import ROC_TIMES
from models.evaluation.trigger import running_max, trigger_figures

B_DEFAULT = 1000
B_MIN, B_MAX = 100, 10_000  # the resamples a report, a sweep or `aclab analyse` may ask for: one range everywhere


def cluster_bootstrap(
    statistic: Callable[[np.ndarray], np.ndarray],
    clusters: Sequence | np.ndarray,
    n_resamples: int = B_DEFAULT,
    seed: int = 0,
    confidence: float = 0.95,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Percentile interval of `statistic(segment indices)` by resampling whole clusters.

    Pass one cluster per segment (np.arange(n)) for the ordinary segment bootstrap.

    Parameters
    ----------
    statistic : callable
        `statistic(indices) -> array`: figures of the segments at `indices` (duplicates included).
    clusters : array_like
        Shape (n,), cluster id of each segment (e.g. the subject).
    n_resamples : int, optional
        Bootstrap resamples; default 1000.
    seed : int, optional
        Seed of the resampling; default 0.
    confidence : float, optional
        Confidence level; default 0.95.

    Returns
    -------
    point, lo, hi : numpy.ndarray
        The statistic on all segments and the interval bounds (NaN for degenerate figures, and all NaN
        when there is only one cluster: resampling one subject says nothing about the spread over
        subjects).
    """
    _, inv = np.unique(np.asarray(clusters), return_inverse=True)
    members = [np.flatnonzero(inv == k) for k in range(inv.max() + 1)]

    def stat(ids):
        return statistic(np.concatenate([members[int(c)] for c in ids]))

    point = np.asarray(statistic(np.arange(len(inv))), dtype=float)
    if len(members) < 2:
        nan = np.full_like(point, np.nan)
        return point, nan, nan.copy()
    from scipy.stats import bootstrap  # lazy: not at server start-up

    with warnings.catch_warnings():  # degenerate or NaN figures ("too few") give NaN bounds, not errors
        warnings.simplefilter("ignore")
        res = bootstrap(
            (np.arange(len(members)),),
            stat,
            vectorized=False,
            n_resamples=int(n_resamples),
            method="percentile",
            confidence_level=confidence,
            random_state=np.random.default_rng(seed),
        )
    return point, np.asarray(res.confidence_interval.low, float), np.asarray(res.confidence_interval.high, float)


@dataclass
class EvaluationSet:
    """All classifiers' scores on one validation set, prepared for fast resampling.

    Parameters
    ----------
    names : list of str
        Classifier names.
    scores : list of numpy.ndarray
        One (n, n_t) score matrix per classifier.
    labels : numpy.ndarray
        Shape (n,), ±1.
    lengths : numpy.ndarray
        Shape (n,), segment lengths (samples).
    penetration : numpy.ndarray
        Shape (n, n_t), penetration (m).
    subjects : numpy.ndarray
        Shape (n,), cluster ids.
    times : numpy.ndarray
        Shape (n_t,), times after segment start (s).
    levels : tuple of float, optional
        Specificity levels; default SP_LEVELS.
    roc_times : tuple of float, optional
        ROC times (s); default ROC_TIMES.
    min_active : int, optional
        "Too few" threshold; default MIN_ACTIVE.
    """

    names: list[str]
    scores: list[np.ndarray]  # (n, n_t) each
    labels: np.ndarray  # (n,) ±1
    lengths: np.ndarray  # (n,) samples
    penetration: np.ndarray  # (n, n_t) m
    subjects: np.ndarray  # (n,) cluster ids
    times: np.ndarray
    levels: tuple[float, ...] = SP_LEVELS
    roc_times: tuple[float, ...] = ROC_TIMES
    min_active: int = MIN_ACTIVE
    _r: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        self.times = np.asarray(self.times, float)
        self.active = active_mask(self.lengths, self.times)
        self._r = [running_max(s, self.active) for s in self.scores]
        self.roc_cols = [int(np.argmin(np.abs(self.times - t))) for t in self.roc_times]
        step = float(np.min(np.diff(self.times))) if len(self.times) > 1 else 0.035
        self.censor_t = float(self.times[-1] + step)

    def keys(self) -> list[tuple]:
        """Return what each entry of `figures` is.

        Returns
        -------
        list of tuple
            (classifier or "a|b", figure, level or time (s) or None), in the order of `figures`.
        """
        per = (
            [("tmin", lv) for lv in self.levels]
            + [("latency", lv) for lv in self.levels]
            + [("false_alarm", lv) for lv in self.levels]
            + [("auc", t) for t in self.roc_times]
            + [("auc_gain", None)]
        )
        out = [(n, f, x) for n in self.names for f, x in per]
        for a, b in combinations(self.names, 2):
            out += [(f"{a}|{b}", "d_tmin", lv) for lv in self.levels]
            out += [(f"{a}|{b}", "d_auc", t) for t in self.roc_times]
        return out

    def _one(self, k: int, idx: np.ndarray) -> np.ndarray:
        lab = self.labels[idx]
        pos = lab == 1
        L = len(self.levels)
        if pos.sum() == 0 or (~pos).sum() == 0:
            return np.full(3 * L + len(self.roc_times) + 1, np.nan)
        r = self._r[k][idx]
        f = trigger_figures(r[pos], r[~pos, -1], self.times, self.penetration[idx][pos], self.levels)
        tmin = np.array([self.censor_t if t is None else t for t in f["tmin"]])
        lat = np.minimum(np.quantile(f["latency"], 0.5, axis=1, method="inverted_cdf"), self.censor_t)
        s, act = self.scores[k][idx], self.active[idx]
        auc = np.full(len(self.roc_cols), np.nan)
        for i, j in enumerate(self.roc_cols):
            m = act[:, j]
            if (m & pos).sum() >= self.min_active and (m & ~pos).sum() >= self.min_active:
                auc[i] = auc_over_time(s[m, j], lab[m])[0]
        gain = (
            auc[self.roc_times.index(0.25)] - auc[self.roc_times.index(0.1)]
            if 0.25 in self.roc_times and 0.1 in self.roc_times
            else np.nan
        )
        return np.r_[tmin, lat, f["false_alarm"], auc, gain]

    def figures(self, idx: np.ndarray) -> np.ndarray:
        """Compute every figure (see the module docstring) on the segments at `idx`.

        Parameters
        ----------
        idx : numpy.ndarray
            Segment indices (duplicates allowed).

        Returns
        -------
        numpy.ndarray
            One value per entry of `keys()` (times in s).
        """
        per = [self._one(k, idx) for k in range(len(self.names))]
        L, T = len(self.levels), len(self.roc_times)
        diffs = []
        for a, b in combinations(range(len(self.names)), 2):
            diffs += [per[a][:L] - per[b][:L], per[a][3 * L : 3 * L + T] - per[b][3 * L : 3 * L + T]]
        return np.concatenate(per + diffs)


def bootstrap_set(es: EvaluationSet, n_resamples: int = B_DEFAULT, seed: int = 0) -> list[dict]:
    """Return every figure of `es` with its cluster-bootstrap (over subjects) 95 % interval.

    Parameters
    ----------
    es : EvaluationSet
        The validation set.
    n_resamples : int, optional
        Bootstrap resamples; default 1000.
    seed : int, optional
        Seed; default 0.

    Returns
    -------
    list of dict
        JSON rows {"who", "figure", "at", "value", "lo", "hi"} (None for non-finite values).
    """
    point, lo, hi = cluster_bootstrap(es.figures, es.subjects, n_resamples, seed)
    f = lambda x: None if not np.isfinite(x) else float(x)  # noqa: E731
    return [
        {"who": w, "figure": fig, "at": at, "value": f(p), "lo": f(a), "hi": f(b)}
        for (w, fig, at), p, a, b in zip(es.keys(), point, lo, hi)
    ]
