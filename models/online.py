"""Online intent recognition: the current contact segment tracked and scored causally, sample by sample
(docs/method.md "Online recognition and adaptive constraints").

* `SegmentTracker` cuts the stream of f̄ samples with the offline cutter's own rule and constants
  (models.segments `joins`, GAP_SAMPLES, CONTACT_THRESHOLD; Eq. 2.72–2.73): a segment opens at a contact
  sample that does not join the previous one and closes once `gap` zero samples have followed its last
  contact sample.  While fewer zeros have followed, the segment is still open (the next contact may join
  it), so the id channel carries it over those ≤ 49 samples.
* `OnlineScorer` scores the open segment with the classifier's own `score_over_time(prefix, [n / fs])`
  (models.base interface) at its *decision instants*: prefix lengths n = P, 2P, … (P = `period`, default
  35 samples = 35 ms, the evaluation grid step and the HMM's decision step), and only at instants where
  the sample is in contact (f̄ > 0); between instants the score is held.  So the score at sample k uses
  force up to k only; before the first instant of a segment and outside segments it is NaN.
* Decision, in the trigger convention (models.evaluation.trigger: flagged when the score *exceeds* Γ):
  rule "revert" (default, the safety rule) — decision = held score > Γ, so a false yield is reverted at
  the first instant the score falls to Γ or below; rule "latch" — decision = running max > Γ, kept until
  the segment ends (exactly the trigger convention's "flagged by t").  Outside a segment the decision is 0.
* A model with a `stream()` (models/prefix_boost.py, models/hmm_sequential.py: O(1) per sample) is fed every
  sample of the open segment (and, when its stream `needs_row`, the recorded row: the device signals) and
  asked for its score at the instants; it keeps no prefix array.  Its score equals `score_over_time` of the
  prefix bit for bit (tests/unit/test_online_streams.py).  Any other model is scored on a copy of the prefix.
* `instant_scores` / `trigger_gamma`: Γ for a specificity level from a model's scores on validation
  segments at the same instants, with trigger.py's `running_max` and `event_threshold`: at most 1 − Sp of
  the unintentional validation segments are ever flagged online.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from device.contract import N_CHANNELS
from models.base import Classifier
from models.evaluation.trigger import event_threshold, running_max
from models.online_settings import DECISION_PERIOD, RULES
from models.segments import CONTACT_THRESHOLD, FS, GAP_SAMPLES, Segment, check_gap, joins


class SegmentTracker:
    """Causal segment cutter of a stream of f̄ samples, with the offline rule (models.segments `joins`).

    Parameters
    ----------
    gap : int, optional
        The merging gap in samples (default GAP_SAMPLES = 50, the 50 ms rule).
    threshold : float, optional
        Force above which a sample is in contact, N (default CONTACT_THRESHOLD = 0).
    keep : bool, optional
        True (default) keeps the (start, end) of every closed segment for `segments()`; False keeps only
        their count (bounded memory for an endless stream).
    """

    def __init__(self, gap: int = GAP_SAMPLES, threshold: float = CONTACT_THRESHOLD, keep: bool = True):
        self.gap = check_gap(gap)
        self.threshold = float(threshold)
        self.keep = bool(keep)
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next sample is sample 0."""
        self.k = 0  # samples seen
        self.current = -1  # id of the open segment, −1 when none
        self.start = 0  # sample index of the open segment's first sample
        self.end = 0  # one past its last contact sample
        self.n_closed = 0
        self.closed: list[tuple[int, int]] = []  # only with keep

    def update(self, fbar: float) -> int:
        """Take the next sample's f̄ (N) and return the id of the segment open at it (−1: none).

        Parameters
        ----------
        fbar : float
            Constraint-force modulus of this sample, N.

        Returns
        -------
        int
            Segment id (0, 1, … in order of the stream), −1 outside segments.
        """
        k = self.k
        self.k += 1
        if fbar > self.threshold:
            if self.current < 0 or not joins(k - self.end, self.gap):
                self._close()
                self.current, self.start = self.n_closed, k
            self.end = k + 1
            return self.current
        if self.current >= 0 and not joins(k + 1 - self.end, self.gap):  # the next contact could not join
            self._close()
        return self.current

    def _close(self) -> None:
        if self.current >= 0:
            if self.keep:
                self.closed.append((self.start, self.end))
            self.n_closed += 1
            self.current = -1

    def segments(self) -> list[tuple[int, int]]:
        """(start, end) of every segment so far, end exclusive; the open one ends at its last contact sample.

        With keep=False only the open segment (the closed ones were not kept).

        Returns
        -------
        list of (int, int)
            The same as models.segments.segment_force on the samples seen (the test proves it).
        """
        return self.closed + ([(self.start, self.end)] if self.current >= 0 else [])


