"""Intervals over several cohorts: a two-level (nested) cluster bootstrap — cohorts, then subjects.

One resample draws as many cohorts as there are, with replacement, and inside each drawn cohort as many of
its subjects as it has, with replacement; a statistic is computed on the drawn subjects' rows (repeats
kept).  The spread of the statistic then carries the variation between cohorts as well as between the
subjects of a cohort: for a mean over C cohorts of S subjects its variance is (B + W/S)/C, B the variance
of the cohort means and W the mean within-cohort variance (tests/unit/test_calibration_pool.py checks it).
Percentile intervals (95 % by default) stay inside the range of the statistic.  Hand-written: scipy's
`bootstrap` resamples one level only.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np


def two_level_indices(rng: np.random.Generator, members: Sequence[Sequence[np.ndarray]]) -> np.ndarray:
    """One two-level resample.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the draws.
    members : sequence of sequence of numpy.ndarray
        Per cohort, per subject: the row indices of that subject.

    Returns
    -------
    numpy.ndarray
        The drawn subjects' row indices, concatenated (a cohort without subjects contributes nothing).
    """
    parts: list[np.ndarray] = []
    for c in rng.integers(0, len(members), len(members)):
        subjects = members[int(c)]
        if len(subjects) == 0:
            continue
        parts.extend(subjects[int(s)] for s in rng.integers(0, len(subjects), len(subjects)))
    return np.concatenate(parts) if parts else np.zeros(0, dtype=int)


def members_from_ids(cohort: np.ndarray, subject: np.ndarray) -> list[list[np.ndarray]]:
    """Row indices per cohort, then per subject of that cohort (both sorted), from per-row ids."""
    cohort, subject = np.asarray(cohort), np.asarray(subject)
    out = []
    for c in sorted(set(cohort.tolist())):
        in_c = cohort == c
        out.append([np.flatnonzero(in_c & (subject == s)) for s in sorted(set(subject[in_c].tolist()))])
    return out


def two_level_bootstrap(
    statistic: Callable[[np.ndarray], np.ndarray],
    cohort: np.ndarray,
    subject: np.ndarray,
    n_resamples: int = 1000,
    *,
    seed: int = 0,
    confidence: float = 0.95,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Percentile interval of `statistic(row indices)` under the two-level resampling.

    Parameters
    ----------
    statistic : callable
        `statistic(indices) -> array` of figures (NaN allowed: left out of that figure's interval).
    cohort, subject : numpy.ndarray
        Shape (n,), the cohort and the subject of each row.
    n_resamples : int, optional
        Resamples; default 1000.
    seed : int, optional
        Seed; default 0.
    confidence : float, optional
        Default 0.95.

    Returns
    -------
    point, lo, hi : numpy.ndarray
        The statistic on all rows and the interval bounds (NaN where no resample gave a finite figure).
    """
    members = members_from_ids(cohort, subject)
    point = np.asarray(statistic(np.arange(len(np.asarray(cohort)))), dtype=float)
    rng = np.random.default_rng(seed)
    draws = np.array([statistic(two_level_indices(rng, members)) for _ in range(int(n_resamples))], dtype=float)
    draws = draws.reshape(int(n_resamples), -1)
    lo, hi = np.full(point.shape, np.nan), np.full(point.shape, np.nan)
    tail = 50.0 * (1.0 - confidence)
    for j in range(point.size):
        d = draws[:, j][np.isfinite(draws[:, j])]
        if d.size:
            lo.flat[j], hi.flat[j] = np.percentile(d, tail), np.percentile(d, 100.0 - tail)
    return point, lo, hi
