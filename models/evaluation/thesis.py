"""The "thesis" convention: evaluation over time (thesis §2.4, Eq. 2.84–2.85, Fig. 2.35; Tables 3.1–3.8).

Input: a score matrix S (n_segments, n_times) from ``Classifier.score_over_time`` on a grid of times after
violation start, labels ±1 (+1 intentional = positive) and the penetration depth of every segment at every
grid time.  Output: ROC + AUC at every time, specificity-first thresholds and sensitivity profiles for the
five Sp levels, the t_min rows of Tables 3.2–3.8 (with t_min < ATP, Tables 3.1/3.5), confusion matrices.
APP/ATP themselves and the labeller's agreement come from models.segments.penetration_peaks and
models.labels.agreement.

The pieces: models/evaluation/roc.py (the decision rule "intentional iff S(t) > Γ(t)", ROC, AUC,
specificity-first thresholds, rates, confusion) and models/evaluation/thesis_result.py (ClassifierEvaluation,
the t_min rows).  Here: the grid of times, the penetration at those times, and the evaluation of a classifier.
Penetration at t after a segment ended counts as 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from device.contract import FS
from models.evaluation.roc import (
    SP_LEVELS,
    _check,
    auc_over_time,
    confusion_at,
    rates_at,
    roc_curve_at,
    specificity_thresholds,
)
from models.evaluation.thesis_result import ClassifierEvaluation, tmin_rows

ROC_TIMES: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0, 2.0)
GRID_STEP = 0.035
T_MAX = 4.0  # s: the grid's end, and the cap of every latency figure ("never" counts as T_MAX)


def default_times(t_max: float = T_MAX, step: float = GRID_STEP, extra: Sequence[float] = ROC_TIMES) -> np.ndarray:
    """Return the evaluation grid: every `step` after violation start up to `t_max`, plus the ROC times.

    Times are in ms resolution (a score at t uses force[: round(t·1000)]).

    Parameters
    ----------
    t_max : float, optional
        Last grid time (s); default 4.
    step : float, optional
        Grid step (s), 0 < step ≤ t_max; default GRID_STEP = 0.035.
    extra : sequence of float, optional
        Times added (s) when ≤ t_max; default ROC_TIMES.

    Returns
    -------
    numpy.ndarray
        Sorted unique times (s).

    Raises
    ------
    ValueError
        If not 0 < step ≤ t_max.
    """
    if not (0 < step <= t_max):
        raise ValueError(f"step: must satisfy 0 < step <= t_max, got step={step}, t_max={t_max}")
    n = int(math.floor(t_max / step + 1e-9))
    grid = np.round(step * np.arange(1, n + 1), 3)
    return np.unique(np.concatenate([grid, np.round([t for t in extra if t <= t_max], 3)]))


def penetration_at_times(penetration: np.ndarray, times: np.ndarray, fs: float = FS) -> np.ndarray:
    """Return the penetration of one segment at each time after its start: sample round(t·fs) − 1.

    0 after the segment ended (the tip is back inside the constraint).

    Parameters
    ----------
    penetration : numpy.ndarray
        The segment's penetration channel (m).
    times : numpy.ndarray
        Times after segment start (s).
    fs : float, optional
        Sampling rate (Hz); default FS = 1000.

    Returns
    -------
    numpy.ndarray
        Shape (n_times,), penetration (m).
    """
    idx = np.round(np.asarray(times) * fs).astype(int) - 1
    out = np.zeros(len(idx))
    ok = (idx >= 0) & (idx < len(penetration))
    out[ok] = np.asarray(penetration)[idx[ok]]
    return out


def evaluate_scores(
    name: str,
    scores: np.ndarray,
    labels: np.ndarray,
    times: np.ndarray,
    *,
    penetration: np.ndarray,
    levels: Sequence[float] = SP_LEVELS,
    roc_times: Sequence[float] = ROC_TIMES,
    atp: float | None = None,
) -> ClassifierEvaluation:
    """Evaluate one classifier's score matrix in the thesis convention.

    Parameters
    ----------
    name : str
        Classifier display name.
    scores : numpy.ndarray
        Shape (n_segments, n_times) (or (n_segments,) for one time), finite.
    labels : numpy.ndarray
        Shape (n_segments,), ±1 (+1 intentional = positive); both classes needed.
    times : numpy.ndarray
        Shape (n_times,), grid times (s).
    penetration : numpy.ndarray
        Shape (n_segments, n_times), penetration (m).
    levels : sequence of float, optional
        Specificity levels; default SP_LEVELS.
    roc_times : sequence of float, optional
        Times (s) of the stored ROC curves (those on the grid); default ROC_TIMES.
    atp : float or None, optional
        Average time to peak (s) for the t_min rows.

    Returns
    -------
    ClassifierEvaluation

    Raises
    ------
    ValueError
        For a bad shape, labels other than ±1, non-finite scores or a missing class, or times/penetration
        not matching the scores.
    """
    s, pos = _check(scores, labels)
    times = np.asarray(times, dtype=float)
    if s.shape[1] != times.shape[0]:
        raise ValueError(f"times: {times.shape[0]} grid times but scores have {s.shape[1]} columns")
    penetration = np.asarray(penetration, dtype=float)
    if penetration.shape != s.shape:
        raise ValueError(f"penetration: expected shape {s.shape}, got {penetration.shape}")
    thresholds = specificity_thresholds(s, labels, levels)
    se, sp = rates_at(s, labels, thresholds)
    mean_pen = penetration[pos].mean(axis=0)
    roc = {}
    for t in roc_times:
        j = int(np.argmin(np.abs(times - t)))
        if abs(times[j] - t) < 1e-6:
            roc[float(t)] = roc_curve_at(s[:, j], labels)
    return ClassifierEvaluation(
        name,
        times,
        auc_over_time(s, labels),
        tuple(levels),
        thresholds,
        se,
        sp,
        tmin_rows(times, se, mean_pen, levels, atp=atp),
        roc,
        int(pos.sum()),
        int((~pos).sum()),
        mean_pen,
    )


def score_matrix(classifier, segments: Sequence, times: np.ndarray) -> np.ndarray:
    """Return the score matrix through the Classifier interface (causal score_over_time).

    Parameters
    ----------
    classifier : Classifier
        A fitted classifier.
    segments : sequence of Segment
        Segments to score.
    times : numpy.ndarray
        Times after segment start (s).

    Returns
    -------
    numpy.ndarray
        Shape (n_segments, n_times).
    """
    return np.vstack([np.asarray(classifier.score_over_time(seg, times), dtype=float) for seg in segments])


def evaluate_classifier(
    classifier, segments: Sequence, times: np.ndarray | None = None, atp: float | None = None, **kw
) -> tuple[ClassifierEvaluation, np.ndarray]:
    """Score the validation `segments` with `classifier` and evaluate in the thesis convention.

    Parameters
    ----------
    classifier : Classifier
        A fitted classifier.
    segments : sequence of Segment
        Labelled validation segments.
    times : numpy.ndarray, optional
        Grid times (s); default `default_times()`.
    atp : float or None, optional
        Average time to peak (s); default that of the validation segments
        (models.segments.penetration_peaks).
    **kw
        Passed to `evaluate_scores` (levels, roc_times).

    Returns
    -------
    evaluation : ClassifierEvaluation
    scores : numpy.ndarray
        Shape (n_segments, n_times).
    """
    from models.segments import penetration_peaks
    from models.thesis import display_name

    times = default_times() if times is None else np.asarray(times, dtype=float)
    labels = np.array([seg.label for seg in segments])
    scores = score_matrix(classifier, segments, times)
    pen = np.vstack([penetration_at_times(seg.penetration, times) for seg in segments])
    if atp is None:
        atp = penetration_peaks(segments)[1]
        atp = None if not np.isfinite(atp) else atp
    return evaluate_scores(display_name(classifier.name), scores, labels, times, penetration=pen, atp=atp, **kw), scores


def confusion_entries(
    evaluation: ClassifierEvaluation,
    scores: np.ndarray,
    labels: np.ndarray,
    times: Sequence[float] = (0.5, 1.0),
    *,
    levels: Sequence[float] = (0.90, 0.99),
) -> list[dict]:
    """Return confusion matrices at chosen times, each at the specificity-first threshold Γ(t) of chosen levels.

    Parameters
    ----------
    evaluation : ClassifierEvaluation
        The evaluation giving Γ.
    scores : numpy.ndarray
        Shape (n_segments, n_t), on `evaluation.times`.
    labels : numpy.ndarray
        Shape (n_segments,), ±1.
    times : sequence of float, optional
        Times (s), nearest grid time used; default (0.5, 1.0).
    levels : sequence of float, optional
        Specificity levels, nearest evaluated level used; default (0.90, 0.99).

    Returns
    -------
    list of dict
        {"classifier", "t", "sp_level", "threshold", "matrix"}.
    """
    out = []
    for t in times:
        j = int(np.argmin(np.abs(evaluation.times - t)))
        for level in levels:
            i = int(np.argmin(np.abs(np.asarray(evaluation.levels) - level)))
            th = float(evaluation.thresholds[i, j])
            out.append(
                {
                    "classifier": evaluation.name,
                    "t": float(evaluation.times[j]),
                    "sp_level": float(evaluation.levels[i]),
                    "threshold": th,
                    "matrix": confusion_at(scores[:, j], labels, th).tolist(),
                }
            )
    return out