def check_rule(rule: str) -> str:
    if rule not in RULES:
        raise ValueError(f"rule: must be one of {', '.join(RULES)}, got {rule!r}")
    return rule


def check_period(period: int) -> int:
    if int(period) != period or period < 1:
        raise ValueError(f"period: must be a whole number of samples ≥ 1, got {period!r}")
    return int(period)


class OnlineScorer:
    """Score, decision and segment id of a stream of samples, causally (see the module docstring).

    Parameters
    ----------
    model : Classifier
        A fitted classifier (models.registry); its `score_over_time` scores the open segment's prefix.
    gamma : float
        Threshold Γ (`trigger_gamma`); decision when the score exceeds it.
    period : int, optional
        Samples between decision instants (default DECISION_PERIOD = 35).
    rule : str, optional
        "revert" (default) or "latch".
    task_kind : str, optional
        Task kind written into the prefix segments ("path" or "target").
    gap : int, optional
        The merging gap in samples (default 50).
    keep : bool, optional
        The tracker's `keep` (default True); False for an endless stream.
    """

    def __init__(
        self,
        model: Classifier,
        gamma: float,
        period: int = DECISION_PERIOD,
        rule: str = "revert",
        task_kind: str = "path",
        gap: int = GAP_SAMPLES,
        keep: bool = True,
    ):
        if math.isnan(gamma):
            raise ValueError("gamma: must be a number (−inf flags every scored instant), got NaN")
        self.model = model
        self.gamma = float(gamma)
        self.period = check_period(period)
        step = getattr(model, "step", None)  # the HMM decides every `step` samples of its own
        if isinstance(step, int) and self.period % step:
            raise ValueError(f"period: must be a multiple of the {model.name} decision step ({step}), got {period}")
        self.rule = check_rule(rule)
        self.task_kind = task_kind
        self.tracker = SegmentTracker(gap, keep=keep)
        stream = getattr(model, "stream", None)
        self._stream = stream() if callable(stream) else None
        self.reset()

    def reset(self) -> None:
        """Forget the stream (the next sample is sample 0)."""
        self.tracker.reset()
        self._seg = -1
        self._force = np.zeros(1024)
        self._pen = np.zeros(1024)
        self._n = 0
        self.score = math.nan
        self.peak = -math.inf
        self.decision = 0
        if self._stream is not None:
            self._stream.reset()

    def update(self, fbar: float, penetration: float, row=None) -> tuple[int, float, int]:
        """Take the next sample and return (segment id, score, decision) after it.

        Parameters
        ----------
        fbar : float
            Constraint-force modulus f̄ of the sample, N.
        penetration : float
            Penetration of the sample, m (kept in the prefix segments).
        row : sequence of float, optional
            The recorded row (device/contract.py order), for a stream that needs the device signals.

        Returns
        -------
        tuple of (int, float, int)
            Segment id (−1 outside), score (NaN outside or before the first instant), decision (0/1).
        """
        seg = self.tracker.update(fbar)
        if seg != self._seg:
            self._seg, self._n = seg, 0
            self.score, self.peak, self.decision = math.nan, -math.inf, 0
            if self._stream is not None:
                self._stream.reset()
        if seg < 0:
            return seg, self.score, 0
        n = self._n + 1
        self._n = n
        if self._stream is not None:
            self._stream.push(fbar, penetration, row)
        else:
            if n > len(self._force):
                self._force = np.concatenate([self._force, np.zeros(len(self._force))])
                self._pen = np.concatenate([self._pen, np.zeros(len(self._pen))])
            self._force[n - 1], self._pen[n - 1] = fbar, penetration
        if n % self.period == 0 and fbar > self.tracker.threshold:
            self.score = float(self._stream.score()) if self._stream is not None else self._score_prefix(n)
            self.peak = max(self.peak, self.score)
            level = self.score if self.rule == "revert" else self.peak
            self.decision = 1 if level > self.gamma else 0
        return seg, self.score, self.decision

    def warm_up(self) -> None:
        """Score one dummy contact of one period (numba loads or compiles the model's kernels), then reset:
        the live servo process calls it before its loop starts, so the first real contact does not pay it."""
        row = [0.0] * N_CHANNELS
        for _ in range(self.period):
            self.update(0.1, 0.0, row)
        self.reset()

    def steady_rows(self) -> int:
        """How many next rows keep (segment, score, decision) as they are, whatever the rows hold, but the last.

        Inside a segment of m samples the state changes only at a decision instant (the next at m' = P, 2P, …
        > m) or when the segment closes — at the earliest after `gap` zero samples following its last contact
        (`joins`); a contact only delays the close, and no new segment opens while one is open.  Outside a
        segment only a contact changes it.

        Returns
        -------
        int
            min(rows to the next instant, rows to the earliest close) ≥ 1 inside a segment; 0 outside one:
            rows up to the first with f̄ > threshold run on the present state (that row's update may change it).
        """
        tr = self.tracker
        if tr.current < 0:
            return 0
        to_instant = self.period - self._n % self.period
        to_close = max(tr.k, tr.end + tr.gap - 1) - tr.k + 1  # zero row k closes once k + 1 − end ≥ gap
        return min(to_instant, to_close)

    def _score_prefix(self, n: int) -> float:
        start = self.tracker.start
        prefix = Segment(
            trial_id=0,
            subject="",
            task_kind=self.task_kind,
            start=start,
            end=start + n,
            t_start=start / FS,
            t_end=(start + n - 1) / FS,
            force=self._force[:n].copy(),
            penetration=self._pen[:n].copy(),
        )
        return float(self.model.score_over_time(prefix, np.array([n / FS]))[0])


