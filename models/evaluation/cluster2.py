"""The two-level cluster bootstrap: cohorts, then subjects within each cohort (percentile intervals).

Replicates are cohorts, and within a cohort the segments of one subject are correlated, so both levels are
resampled (Davison & Hinkley 1997, §3.8, "strategy 1": resample at both stages).  Draw b:

1. draw C cohorts with replacement from the C cohorts;
2. for every drawn cohort (each occurrence apart), draw its subjects with replacement *within each of its
   groups* (calibration and test subjects are resampled apart, so a draw keeps the protocol's split);
3. compute the cohort's figures on that draw; the draw's figure is the mean over the C occurrences.

The overall point value is the mean of the cohorts' figures on all their subjects; the 95 % interval is
the 2.5 and 97.5 percentiles of the draws, so a figure bounded in [a, b] keeps its interval in [a, b].
Every occurrence of cohort c is also an independent subject-level draw of c alone: their percentiles give
the per-cohort intervals beside the per-cohort values, from the same draws.  A figure that is NaN in more
than MAX_NAN_SHARE of the draws (e.g. "too few contacts left") gets no interval.

scipy.stats.bootstrap resamples one level only (it is used for one cohort in bootstrap.py); the two
levels, the per-group draws and the per-occurrence bookkeeping are written here.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

MAX_NAN_SHARE = 0.05
CONFIDENCE = 0.95


@dataclass
class Cluster2Result:
    """Point values and intervals of every figure, overall and per cohort (see the module docstring)."""

    point: np.ndarray  # (F,) mean over cohorts
    lo: np.ndarray  # (F,)
    hi: np.ndarray  # (F,)
    cohort_point: np.ndarray  # (C, F)
    cohort_lo: np.ndarray  # (C, F)
    cohort_hi: np.ndarray  # (C, F)
    n_boot: int


def _interval(draws: np.ndarray, confidence: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray]:
    """Percentile interval per column over the finite draws; NaN where too many draws are NaN."""
    F = draws.shape[1] if draws.ndim == 2 else 0
    if draws.size == 0 or draws.shape[0] < 2:
        return np.full(F, np.nan), np.full(F, np.nan)
    nan_share = np.isnan(draws).mean(axis=0)
    a = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(draws, [a, 100 - a], axis=0)
    some = (nan_share > 0) & (nan_share <= MAX_NAN_SHARE)
    if some.any():  # np.percentile would give NaN; the few NaN draws are left out
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lo[some], hi[some] = np.nanpercentile(draws[:, some], [a, 100 - a], axis=0)
    bad = nan_share > MAX_NAN_SHARE
    lo[bad], hi[bad] = np.nan, np.nan
    return lo, hi


def two_level_bootstrap(
    groups: Sequence[Sequence[int]],
    statistic: Callable[[int, list[np.ndarray] | None], np.ndarray],
    n_boot: int = 1000,
    seed: int = 0,
    *,
    confidence: float = CONFIDENCE,
    batch: Callable[[int, list], np.ndarray] | None = None,
) -> Cluster2Result:
    """Resample cohorts, then subjects within each cohort's groups; percentile intervals.

    Parameters
    ----------
    groups : sequence of sequence of int
        Per cohort, the number of subjects in each of its groups.
    statistic : callable
        `statistic(cohort, draws)` → figure vector of one cohort; `draws` lists per group the drawn subject
        positions (None = every subject once).
    n_boot : int, optional
        Draws (0: point values only, intervals NaN); default 1000.
    seed : int, optional
        Seed (numpy default_rng); the same seed gives the same figures bit for bit.
    confidence : float, optional
        Interval level; default 0.95.
    batch : callable, optional
        `batch(cohort, list of draws)` → (n_draws, F): `statistic` of many draws at once (the same values);
        the draws are made in the same order from the same generator, so the figures are the same bits.

    Returns
    -------
    Cluster2Result
    """
    C = len(groups)
    if C == 0:
        raise ValueError("groups: at least one cohort is needed")
    cohort_point = np.vstack([np.asarray(statistic(i, None), dtype=np.float64) for i in range(C)])
    F = cohort_point.shape[1]
    rng = np.random.default_rng(seed)
    picks: list[list[int]] = []
    drawn: list[list[list[np.ndarray]]] = [[] for _ in range(C)]
    for _ in range(int(n_boot)):
        cs = rng.integers(0, C, size=C).tolist()
        picks.append(cs)
        for c in cs:
            drawn[c].append([np.asarray(rng.integers(0, n, size=n)) for n in groups[c]])
    if batch is None:
        values = [[np.asarray(statistic(c, d), dtype=np.float64) for d in drawn[c]] for c in range(C)]
    else:
        values = [list(np.asarray(batch(c, drawn[c]), dtype=np.float64)) if drawn[c] else [] for c in range(C)]
    total = np.empty((int(n_boot), F))
    occ: list[list[np.ndarray]] = [[] for _ in range(C)]
    for b, cs in enumerate(picks):
        acc = np.zeros(F)
        for c in cs:
            v = values[c][len(occ[c])]
            occ[c].append(v)
            acc += v
        total[b] = acc / C
    lo, hi = _interval(total, confidence)
    clo, chi = np.full((C, F), np.nan), np.full((C, F), np.nan)
    for c in range(C):
        if occ[c]:
            clo[c], chi[c] = _interval(np.vstack(occ[c]), confidence)
    return Cluster2Result(cohort_point.mean(axis=0), lo, hi, cohort_point, clo, chi, int(n_boot))
