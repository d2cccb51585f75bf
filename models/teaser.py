"""TEASER, the field's early time-series classifier (Schäfer & Leser 2020), as a recogniser (issue 27).

The implementation is sktime's `TEASER` (sktime 1.2.0): a slave classifier (WEASEL, the paper's) at each
classification point, a one-class SVM per point that judges whether the slave's probabilities are safe,
and a tuned count of consecutive safe and equal predictions before TEASER decides.  aeon's TEASER (the
same authors' code after the fork) cannot be installed beside numba 0.68.1: aeon 1.6.0 requires
numba < 0.64 ("ResolutionImpossible: aeon 1.6.0 depends on numba<0.64.0 and >=0.55"), older aeon releases
older still.

The contact as a series: f̄ in means over `bin_ms` bins (default 20 ms) up to the last classification point
(`points_ms`, default 0.2, 0.4, 0.7, 1, 2 s); a contact that ended earlier is padded with zeros (its force
after the end).  *Decide by t or abstain*: TEASER either decides at a classification point t_k ≤ t (the
first point whose prediction it accepts) or has not decided yet.  The score at t is 0.5 while it abstains
and, once it decided at t_k, the slave's probability of "intentional" there (held): > 0.5 for a decision
"intentional", < 0.5 for "unintentional".  A Γ ≥ 0.5 therefore flags only contacts TEASER called
intentional (Γ between 0.5 and 1 trades them by confidence), so the held-out operating point works as for
the other recognisers.  Causal: the point t_k uses the bins before t_k only, and the first accepted point
depends on the points up to it only.

Training time is bounded by `max_series` (a stratified, seeded subsample of the training contacts) and
the few points: 5 points × (1 + 5 cross-validation) WEASEL fits each.  sktime's estimators carry no
`__sklearn_tags__`, which scikit-learn ≥ 1.6's `cross_val_predict` (inside TEASER's fit) requires, so the
WEASEL is given them (`_Weasel`).  A fitted TEASER holds WEASEL dictionaries and SVMs that only pickle
can store, and models/base.py stores no pickle: `save` keeps the training series, labels and parameters,
and `load` refits them (seeded: the same scores, the test checks).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence

import numpy as np

from models.base import BaseClassifier, prefix_lengths, split_by_label
from models.segments import Segment

DEFAULT_POINTS_MS = (200, 400, 700, 1000, 2000)


def binned(force: np.ndarray, bin_ms: int, n_bins: int) -> np.ndarray:
    """Mean f̄ over consecutive `bin_ms`-sample bins, the first `n_bins` bins (zeros past the contact's end).

    Parameters
    ----------
    force : numpy.ndarray
        f̄ samples, N.
    bin_ms : int
        Samples (ms) per bin.
    n_bins : int
        Bins returned.

    Returns
    -------
    numpy.ndarray
        Shape (n_bins,).
    """
    f = np.zeros(bin_ms * n_bins)
    m = min(len(force), len(f))
    f[:m] = np.asarray(force, float)[:m]
    return f.reshape(n_bins, bin_ms).mean(axis=1)


def _weasel_class():
    from sklearn.utils import ClassifierTags, InputTags, Tags, TargetTags
    from sktime.classification.dictionary_based import WEASEL

    class _Weasel(WEASEL):
        """sktime's WEASEL with the scikit-learn tags cross_val_predict asks for (see the module docstring)."""

        def __sklearn_tags__(self):
            return Tags(
                estimator_type="classifier",
                target_tags=TargetTags(required=True),
                classifier_tags=ClassifierTags(),
                input_tags=InputTags(),
            )

    return _Weasel


def _cache_key(s: Segment) -> tuple:
    return (s.key, s.n, float(np.asarray(s.force, float).sum()))


class Teaser(BaseClassifier):
    """TEASER (sktime) on the binned force of the contact, decide by t or abstain (see the module docstring).

    Parameters
    ----------
    bin_ms : int
        Samples (ms) per series point.
    points_ms : sequence of int
        Classification points, ms (multiples of `bin_ms`, at least 10 bins for WEASEL's windows).
    max_series : int
        Training contacts at most (stratified, seeded subsample).
    alphabet_size : int
        WEASEL's SFA alphabet.
    bigrams : bool
        WEASEL's bigrams (off by default: they double its time).
    window_inc : int
        WEASEL's window increment.
    seed : int
        Random state of TEASER, WEASEL and the subsample.

    Attributes
    ----------
    teaser_ : sktime TEASER
        The fitted early classifier.
    X_, y_ : numpy.ndarray
        The training series (n, 1, n_bins) and labels (1 intentional, 0 not): what `save` keeps.
    """

    name = "teaser"

    def __init__(
        self,
        *,
        bin_ms: int = 20,
        points_ms: Sequence[int] = DEFAULT_POINTS_MS,
        max_series: int = 600,
        alphabet_size: int = 4,
        bigrams: bool = False,
        window_inc: int = 4,
        seed: int = 0,
    ):
        self.bin_ms = bin_ms
        self.points_ms = points_ms
        self.max_series = max_series
        self.alphabet_size = alphabet_size
        self.bigrams = bigrams
        self.window_inc = window_inc
        self.seed = seed
        super().__init__()

    def _validate_params(self) -> None:
        for k in ("bin_ms", "max_series", "alphabet_size", "window_inc"):
            v = getattr(self, k)
            if int(v) != v or v < 1:
                raise ValueError(f"{k}: must be a whole number ≥ 1, got {v!r}")
            setattr(self, k, int(v))
        pts = sorted({int(p) for p in self.points_ms})
        if not pts or any(p % self.bin_ms for p in pts):
            raise ValueError(f"points_ms: must be multiples of bin_ms ({self.bin_ms} ms), got {self.points_ms!r}")
        if pts[0] < 10 * self.bin_ms:
            raise ValueError(f"points_ms: the first point needs ≥ 10 bins (≥ {10 * self.bin_ms} ms) for WEASEL")
        self.points_ms = pts
        if self.max_series < 10:
            raise ValueError("max_series: must be ≥ 10")
        self.bigrams = bool(self.bigrams)

    @property
    def n_bins(self) -> int:
        return self.points_ms[-1] // self.bin_ms

    def series(self, segments: Sequence[Segment]) -> np.ndarray:
        """The contacts as TEASER's input, shape (n, 1, n_bins)."""
        return np.stack([binned(s.force, self.bin_ms, self.n_bins) for s in segments])[:, None, :]

    def _subsample(self, segments: Sequence[Segment]) -> list[Segment]:
        segs = list(segments)
        if len(segs) <= self.max_series:
            return segs
        from sklearn.model_selection import train_test_split

        keep, _ = train_test_split(
            segs, train_size=self.max_series, stratify=[s.label for s in segs], random_state=self.seed
        )
        return list(keep)

    def fit(self, segments: Sequence[Segment]) -> Teaser:
        """Fit TEASER on (a subsample of) the training contacts.

        Parameters
        ----------
        segments : sequence of Segment
            Labelled training segments (both classes).

        Returns
        -------
        self
        """
        split_by_label(segments)
        t0 = time.perf_counter()
        used = self._subsample(segments)
        X, y = self.series(used), np.array([int(s.label == 1) for s in used])
        self._fit_arrays(X, y)
        self._fitted_metadata(
            segments, n_series=len(used), points_ms=self.points_ms, fit_seconds=round(time.perf_counter() - t0, 3)
        )
        return self

    def _fit_arrays(self, X: np.ndarray, y: np.ndarray) -> None:
        from sktime.classification.early_classification import TEASER

        weasel = _weasel_class()(
            support_probabilities=True,
            alphabet_size=self.alphabet_size,
            bigrams=self.bigrams,
            window_inc=self.window_inc,
            random_state=self.seed,
        )
        points = [p // self.bin_ms for p in self.points_ms]
        self.teaser_ = TEASER(estimator=weasel, classification_points=points, random_state=self.seed)
        with warnings.catch_warnings():  # WEASEL's logistic regression warns of deprecated arguments (sklearn 1.8+)
            warnings.simplefilter("ignore", FutureWarning)
            warnings.simplefilter("ignore", UserWarning)
            self.teaser_.fit(X, y.astype(str))
        self.X_, self.y_ = X, y

    def decisions(self, segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
        """TEASER's decision of each contact: the time it decided (s, inf if never) and P(intentional) there.

        Parameters
        ----------
        segments : sequence of Segment

        Returns
        -------
        tuple of numpy.ndarray
            (decision time, s; inf = abstained to the end), (probability of "intentional", 0.5 if abstained).
        """
        self._check_fitted()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            warnings.simplefilter("ignore", UserWarning)
            proba, accept = self.teaser_.predict_proba(self.series(segments))
        idx = np.asarray(self.teaser_.state_info, dtype=np.int64)[:, 0]
        col = list(self.teaser_.classes_).index("1")
        when = np.where(accept, np.asarray(self.points_ms, float)[idx] / 1000.0, np.inf)
        p = np.where(accept, np.asarray(proba, float)[:, col], 0.5)
        return when, p

    def prime(self, segments: Sequence[Segment]) -> None:
        """Decide many contacts in one TEASER call and keep the answers for `score_over_time` (a speed-up:
        one call per contact costs WEASEL's transform each time).  Keyed by the contact's key, length and
        force sum, so a changed contact is decided again."""
        when, p = self.decisions(segments)
        self._cache = {_cache_key(s): (w, q) for s, w, q in zip(segments, when, p)}

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        """0.5 until TEASER decides; from its decision point on, P(intentional) there (causal)."""
        prefix_lengths(times, max(segment.n, 1))  # refuses non-finite times
        hit = getattr(self, "_cache", {}).get(_cache_key(segment))
        if hit is None:
            w, q = self.decisions([segment])
            hit = (w[0], q[0])
        t = np.rint(np.asarray(times, float) * 1000.0) / 1000.0
        return np.where(t >= hit[0] - 1e-9, hit[1], 0.5)

    def _get_state(self) -> dict[str, np.ndarray]:
        return {"X": self.X_, "y": self.y_}

    def _set_state(self, arrays: dict[str, np.ndarray]) -> None:
        self._fit_arrays(np.asarray(arrays["X"], float), np.asarray(arrays["y"], np.int64))
