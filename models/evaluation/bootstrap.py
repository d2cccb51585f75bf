"""A one-level cluster bootstrap over subjects (scipy.stats.bootstrap on subject ids), for figures of one
group of subjects (the adaptive study's paired blocks, models/adaptive_figures.py).

Segments of one subject are correlated, so resampling segments would understate the spread.  We resample
*subjects* with replacement (scipy's `bootstrap` draws the subject ids; the statistic gathers each drawn
subject's segments, duplicates included) and take percentile intervals.  The held-out evaluation resamples
cohorts and then subjects within its calibration and test groups (models/evaluation/cluster2.py).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np

B_DEFAULT = 1000
B_MIN, B_MAX = 100, 10_000  # the resamples a report, a sweep or `aclab analyse` may ask for: one range everywhere


def cluster_bootstrap(
    statistic: Callable[[np.ndarray], np.ndarray],
    clusters: Sequence | np.ndarray,
    n_resamples: int = B_DEFAULT,
    seed: int = 0,
    *,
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
