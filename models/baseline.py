"""Trivial baseline: the score at t is the current force magnitude f̄ at t (the last available sample).

It shows how far a single threshold on the force goes, so anyone can see whether a data set is trivial.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from device.contract import FS
from models.base import BaseClassifier, prefix_lengths
from models.segments import Segment


class ForceBaseline(BaseClassifier):
    name = "baseline"

    def fit(self, segments: Sequence[Segment]) -> ForceBaseline:
        self._fitted_metadata(segments)
        return self

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        self._check_fitted()
        n = prefix_lengths(times, segment.n)
        return np.asarray(segment.force, dtype=float)[n - 1]


class ContactTimeBaseline(BaseClassifier):
    """Trivial baseline with no force information: the score at t is the contact time so far, min(t, T_seg)
    in s.  In the active convention every segment still in contact at t has the same score, so its AUC is
    exactly 0.5 there: whatever it wins elsewhere comes from "the contact has ended", not from intent."""

    name = "contact_time"

    def fit(self, segments: Sequence[Segment]) -> ContactTimeBaseline:
        self._fitted_metadata(segments)
        return self

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        self._check_fitted()
        return prefix_lengths(times, segment.n) / FS
