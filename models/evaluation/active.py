"""The "active" convention and survival curves: the ROC at each t over the segments still in contact at t.

A segment of n samples is *in contact* (active) at time t after its start iff round(t·fs) ≤ n, i.e. the score
at t uses force samples of its own contact only.  In the thesis convention an ended segment keeps its final
score and stays in the ROC, so late specificity is decided by "the contact has ended"; here it drops out.
With fewer than MIN_ACTIVE segments of either class left, a figure is "too few" (NaN), never a number
computed from a handful of segments.  The AUC is the Mann–Whitney statistic of models.evaluation.roc.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from device.contract import FS
from device.json_fields import NULL_NONFINITE, JsonFields
from models.evaluation.roc import auc_over_time

MIN_ACTIVE = 10  # segments of each class still in contact below which a figure is "too few"


def active_mask(lengths: np.ndarray, times: np.ndarray, fs: float = FS) -> np.ndarray:
    """Tell which segments are still in contact at each time: round(t·fs) ≤ n.

    Parameters
    ----------
    lengths : numpy.ndarray
        Shape (n_segments,), segment lengths (samples).
    times : numpy.ndarray
        Shape (n_times,), times after segment start (s).
    fs : float, optional
        Sampling rate (Hz); default 1000.

    Returns
    -------
    numpy.ndarray
        Shape (n_segments, n_times), bool: segment i is in contact at times[j].
    """
    need = np.rint(np.asarray(times, dtype=float) * fs).astype(np.int64)
    return need[None, :] <= np.asarray(lengths, dtype=np.int64)[:, None]


def survival(lengths: np.ndarray, labels: np.ndarray, times: np.ndarray) -> dict:
    """Return the share (and count) of each class still in contact at every time: the survival curves.

    Parameters
    ----------
    lengths : numpy.ndarray
        Shape (n,), segment lengths (samples at 1 kHz).
    labels : numpy.ndarray
        Shape (n,), ±1.
    times : numpy.ndarray
        Times after segment start (s).

    Returns
    -------
    dict
        times (s), intentional and unintentional shares, n_intentional and n_unintentional counts (lists).
    """
    a = active_mask(lengths, times)
    pos = np.asarray(labels) == 1
    return {
        "times": np.asarray(times, float).tolist(),
        "intentional": a[pos].mean(axis=0).tolist(),
        "unintentional": a[~pos].mean(axis=0).tolist(),
        "n_intentional": a[pos].sum(axis=0).astype(int).tolist(),
        "n_unintentional": a[~pos].sum(axis=0).astype(int).tolist(),
    }


def active_auc(
    scores: np.ndarray, labels: np.ndarray, active: np.ndarray, min_active: int = MIN_ACTIVE
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the AUC at each time over the active segments (Mann–Whitney, Eq. 2.84).

    Parameters
    ----------
    scores : numpy.ndarray
        Shape (n, n_t), classifier scores.
    labels : numpy.ndarray
        Shape (n,), ±1.
    active : numpy.ndarray
        Shape (n, n_t), bool, from `active_mask`.
    min_active : int, optional
        Fewest active segments of each class for a figure; default MIN_ACTIVE = 10.

    Returns
    -------
    auc : numpy.ndarray
        Shape (n_t,), NaN where too few.
    n_pos, n_neg : numpy.ndarray
        Shape (n_t,), active intentional / unintentional counts.
    """
    s = np.asarray(scores, dtype=float)
    pos = np.asarray(labels) == 1
    n_pos = (active & pos[:, None]).sum(axis=0)
    n_neg = (active & ~pos[:, None]).sum(axis=0)
    out = np.full(s.shape[1], np.nan)
    for j in np.flatnonzero((n_pos >= min_active) & (n_neg >= min_active)):
        m = active[:, j]
        out[j] = auc_over_time(s[m, j], np.where(pos[m], 1, -1))[0]
    return out, n_pos, n_neg


@dataclass
class ActiveEvaluation(JsonFields):
    """One classifier's evaluation in the active convention.

    Parameters
    ----------
    name : str
        Classifier name.
    times : numpy.ndarray
        Times after segment start (s).
    auc : numpy.ndarray
        AUC at each time; NaN = too few segments of a class still in contact.
    n_pos, n_neg : numpy.ndarray
        Intentional / unintentional segments in contact at each time.
    min_active : int, optional
        The "too few" threshold used; default MIN_ACTIVE.
    """

    name: str
    times: np.ndarray
    auc: np.ndarray = field(metadata=NULL_NONFINITE)  # NaN = too few segments of a class in contact (JSON null)
    n_pos: np.ndarray  # intentional segments in contact at each t
    n_neg: np.ndarray  # unintentional segments in contact at each t
    min_active: int = MIN_ACTIVE


def evaluate_active(
    name: str,
    scores: np.ndarray,
    labels: np.ndarray,
    times: np.ndarray,
    *,
    lengths: np.ndarray,
    min_active: int = MIN_ACTIVE,
) -> ActiveEvaluation:
    """Evaluate one classifier in the active convention.

    Parameters
    ----------
    name : str
        Classifier name.
    scores : numpy.ndarray
        Shape (n, n_t), scores at `times`.
    labels : numpy.ndarray
        Shape (n,), ±1.
    times : numpy.ndarray
        Shape (n_t,), times after segment start (s).
    lengths : numpy.ndarray
        Shape (n,), segment lengths (samples).
    min_active : int, optional
        Fewest active segments of each class for a figure; default MIN_ACTIVE.

    Returns
    -------
    ActiveEvaluation
    """
    times = np.asarray(times, dtype=float)
    auc, n_pos, n_neg = active_auc(scores, labels, active_mask(lengths, times), min_active)
    return ActiveEvaluation(name, times, auc, n_pos, n_neg, min_active)
