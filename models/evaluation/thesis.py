"""The "thesis" convention: evaluation over time (thesis §2.4, Eq. 2.84–2.85, Fig. 2.35; Tables 3.1–3.8).

Input: a score matrix S (n_segments, n_times) from ``Classifier.score_over_time`` on a grid of times after
violation start, labels ±1 (+1 intentional = positive) and the penetration depth of every segment at every
grid time.  Output: ROC + AUC at every time, specificity-first thresholds and sensitivity profiles for the
five Sp levels, the t_min rows of Tables 3.2–3.8 (with t_min < ATP, Tables 3.1/3.5), confusion matrices.
APP/ATP themselves and the labeller's agreement come from models.segments.penetration_peaks and
models.labels.agreement.

Decision rule (fixed here, used everywhere): a segment is called intentional at time t iff S(t) > Γ(t).
Hence Sp(Γ) = #{negatives with S ≤ Γ} / N⁻ and Se(Γ) = #{positives with S > Γ} / N⁺; ties with Γ count as
unintentional.  Sp(Γ) is a right-continuous non-decreasing step function of Γ, so the LOWEST Γ with
Sp(Γ) ≥ level is the k-th smallest negative score, k = ⌈level·N⁻⌉ (the highest Se for that Sp).

Hand-written (short numpy): the ROC curve of one time (distinct thresholds in decreasing order — the
points and thresholds of ``sklearn.metrics.roc_curve(drop_intermediate=False)``, checked in the tests) and
the threshold search.  The AUC at every time at once is the Mann–Whitney statistic from scipy's mid-ranks,
equal to the trapezoidal area under that curve.  Penetration at t after a segment ended counts as 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.stats import rankdata

from device.contract import FS

SP_LEVELS: tuple[float, ...] = (0.80, 0.90, 0.95, 0.975, 0.99)
SE_TARGET = 0.90
ROC_TIMES: tuple[float, ...] = (0.1, 0.25, 0.5, 1.0, 2.0)
GRID_STEP = 0.035


def default_times(t_max: float = 4.0, step: float = GRID_STEP, extra: Sequence[float] = ROC_TIMES) -> np.ndarray:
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


@dataclass
class TminRow:
    """One row of Tables 3.2–3.8 (see the field comments; t in s, penetration in m)."""

    sp_level: float
    reached: bool  # Se(t) > 90 % somewhere on the grid
    t: float  # t_min (s) if reached, else the first time of the asymptotic (maximum) Se
    se: float  # Se at t
    penetration: float  # mean penetration (m) of intentional segments at t
    before_atp: bool | None  # t < ATP (rising phase); None when ATP unknown
    marked: bool  # the thesis's *: not reached, or reached only after the peak

    def label(self) -> str:
        """Return the table cell text: t_min (s) with the thesis's * and the Se when not reached."""
        star = "*" if self.marked else ""
        extra = "" if self.reached else f" (Se = {100 * self.se:.1f} %)"
        return f"{self.t:.3f}{star}{extra}"


def tmin_rows(
    times: np.ndarray,
    sensitivity: np.ndarray,
    mean_pen_pos: np.ndarray,
    levels: Sequence[float] = SP_LEVELS,
    atp: float | None = None,
    target: float = SE_TARGET,
) -> list[TminRow]:
    """Return the t_min rows of Tables 3.2–3.8, one per Sp level.

    Parameters
    ----------
    times : numpy.ndarray
        Shape (n_t,), grid times (s).
    sensitivity : numpy.ndarray
        Shape (n_levels, n_t), Se(t) per level.
    mean_pen_pos : numpy.ndarray
        Shape (n_t,), mean penetration of intentional segments (m).
    levels : sequence of float, optional
        Specificity levels; default SP_LEVELS.
    atp : float or None, optional
        Average time to peak (s); None if unknown.
    target : float, optional
        Se to exceed; default SE_TARGET = 0.9.

    Returns
    -------
    list of TminRow
    """
    rows = []
    for i, level in enumerate(levels):
        se = sensitivity[i]
        hit = np.flatnonzero(se > target)
        reached = hit.size > 0
        j = int(hit[0]) if reached else int(np.argmax(se))
        before = None if atp is None else bool(times[j] < atp)
        rows.append(
            TminRow(
                float(level),
                reached,
                float(times[j]),
                float(se[j]),
                float(mean_pen_pos[j]),
                before,
                (not reached) or before is False,
            )
        )
    return rows