def instant_lengths(n_max: int, period: int = DECISION_PERIOD) -> np.ndarray:
    """Prefix lengths of the decision instants up to `n_max` samples: P, 2P, … ≤ n_max.

    Parameters
    ----------
    n_max : int
        Longest segment, samples.
    period : int, optional
        Samples between instants (default 35).

    Returns
    -------
    numpy.ndarray
        Shape (n_t,), int64.
    """
    period = check_period(period)
    return np.arange(period, int(n_max) + 1, period, dtype=np.int64)


def instant_scores(
    model: Classifier, segments: Sequence[Segment], period: int = DECISION_PERIOD
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scores of segments at the online decision instants, and where the online scorer would score.

    Parameters
    ----------
    model : Classifier
        A fitted classifier.
    segments : sequence of Segment
        Labelled segments (e.g. a dataset's validation half).
    period : int, optional
        Samples between instants (default 35).

    Returns
    -------
    times : numpy.ndarray
        Shape (n_t,), instants after the segment start, s (prefix length / fs).
    scores : numpy.ndarray
        Shape (n, n_t), `score_over_time` at those times.
    scored : numpy.ndarray
        Shape (n, n_t), bool: the prefix fits the segment and its last sample is in contact (f̄ > 0) —
        the instants at which `OnlineScorer` scores.
    """
    if not segments:
        raise ValueError("segments: at least one segment is needed")
    lengths = instant_lengths(max(s.n for s in segments), period)
    if lengths.size == 0:
        raise ValueError(f"segments: all shorter than one decision period ({period} samples)")
    times = lengths / FS
    scores = np.vstack([np.asarray(model.score_over_time(s, times), dtype=float) for s in segments])
    scored = np.zeros(scores.shape, dtype=bool)
    for i, s in enumerate(segments):
        fits = lengths <= s.n
        scored[i, fits] = np.asarray(s.force, dtype=float)[lengths[fits] - 1] > CONTACT_THRESHOLD
    return times, scores, scored


def trigger_gamma(model: Classifier, segments: Sequence[Segment], level: float, period: int = DECISION_PERIOD) -> float:
    """Γ for specificity `level` in the trigger convention, on the online decision instants.

    The event maximum of each unintentional segment is its running max over the instants it is scored
    (trigger.py `running_max`), and Γ the ⌈level·N⁻⌉-th smallest of them (trigger.py `event_threshold`):
    at most 1 − level of those segments ever exceed Γ online.

    Parameters
    ----------
    model : Classifier
        A fitted classifier.
    segments : sequence of Segment
        Labelled validation segments (label −1 needed).
    level : float
        Specificity level in (0, 1].
    period : int, optional
        Samples between instants (default 35).

    Returns
    -------
    float
        Γ (−inf when the chosen unintentional segment is never scored).
    """
    return trigger_gammas(model, segments, [level], period)[0]


def trigger_gammas(
    model: Classifier, segments: Sequence[Segment], levels: Sequence[float], period: int = DECISION_PERIOD
) -> list[float]:
    """`trigger_gamma` at several specificity levels from one scoring of the segments.

    Parameters
    ----------
    model : Classifier
        A fitted classifier.
    segments : sequence of Segment
        Labelled validation segments (label −1 needed).
    levels : sequence of float
        Specificity levels in (0, 1].
    period : int, optional
        Samples between instants (default 35).

    Returns
    -------
    list of float
        Γ per level, in the order of `levels`.
    """
    neg = [s for s in segments if s.label == -1]
    if not neg:
        raise ValueError("segments: Γ needs unintentional (label −1) segments")
    _, scores, scored = instant_scores(model, neg, period)
    peaks = running_max(scores, scored)[:, -1]
    return [event_threshold(peaks, level) for level in levels]
