"""The "trigger" convention — what an online system does, and the default headline.

A segment is flagged intentional at the first grid time t, while it is still in contact, where its score
exceeds Γ.  With R_i(t) = max of S_i(t') over the grid times t' ≤ t at which segment i is in contact
(−∞ before any), "flagged by t" is R_i(t) > Γ, and "ever flagged" is R_i(end) > Γ.

Γ is chosen specificity-first on the *event* level: at most (1 − Sp) of the unintentional segments ever
cross Γ during their contact.  Under "flagged iff max > Γ" the lowest such Γ is the k-th smallest
unintentional event maximum, k = ⌈Sp·N⁻⌉ (the same order statistic as the thesis's per-time rule).
For each Sp level: the false-alarm share (unintentional segments ever flagged), the detection latency of
each intentional segment (∞ if never flagged; median and p90 are the empirical "inverted-CDF" quantiles,
so the median is the first t with Se(t) ≥ 50 %), Se(t) = share of intentional segments flagged by t,
t_min = first t with Se(t) > 90 % (None if never), and the mean penetration of intentional segments then.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from device.json_safe import json_safe
from models.evaluation.active import active_mask
from models.evaluation.roc import SP_LEVELS
from models.evaluation.thesis_result import SE_TARGET


def running_max(scores: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Return R[i, j] = max of scores[i, :j+1] over the columns where segment i is active (−∞ before any).

    Parameters
    ----------
    scores : numpy.ndarray
        Shape (n, n_t).
    active : numpy.ndarray
        Shape (n, n_t), bool, from `active_mask`.

    Returns
    -------
    numpy.ndarray
        Shape (n, n_t), running maxima.
    """
    return np.maximum.accumulate(np.where(active, np.asarray(scores, float), -np.inf), axis=1)


def event_threshold(neg_max: np.ndarray, level: float) -> float:
    """Return the lowest Γ with share(neg_max > Γ) ≤ 1 − level: the ⌈level·N⁻⌉-th smallest maximum.

    Parameters
    ----------
    neg_max : numpy.ndarray
        Shape (N⁻,), event maxima of the unintentional segments.
    level : float
        Specificity level in (0, 1].

    Returns
    -------
    float
        Γ.

    Raises
    ------
    ValueError
        If `level` is outside (0, 1].
    """
    if not 0.0 < level <= 1.0:
        raise ValueError(f"levels: specificity level must be in (0, 1], got {level}")
    s = np.sort(np.asarray(neg_max, float))
    k = int(math.ceil(level * len(s) - 1e-9))
    return float(s[max(k, 1) - 1])


def first_index(flag: np.ndarray) -> np.ndarray:
    """Return, per row, the first column where `flag` is true.

    Parameters
    ----------
    flag : numpy.ndarray
        Shape (n, n_t), bool.

    Returns
    -------
    numpy.ndarray
        Shape (n,), column index, −1 where never.
    """
    hit = flag.any(axis=1)
    return np.where(hit, flag.argmax(axis=1), -1)


@dataclass
class TriggerEvaluation:
    """One classifier's evaluation in the trigger convention (see the field comments; times in s).

    Attributes
    ----------
    name : str
        Classifier name.
    times : numpy.ndarray
        Grid times (s).
    levels : tuple of float
        Specificity levels.
    n_pos, n_neg : int
        Intentional / unintentional segment counts.
    """

    name: str
    times: np.ndarray
    levels: tuple[float, ...]
    thresholds: np.ndarray  # (L,) Γ per Sp level
    false_alarm: np.ndarray  # (L,) share of unintentional segments ever flagged
    latency: np.ndarray  # (L, N⁺) s, inf = never flagged during contact
    sensitivity: np.ndarray  # (L, n_t) Se(t) cumulative
    tmin: list  # (L,) first t with Se(t) > 90 %, None if never
    penetration: list  # (L,) mean penetration (m) of intentional segments at t_min, None if never
    n_pos: int
    n_neg: int

    @property
    def latency_median(self) -> np.ndarray:
        """numpy.ndarray: Median detection latency per level (s, inverted-CDF; inf = never)."""
        return np.quantile(self.latency, 0.5, axis=1, method="inverted_cdf")

    @property
    def latency_p90(self) -> np.ndarray:
        """numpy.ndarray: 90th-percentile detection latency per level (s, inverted-CDF; inf = never)."""
        return np.quantile(self.latency, 0.9, axis=1, method="inverted_cdf")

    def to_dict(self) -> dict:
        """Return a JSON-ready dict (non-finite values as None).  Hand-written, not device.json_fields: it adds
        the derived latency_median / latency_p90, and a null latency reads back as inf (never flagged) where
        a null threshold reads back as NaN."""
        fin = lambda a: json_safe(np.asarray(a, float).ravel())  # noqa: E731
        return {
            "name": self.name,
            "times": self.times.tolist(),
            "levels": list(self.levels),
            "thresholds": fin(self.thresholds),
            "false_alarm": self.false_alarm.tolist(),
            "latency": [fin(r) for r in self.latency],
            "sensitivity": self.sensitivity.tolist(),
            "tmin": list(self.tmin),
            "penetration": list(self.penetration),
            "latency_median": fin(self.latency_median),
            "latency_p90": fin(self.latency_p90),
            "n_pos": self.n_pos,
            "n_neg": self.n_neg,
        }

    @classmethod
    def from_dict(cls, d: dict) -> TriggerEvaluation:
        """Build a TriggerEvaluation from `to_dict` output.

        Parameters
        ----------
        d : dict
            As written by `to_dict`.

        Returns
        -------
        TriggerEvaluation
        """
        arr = lambda a, fill: np.array([fill if x is None else x for x in a], float)  # noqa: E731
        return cls(
            d["name"],
            np.array(d["times"], float),
            tuple(d["levels"]),
            arr(d["thresholds"], -np.inf),
            np.array(d["false_alarm"], float),
            np.array([arr(r, np.inf) for r in d["latency"]]).reshape(len(d["levels"]), -1),
            np.array(d["sensitivity"], float),
            list(d["tmin"]),
            list(d["penetration"]),
            int(d["n_pos"]),
            int(d["n_neg"]),
        )