@dataclass
class ClassifierEvaluation:
    """Everything the reports need for one classifier on one validation set (see the field comments)."""

    name: str
    times: np.ndarray  # (n_t,) s
    auc: np.ndarray  # (n_t,)
    levels: tuple[float, ...]
    thresholds: np.ndarray  # (n_levels, n_t)
    sensitivity: np.ndarray  # (n_levels, n_t)
    specificity: np.ndarray  # (n_levels, n_t) achieved (≥ level)
    tmin: list[TminRow]
    roc: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]]  # t → (fpr, tpr, thresholds)
    n_pos: int
    n_neg: int
    mean_penetration_pos: np.ndarray  # (n_t,) m
    extra: dict = field(default_factory=dict)

    def confusion(self, scores: np.ndarray, labels: np.ndarray, t: float, threshold: float) -> np.ndarray:
        """Return the confusion matrix at the grid time nearest `t` (see `confusion_at`).

        Parameters
        ----------
        scores : numpy.ndarray
            Shape (n_segments, n_t), on `self.times`.
        labels : numpy.ndarray
            Shape (n_segments,), ±1.
        t : float
            Time (s).
        threshold : float
            Γ.

        Returns
        -------
        numpy.ndarray
            [[TN, FP], [FN, TP]].
        """
        j = int(np.argmin(np.abs(self.times - t)))
        return confusion_at(scores[:, j], labels, threshold)

    def to_dict(self) -> dict:
        """Return a JSON-ready dict (infinite ROC thresholds as None)."""
        return {
            "name": self.name,
            "times": self.times.tolist(),
            "auc": self.auc.tolist(),
            "levels": list(self.levels),
            "thresholds": self.thresholds.tolist(),
            "sensitivity": self.sensitivity.tolist(),
            "specificity": self.specificity.tolist(),
            "tmin": [asdict(r) for r in self.tmin],
            "roc": [
                {
                    "t": t,
                    "fpr": f.tolist(),
                    "tpr": p.tolist(),
                    "thresholds": [None if not np.isfinite(x) else float(x) for x in th],
                }
                for t, (f, p, th) in self.roc.items()
            ],
            "n_pos": self.n_pos,
            "n_neg": self.n_neg,
            "mean_penetration_pos": self.mean_penetration_pos.tolist(),
            "extra": self.extra,
        }

    @classmethod
    def from_dict(cls, d: dict) -> ClassifierEvaluation:
        """Build a ClassifierEvaluation from `to_dict` output.

        Parameters
        ----------
        d : dict
            As written by `to_dict`.

        Returns
        -------
        ClassifierEvaluation
        """
        roc = {
            float(r["t"]): (
                np.array(r["fpr"]),
                np.array(r["tpr"]),
                np.array([np.inf if x is None else x for x in r["thresholds"]]),
            )
            for r in d["roc"]
        }
        return cls(
            d["name"],
            np.array(d["times"]),
            np.array(d["auc"]),
            tuple(d["levels"]),
            np.array(d["thresholds"]),
            np.array(d["sensitivity"]),
            np.array(d["specificity"]),
            [TminRow(**r) for r in d["tmin"]],
            roc,
            int(d["n_pos"]),
            int(d["n_neg"]),
            np.array(d["mean_penetration_pos"]),
            dict(d.get("extra", {})),
        )


def evaluate_scores(
    name: str,
    scores: np.ndarray,
    labels: np.ndarray,
    times: np.ndarray,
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
        tmin_rows(times, se, mean_pen, levels, atp),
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
    return evaluate_scores(display_name(classifier.name), scores, labels, times, pen, atp=atp, **kw), scores


def confusion_entries(
    evaluation: ClassifierEvaluation,
    scores: np.ndarray,
    labels: np.ndarray,
    times: Sequence[float] = (0.5, 1.0),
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
