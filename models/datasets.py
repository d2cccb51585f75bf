"""Datasets: one per task kind, split into training and validation halves (thesis §2.4 "Dataset creation").

`random` — stratified by label with a stored seed (scikit-learn `train_test_split(stratify=…)`), so the
intentional and unintentional segments divide evenly: with the two task kinds, the thesis's four sets.
`subject` — whole subjects on each side (scikit-learn `GroupShuffleSplit`), so no subject's segments sit on
both sides.  A `Dataset` records which segments (by `Segment.key`), the split, the seed, the kind and the
method, and round-trips through JSON so that every result can be traced and re-run.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from device.contract import TASK_KINDS
from device.json_fields import JsonFields
from models.segments import Segment

METHODS = ("random", "subject")


@dataclass
class Dataset(JsonFields):
    """A training/validation split of one task kind's segments, by `Segment.key`; round-trips through JSON.

    Parameters
    ----------
    kind : str
        "path" or "target".
    method : str
        "random" (stratified by label) or "subject" (whole subjects on each side).
    seed : int
        Seed of the split.
    train, validation : list of str
        `Segment.key` of the training / validation segments.
    train_fraction : float, optional
        Share of segments (or subjects) in training; default 0.5.
    name : str, optional
        Display name.
    id : int or None, optional
        Store id once saved.
    params : dict, optional
        Extra settings used (e.g. the labeller's).
    """

    kind: str  # "path" | "target"
    method: str  # "random" | "subject"
    seed: int
    train: list[str]  # Segment.key of the training segments
    validation: list[str]  # Segment.key of the validation segments
    train_fraction: float = 0.5
    name: str = ""
    id: int | None = None
    params: dict = field(default_factory=dict)  # e.g. labeller settings used

    def to_json(self) -> str:
        """Return the dataset as JSON (sorted keys)."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Dataset:
        """Build a Dataset from `to_json` output.

        Parameters
        ----------
        text : str
            JSON text.

        Returns
        -------
        Dataset
        """
        return cls.from_dict(json.loads(text))

    def select(self, segments: Sequence[Segment]) -> tuple[list[Segment], list[Segment]]:
        """Return the training and validation segments of this dataset, in the stored order.

        Parameters
        ----------
        segments : sequence of Segment
            A pool holding at least every segment the dataset names.

        Returns
        -------
        tuple of (list of Segment, list of Segment)
            (training, validation).

        Raises
        ------
        KeyError
            If a named segment is missing from the pool.
        """
        by_key = {s.key: s for s in segments}
        missing = [k for k in self.train + self.validation if k not in by_key]
        if missing:
            raise KeyError(f"segments: {len(missing)} segment(s) of dataset missing, e.g. {missing[0]}")
        return [by_key[k] for k in self.train], [by_key[k] for k in self.validation]


def _check(segments: Sequence[Segment], kind: str, train_fraction: float) -> list[Segment]:
    if kind not in TASK_KINDS:
        raise ValueError(f"kind: must be 'path' or 'target', got {kind!r}")
    if not 0 < train_fraction < 1:
        raise ValueError("train_fraction: must be in (0, 1)")
    segs = [s for s in segments if s.task_kind == kind]
    if len(segs) < 2:
        raise ValueError(f"segments: need at least 2 {kind} segments, got {len(segs)}")
    if any(s.label not in (-1, 1) for s in segs):
        raise ValueError("segments: every segment must be labelled ±1 before splitting")
    return segs


def split_random(segments: Sequence[Segment], kind: str, seed: int = 0, train_fraction: float = 0.5) -> Dataset:
    """Split one kind's segments at random, stratified by label when both labels have ≥ 2 segments.

    Parameters
    ----------
    segments : sequence of Segment
        Labelled (±1) segments; only those of `kind` are used (at least 2).
    kind : str
        "path" or "target".
    seed : int, optional
        Seed of the split; default 0.
    train_fraction : float, optional
        Share in training, in (0, 1); default 0.5.

    Returns
    -------
    Dataset

    Raises
    ------
    ValueError
        For a bad kind or fraction, fewer than 2 segments, unlabelled segments.
    """
    segs = _check(segments, kind, train_fraction)
    keys = [s.key for s in segs]
    labels = np.array([s.label for s in segs])
    counts = np.unique(labels, return_counts=True)[1]
    stratify = labels if len(counts) == 2 and counts.min() >= 2 else None
    from sklearn.model_selection import train_test_split  # lazy: not at server start-up

    tr, va = train_test_split(keys, train_size=train_fraction, stratify=stratify, random_state=seed)
    return Dataset(
        kind=kind, method="random", seed=seed, train=list(tr), validation=list(va), train_fraction=train_fraction
    )


def split_by_subject(segments: Sequence[Segment], kind: str, seed: int = 0, train_fraction: float = 0.5) -> Dataset:
    """Split one kind's segments by subject: no subject's segments on both sides (GroupShuffleSplit).

    Parameters
    ----------
    segments : sequence of Segment
        Labelled (±1) segments; only those of `kind` are used (at least 2).
    kind : str
        "path" or "target".
    seed : int, optional
        Seed of the split; default 0.
    train_fraction : float, optional
        Share in training, in (0, 1); default 0.5.

    Returns
    -------
    Dataset

    Raises
    ------
    ValueError
        For a bad kind or fraction, fewer than 2 segments, unlabelled segments, or fewer than 2 subjects.
    """
    segs = _check(segments, kind, train_fraction)
    subjects = np.array([s.subject for s in segs])
    if len(set(subjects)) < 2:
        raise ValueError("segments: a split by subject needs at least 2 subjects")
    from sklearn.model_selection import GroupShuffleSplit  # lazy: not at server start-up

    gss = GroupShuffleSplit(n_splits=1, train_size=train_fraction, random_state=seed)
    tr, va = next(gss.split(np.zeros(len(segs)), groups=subjects))
    return Dataset(
        kind=kind,
        method="subject",
        seed=seed,
        train=[segs[i].key for i in tr],
        validation=[segs[i].key for i in va],
        train_fraction=train_fraction,
    )


def make_dataset(
    segments: Sequence[Segment], kind: str, method: str = "random", seed: int = 0, *, train_fraction: float = 0.5
) -> Dataset:
    """Split one kind's segments by `method` ("random" or "subject").

    Parameters
    ----------
    segments : sequence of Segment
        Labelled (±1) segments.
    kind : str
        "path" or "target".
    method : str, optional
        "random" (default, `split_random`) or "subject" (`split_by_subject`).
    seed : int, optional
        Seed of the split; default 0.
    train_fraction : float, optional
        Share in training, in (0, 1); default 0.5.

    Returns
    -------
    Dataset

    Raises
    ------
    ValueError
        For an unknown method, or as the split functions.
    """
    if method == "random":
        return split_random(segments, kind, seed, train_fraction)
    if method == "subject":
        return split_by_subject(segments, kind, seed, train_fraction)
    raise ValueError(f"method: must be one of {METHODS}, got {method!r}")


def make_datasets(segments: Sequence[Segment], method: str = "random", seed: int = 0) -> dict[str, Dataset]:
    """Make one dataset per task kind present (with both methods: the thesis's four sets).

    Parameters
    ----------
    segments : sequence of Segment
        Labelled (±1) segments of any kinds.
    method : str, optional
        "random" (default) or "subject".
    seed : int, optional
        Seed of the splits; default 0.

    Returns
    -------
    dict of str to Dataset
        {"path": …, "target": …} for the kinds present.
    """
    kinds = sorted({s.task_kind for s in segments})
    return {k: make_dataset(segments, k, method, seed) for k in kinds}
