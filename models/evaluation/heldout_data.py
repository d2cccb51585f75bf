"""The data of the held-out protocol (models.evaluation.heldout): held-out segments scored by every recogniser
(ScoredPool), a replicate with its subject groups and folds (Cohort), and how they are built from segments
(segment_arrays, score_pool) and split into two groups that calibrate each other (cross_calibrated)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from device.contract import FS
from models.evaluation.active import active_mask
from models.evaluation.thesis import ROC_TIMES, T_MAX, default_times, score_matrix
from models.evaluation.trigger import running_max

SE_TIMES: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0)
AGAINST = ("truth", "labels")  # evaluated against the virtual subjects' recorded intent, or the automatic labels


@dataclass
class ScoredPool:
    """Held-out segments of one cohort scored by every recogniser on one grid (see the module docstring).

    Parameters
    ----------
    names : list of str
        Recogniser display names.
    scores : list of numpy.ndarray
        One (n, n_t) score matrix per recogniser.
    labels : numpy.ndarray
        Shape (n,), ±1: the classes the figures are scored against.
    lengths : numpy.ndarray
        Shape (n,), segment lengths (samples at 1 kHz).
    peak : numpy.ndarray
        Shape (n,), time of each segment's penetration peak after its start (s).
    subjects : numpy.ndarray
        Shape (n,), subject of each segment.
    times : numpy.ndarray
        Shape (n_t,), grid times (s).
    cap : float, optional
        Upper end of every latency figure (s); default T_MAX = 4 s, the grid's end.
    """

    names: list[str]
    scores: list[np.ndarray]
    labels: np.ndarray
    lengths: np.ndarray
    peak: np.ndarray
    subjects: np.ndarray
    times: np.ndarray
    cap: float = T_MAX
    _r: list = field(default_factory=list, repr=False)

    def __post_init__(self):
        self.times = np.asarray(self.times, float)
        self.labels = np.asarray(self.labels)
        self.lengths = np.asarray(self.lengths, np.int64)
        self.peak = np.asarray(self.peak, float)
        self.subjects = np.asarray(self.subjects).astype(str)
        n = len(self.labels)
        for s in self.scores:
            if np.shape(s) != (n, len(self.times)):
                raise ValueError(f"scores: expected shape ({n}, {len(self.times)}), got {np.shape(s)}")
        if not np.isin(self.labels, (-1, 1)).all():
            raise ValueError("labels: must be +1 (intentional) or -1 (unintentional)")
        if self.times[-1] > self.cap:
            raise ValueError(f"cap: must be at least the grid's last time {self.times[-1]}, got {self.cap}")
        self.active = active_mask(self.lengths, self.times)
        self._r = [running_max(np.asarray(s, float), self.active) for s in self.scores]
        # an undetected contact was observed until its last grid time in contact (its end, within the grid)
        self.observed = np.minimum(self.lengths / FS, self.times[-1])
        self.se_cols = [int(np.argmin(np.abs(self.times - t))) for t in SE_TIMES]
        self.roc_cols = [int(np.argmin(np.abs(self.times - t))) for t in ROC_TIMES]


@dataclass
class Cohort:
    """One replicate: its scored held-out pool, its subject groups and its folds.

    Parameters
    ----------
    name : str
        E.g. "seed 101".
    pool : ScoredPool
        The held-out segments.
    groups : list of list of str
        Subjects of each group (disjoint).
    folds : list of (int, int)
        (calibration group, test group) pairs.
    """

    name: str
    pool: ScoredPool
    groups: list[list[str]]
    folds: list[tuple[int, int]]

    def __post_init__(self):
        seen: set[str] = set()
        for g in self.groups:
            if seen & set(g):
                raise ValueError(f"groups: subjects {sorted(seen & set(g))} are in two groups")
            seen |= set(g)
        for c, t in self.folds:
            if c == t:
                raise ValueError("folds: the calibration and the test group must differ")
        by = {s: np.flatnonzero(self.pool.subjects == s) for s in seen}
        self.members = [[by[s] for s in g] for g in self.groups]  # segment indices per subject per group

    def indices(self, draws: Sequence[Sequence[int] | np.ndarray] | None = None) -> list[np.ndarray]:
        """Segment indices of each group: all subjects, or the drawn subjects (positions in the group)."""
        out = []
        for g, mem in enumerate(self.members):
            pick = range(len(mem)) if draws is None else draws[g]
            out.append(np.concatenate([mem[i] for i in pick]) if len(mem) else np.zeros(0, int))
        return out


def segment_arrays(segments: Sequence, against: str = "labels") -> dict:
    """Return the arrays a ScoredPool needs of these segments: labels (of `against`), lengths, peak, subjects.

    Parameters
    ----------
    segments : sequence of Segment
        Labelled segments (models.segments.Segment).
    against : str, optional
        "labels" (the automatic labels) or "truth" (the recorded intent); default "labels".

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        For another `against`, or a segment without that class (±1).
    """
    if against not in AGAINST:
        raise ValueError(f"against: must be one of {', '.join(AGAINST)}, got {against!r}")
    lab = np.array([(s.truth if against == "truth" else s.label) for s in segments], dtype=object)
    bad = [i for i, x in enumerate(lab) if x not in (-1, 1)]
    if bad:
        raise ValueError(f"segments: {len(bad)} segment(s) have no {against} class ±1 (e.g. #{bad[0]})")
    return {
        "labels": lab.astype(int),
        "lengths": np.array([s.n for s in segments], np.int64),
        "peak": np.array([int(np.argmax(s.penetration)) / FS if s.n else 0.0 for s in segments]),
        "subjects": np.array([str(s.subject) for s in segments]),
    }


def score_pool(
    recognisers: Mapping[str, object], segments: Sequence, against: str = "labels", times: np.ndarray | None = None
) -> ScoredPool:
    """Score `segments` with every fitted recogniser (causal `score_over_time`) into a ScoredPool.

    Parameters
    ----------
    recognisers : mapping of str to Classifier
        Display name → fitted recogniser (models.base interface).
    segments : sequence of Segment
        The segments to score.
    against : str, optional
        "labels" or "truth"; default "labels".
    times : numpy.ndarray, optional
        Grid (s); default `default_times()`.

    Returns
    -------
    ScoredPool
    """
    times = default_times() if times is None else np.asarray(times, float)
    arr = segment_arrays(segments, against)
    scores = [score_matrix(m, segments, times) for m in recognisers.values()]
    return ScoredPool(list(recognisers), scores, times=times, **arr)


def cross_calibrated(name: str, pool: ScoredPool, seed: int = 0) -> Cohort:
    """A cohort whose held-out subjects are split into two groups that calibrate each other.

    Fold 1 takes Γ on group A and tests on group B, fold 2 the reverse, so every held-out subject is tested
    once, at an operating point chosen on other subjects.

    Parameters
    ----------
    name : str
        Cohort name.
    pool : ScoredPool
        The held-out segments (at least 2 subjects).
    seed : int, optional
        Seed of the subject split; default 0.

    Returns
    -------
    Cohort

    Raises
    ------
    ValueError
        With fewer than 2 subjects.
    """
    subjects = sorted(set(pool.subjects.tolist()))
    if len(subjects) < 2:
        raise ValueError("segments: held-out operating points need at least 2 held-out subjects")
    order = [subjects[i] for i in np.random.default_rng(seed).permutation(len(subjects))]
    half = len(order) // 2
    return Cohort(name, pool, [sorted(order[:half]), sorted(order[half:])], [(0, 1), (1, 0)])
