"""ROC, AUC and specificity-first thresholds over time (thesis §2.4, Eq. 2.84–2.85, Fig. 2.35).

Input: a score matrix S (n_segments, n_times) and labels ±1 (+1 intentional = positive); `_check` validates
both for every function here.

Decision rule (fixed here, used everywhere): a segment is called intentional at time t iff S(t) > Γ(t).
Hence Sp(Γ) = #{negatives with S ≤ Γ} / N⁻ and Se(Γ) = #{positives with S > Γ} / N⁺; ties with Γ count as
unintentional.  Sp(Γ) is a right-continuous non-decreasing step function of Γ, so the LOWEST Γ with
Sp(Γ) ≥ level is the k-th smallest negative score, k = ⌈level·N⁻⌉ (the highest Se for that Sp).

Hand-written (short numpy): the ROC curve of one time (distinct thresholds in decreasing order — the
points and thresholds of ``sklearn.metrics.roc_curve(drop_intermediate=False)``, checked in the tests) and
the threshold search.  The AUC at every time at once is the Mann–Whitney statistic from scipy's mid-ranks,
equal to the trapezoidal area under that curve.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

SP_LEVELS: tuple[float, ...] = (0.80, 0.90, 0.95, 0.975, 0.99)


def _check(scores: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    scores = np.asarray(scores, dtype=float)
    labels = np.asarray(labels)
    if scores.ndim == 1:
        scores = scores[:, None]
    if scores.ndim != 2 or scores.shape[0] != labels.shape[0]:
        raise ValueError(f"scores: expected shape (n_segments={labels.shape[0]}, n_times), got {scores.shape}")
    if not np.isin(labels, (-1, 1)).all():
        raise ValueError("labels: must be +1 (intentional) or -1 (unintentional)")
    if not np.isfinite(scores).all():
        raise ValueError("scores: contain NaN or infinite values")
    pos = labels == 1
    if pos.all() or not pos.any():
        raise ValueError("labels: both intentional (+1) and unintentional (-1) segments are needed")
    return scores, pos


def roc_curve_at(scores: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the ROC of one score vector (Eq. 2.84).

    One point per distinct score; a point (fpr, tpr) is the rule "intentional iff score ≥ threshold".

    Parameters
    ----------
    scores : numpy.ndarray
        Shape (n_segments,), finite.
    labels : numpy.ndarray
        Shape (n_segments,), ±1; both classes needed.

    Returns
    -------
    fpr, tpr : numpy.ndarray
        False / true positive rates, from 0.
    thresholds : numpy.ndarray
        Decreasing from +inf.

    Raises
    ------
    ValueError
        For a bad shape, labels other than ±1, non-finite scores or a missing class.
    """
    s, pos = _check(scores, labels)
    s = s[:, 0]
    order = np.argsort(-s, kind="mergesort")
    s_sorted, pos_sorted = s[order], pos[order]
    last_of_run = np.r_[np.diff(s_sorted) != 0, True]
    tps = np.cumsum(pos_sorted)[last_of_run]
    fps = np.cumsum(~pos_sorted)[last_of_run]
    tpr = np.r_[0.0, tps / pos.sum()]
    fpr = np.r_[0.0, fps / (~pos).sum()]
    thresholds = np.r_[np.inf, s_sorted[last_of_run]]
    return fpr, tpr, thresholds


def auc_over_time(scores: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Return the AUC at every time (column): Mann–Whitney U / (N⁺N⁻) with mid-ranks for ties.

    Parameters
    ----------
    scores : numpy.ndarray
        Shape (n_segments, n_times) (or (n_segments,) for one time), finite.
    labels : numpy.ndarray
        Shape (n_segments,), ±1 (+1 intentional = positive); both classes needed.

    Returns
    -------
    numpy.ndarray
        Shape (n_times,), AUC in [0, 1].

    Raises
    ------
    ValueError
        For a bad shape, labels other than ±1, non-finite scores or a missing class.
    """
    from scipy.stats import rankdata  # lazy: not at server start-up

    s, pos = _check(scores, labels)
    ranks = rankdata(s, axis=0)
    n_pos, n_neg = pos.sum(), (~pos).sum()
    return (ranks[pos].sum(axis=0) - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg)


def specificity_thresholds(scores: np.ndarray, labels: np.ndarray, levels: Sequence[float] = SP_LEVELS) -> np.ndarray:
    """Return Γ[level, t]: the lowest threshold with Sp(t) ≥ level under "intentional iff score > Γ".

    Parameters
    ----------
    scores : numpy.ndarray
        Shape (n_segments, n_times) (or (n_segments,) for one time), finite.
    labels : numpy.ndarray
        Shape (n_segments,), ±1 (+1 intentional = positive); both classes needed.
    levels : sequence of float, optional
        Specificity levels in (0, 1]; default SP_LEVELS.

    Returns
    -------
    numpy.ndarray
        Shape (n_levels, n_times), the ⌈level·N⁻⌉-th smallest negative score per time.

    Raises
    ------
    ValueError
        For a bad shape, labels other than ±1, non-finite scores or a missing class, or a level outside (0, 1].
    """
    s, pos = _check(scores, labels)
    neg_sorted = np.sort(s[~pos], axis=0)
    n_neg = neg_sorted.shape[0]
    out = np.empty((len(levels), s.shape[1]))
    for i, level in enumerate(levels):
        if not 0.0 < level <= 1.0:
            raise ValueError(f"levels: specificity level must be in (0, 1], got {level}")
        k = int(math.ceil(level * n_neg - 1e-9))
        out[i] = neg_sorted[max(k, 1) - 1]
    return out


def rates_at(scores: np.ndarray, labels: np.ndarray, thresholds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return sensitivity and specificity for thresholds broadcast against the time columns.

    Parameters
    ----------
    scores : numpy.ndarray
        Shape (n_segments, n_times) (or (n_segments,) for one time), finite.
    labels : numpy.ndarray
        Shape (n_segments,), ±1 (+1 intentional = positive); both classes needed.
    thresholds : numpy.ndarray
        Shape (n_levels, n_times) (or broadcastable), Γ.

    Returns
    -------
    se, sp : numpy.ndarray
        Shape (n_levels, n_times).

    Raises
    ------
    ValueError
        For a bad shape, labels other than ±1, non-finite scores or a missing class.
    """
    s, pos = _check(scores, labels)
    th = np.atleast_2d(thresholds)
    called = s[None, :, :] > th[:, None, :]
    se = called[:, pos, :].mean(axis=1)
    sp = (~called[:, ~pos, :]).mean(axis=1)
    return se, sp


def confusion_at(scores_t: np.ndarray, labels: np.ndarray, threshold: float) -> np.ndarray:
    """Return the confusion matrix at one time (thesis Table 2.2 layout).

    Parameters
    ----------
    scores_t : numpy.ndarray
        Shape (n_segments,), scores at that time.
    labels : numpy.ndarray
        Shape (n_segments,), ±1.
    threshold : float
        Γ: intentional iff score > Γ.

    Returns
    -------
    numpy.ndarray
        [[TN, FP], [FN, TP]] (rows truth −1/+1, columns decision −1/+1), int.

    Raises
    ------
    ValueError
        For a bad shape, labels other than ±1, non-finite scores or a missing class.
    """
    s, pos = _check(scores_t, labels)
    called = s[:, 0] > threshold
    return np.array(
        [[np.sum(~pos & ~called), np.sum(~pos & called)], [np.sum(pos & ~called), np.sum(pos & called)]], dtype=int
    )