def trigger_figures(
    r_pos: np.ndarray,
    neg_max: np.ndarray,
    times: np.ndarray,
    pen_pos: np.ndarray,
    *,
    levels: Sequence[float] = SP_LEVELS,
    target: float = SE_TARGET,
) -> dict:
    """Compute the trigger figures from precomputed running maxima (fast: used inside the bootstrap).

    Parameters
    ----------
    r_pos : numpy.ndarray
        Shape (N⁺, n_t), running maxima of the intentional segments.
    neg_max : numpy.ndarray
        Shape (N⁻,), event maxima of the unintentional segments.
    times : numpy.ndarray
        Shape (n_t,), grid times (s).
    pen_pos : numpy.ndarray
        Shape (N⁺, n_t), penetration of the intentional segments (m).
    levels : sequence of float, optional
        Specificity levels; default SP_LEVELS.
    target : float, optional
        Se to exceed for t_min; default SE_TARGET = 0.9.

    Returns
    -------
    dict
        thresholds (L,), false_alarm (L,), latency (L, N⁺) s, sensitivity (L, n_t), tmin (s or None),
        penetration (m or None).
    """
    L = len(levels)
    th = np.array([event_threshold(neg_max, lv) for lv in levels])
    fa = (neg_max[None, :] > th[:, None]).mean(axis=1)
    flagged = r_pos[None, :, :] > th[:, None, None]  # (L, N⁺, n_t)
    se = flagged.mean(axis=1)
    first = np.stack([first_index(flagged[i]) for i in range(L)]) if r_pos.shape[0] else np.zeros((L, 0), int)
    latency = np.where(first >= 0, times[np.clip(first, 0, None)], np.inf)
    tmin, pen = [], []
    for i in range(L):
        hit = np.flatnonzero(se[i] > target)
        tmin.append(float(times[hit[0]]) if hit.size else None)
        pen.append(float(pen_pos[:, hit[0]].mean()) if hit.size else None)
    return {
        "thresholds": th,
        "false_alarm": fa,
        "latency": latency,
        "sensitivity": se,
        "tmin": tmin,
        "penetration": pen,
    }


def evaluate_trigger(
    name: str,
    scores: np.ndarray,
    labels: np.ndarray,
    times: np.ndarray,
    *,
    lengths: np.ndarray,
    penetration: np.ndarray,
    levels: Sequence[float] = SP_LEVELS,
) -> TriggerEvaluation:
    """Evaluate one score matrix in the trigger convention.

    Parameters
    ----------
    name : str
        Classifier name.
    scores : numpy.ndarray
        Shape (n_segments, n_times).
    labels : numpy.ndarray
        Shape (n_segments,), ±1; both classes needed.
    times : numpy.ndarray
        Shape (n_times,), grid times (s).
    lengths : numpy.ndarray
        Shape (n_segments,), segment lengths (samples).
    penetration : numpy.ndarray
        Shape (n_segments, n_times), penetration (m).
    levels : sequence of float, optional
        Specificity levels; default SP_LEVELS.

    Returns
    -------
    TriggerEvaluation

    Raises
    ------
    ValueError
        For a score shape not (n_segments, n_times) or a missing class.
    """
    times = np.asarray(times, dtype=float)
    s = np.asarray(scores, dtype=float)
    pos = np.asarray(labels) == 1
    if s.shape != (len(pos), len(times)):
        raise ValueError(f"scores: expected shape ({len(pos)}, {len(times)}), got {s.shape}")
    if pos.all() or not pos.any():
        raise ValueError("labels: both intentional (+1) and unintentional (-1) segments are needed")
    r = running_max(s, active_mask(lengths, times))
    f = trigger_figures(r[pos], r[~pos, -1], times, np.asarray(penetration, float)[pos], levels=levels)
    return TriggerEvaluation(
        name,
        times,
        tuple(levels),
        f["thresholds"],
        f["false_alarm"],
        f["latency"],
        f["sensitivity"],
        f["tmin"],
        f["penetration"],
        int(pos.sum()),
        int((~pos).sum()),
    )
