"""Prefix boosting (issue 27): a causal gradient-boosted classifier on the features of the contact *so far*.

Training rows: every training segment contributes the features (models.prefix_features) of its prefixes at
the decision instants n = P, 2P, … ms (P = `step_ms`, default 35 ms: the evaluation grid's step and the
online scorer's decision period) up to `max_ms` and within the segment, plus its first `min(n, P)` samples,
each row with the segment's label; scikit-learn's HistGradientBoostingClassifier (binary log-loss) is fitted
on them with a fixed number of iterations (its own early stopping would hold out random *rows*, i.e.
prefixes of the training segments themselves).  Score at t: the model's log-odds on the features of
force[: round(t·1000)] (and the device signals up to there with `feature_set="device"`), so it is causal by
construction.  The trees are kept as arrays (models/trees.py) and scored by numba, offline and live.

`feature_set` names the information used: "force" (|f| only, the thesis's) or "device" (|f| and what a real
Omni also measures); `exclude` drops features by name (the ablation table).  Reports and figures carry the
set in the display name ("PBoost (force)").
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from sklearn.ensemble import HistGradientBoostingClassifier
from threadpoolctl import threadpool_limits

from models.base import BaseClassifier, prefix_lengths, split_by_label
from models.prefix_features import ALL_FEATURES, FEATURE_SETS, PrefixStream, features_at
from models.segments import Segment
from models.trees import TREE_ARRAYS, flatten, raw_score, raw_score_one


class PrefixBoost(BaseClassifier):
    """Gradient-boosted trees on the features of the contact so far (see the module docstring).

    Parameters
    ----------
    feature_set : {"force", "device"}
        Which features: |f| only, or |f| and the device signals.
    exclude : sequence of str
        Feature names left out (each must belong to the set).
    step_ms : int
        Training prefixes every `step_ms` samples (ms).
    max_ms : int
        Longest training prefix, ms.
    max_iter : int
        Boosting iterations (trees).
    learning_rate : float
        Shrinkage.
    max_leaf_nodes : int
        Leaves per tree at most.
    min_samples_leaf : int
        Training rows per leaf at least.
    l2_regularization : float
        L2 penalty on the leaf values.
    class_weight : {None, "balanced"}
        Row weights by class.
    n_threads : int
        OpenMP threads of the fit (threadpoolctl; default 1: on a loaded 2-core machine two threads fitted
        25× slower than one, measured).
    seed : int
        Random state of the booster (it subsamples nothing here; recorded for the interface).

    Attributes
    ----------
    trees_ : dict of str to numpy.ndarray
        The flattened trees (models/trees.py), feature indices into ALL_FEATURES.
    columns_ : numpy.ndarray
        The ALL_FEATURES columns the model uses, in training order.
    """

    name = "pboost"

    def __init__(
        self,
        *,
        feature_set: str = "force",
        exclude: Sequence[str] = (),
        step_ms: int = 35,
        max_ms: int = 4000,
        max_iter: int = 200,
        learning_rate: float = 0.1,
        max_leaf_nodes: int = 15,
        min_samples_leaf: int = 50,
        l2_regularization: float = 1.0,
        class_weight: str | None = None,
        n_threads: int = 1,
        seed: int = 0,
    ):
        self.feature_set = feature_set
        self.exclude = exclude
        self.step_ms = step_ms
        self.max_ms = max_ms
        self.max_iter = max_iter
        self.learning_rate = learning_rate
        self.max_leaf_nodes = max_leaf_nodes
        self.min_samples_leaf = min_samples_leaf
        self.l2_regularization = l2_regularization
        self.class_weight = class_weight
        self.n_threads = n_threads
        self.seed = seed
        super().__init__()

    def _validate_params(self) -> None:
        if self.feature_set not in FEATURE_SETS:
            raise ValueError(f"feature_set: must be one of {', '.join(FEATURE_SETS)}, got {self.feature_set!r}")
        self.exclude = [str(e) for e in self.exclude]
        unknown = sorted(set(self.exclude) - set(FEATURE_SETS[self.feature_set]))
        if unknown:
            raise ValueError(f"exclude: {', '.join(unknown)} not in the {self.feature_set} feature set")
        if len(set(self.exclude)) >= len(FEATURE_SETS[self.feature_set]):
            raise ValueError("exclude: leaves no feature")
        for k in ("step_ms", "max_ms", "max_iter", "max_leaf_nodes", "min_samples_leaf", "n_threads"):
            v = getattr(self, k)
            if int(v) != v or v < 1:
                raise ValueError(f"{k}: must be a whole number ≥ 1, got {v!r}")
            setattr(self, k, int(v))
        if self.max_leaf_nodes < 2:
            raise ValueError("max_leaf_nodes: must be ≥ 2")
        if not 0 < float(self.learning_rate) <= 1:
            raise ValueError("learning_rate: must be in (0, 1]")
        if float(self.l2_regularization) < 0:
            raise ValueError("l2_regularization: must be ≥ 0")
        if self.class_weight not in (None, "balanced"):
            raise ValueError('class_weight: must be None or "balanced"')

    @property
    def features(self) -> list[str]:
        """The names of the features the model uses."""
        return [f for f in FEATURE_SETS[self.feature_set] if f not in set(self.exclude)]

    @property
    def uses_device(self) -> bool:
        return any(f not in FEATURE_SETS["force"] for f in self.features)

    def training_lengths(self, n: int) -> np.ndarray:
        """Prefix lengths (samples) of the training rows of an n-sample segment."""
        top = min(n, self.max_ms)
        return np.unique(np.r_[np.arange(self.step_ms, top + 1, self.step_ms), min(n, self.step_ms)])

    def _rows(self, segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
        cols = self._columns()
        X = [features_at(s, self.training_lengths(s.n), self.uses_device)[:, cols] for s in segments]
        y = [np.full(len(x), int(s.label == 1)) for x, s in zip(X, segments)]
        return np.concatenate(X), np.concatenate(y)

    def _columns(self) -> np.ndarray:
        return np.array([ALL_FEATURES.index(f) for f in self.features], dtype=np.int64)

    def fit(self, segments: Sequence[Segment]) -> PrefixBoost:
        """Fit the booster on the prefixes of the training segments.

        Parameters
        ----------
        segments : sequence of Segment
            Labelled training segments (both classes; with device features, cut with device signals).

        Returns
        -------
        self
        """
        split_by_label(segments)
        t0 = time.perf_counter()
        X, y = self._rows(segments)
        est = HistGradientBoostingClassifier(
            max_iter=self.max_iter,
            learning_rate=float(self.learning_rate),
            max_leaf_nodes=self.max_leaf_nodes,
            min_samples_leaf=self.min_samples_leaf,
            l2_regularization=float(self.l2_regularization),
            class_weight=self.class_weight,
            early_stopping=False,
            random_state=int(self.seed),
        )
        with threadpool_limits(limits=self.n_threads, user_api="openmp"):
            est.fit(X, y)
        trees = flatten(est)
        cols = self._columns()
        trees["feature"] = cols[trees["feature"]]  # indices into ALL_FEATURES (a leaf's 0 stays harmless)
        self._set_trees(trees)
        self.columns_ = cols
        self.estimator_ = est  # kept for inspection until saved (not stored: the arrays are)
        self._fitted_metadata(
            segments,
            feature_set=self.feature_set,
            features=self.features,
            n_rows=int(len(y)),
            fit_seconds=round(time.perf_counter() - t0, 3),
        )
        return self

    def _set_trees(self, trees: dict[str, np.ndarray]) -> None:
        self.trees_ = trees
        self._tuple = tuple(trees[k] for k in TREE_ARRAYS)

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        """The log-odds of "intentional" on the features of force[: round(t·1000)] at each t (causal)."""
        self._check_fitted()
        n = prefix_lengths(times, segment.n)
        return raw_score(self.trees_, features_at(segment, n, self.uses_device))

    def stream(self) -> PrefixBoostStream:
        """A live scorer of one contact at a time (models.online OnlineScorer uses it)."""
        self._check_fitted()
        return PrefixBoostStream(self)

    def _get_state(self) -> dict[str, np.ndarray]:
        return {**{f"tree_{k}": v for k, v in self.trees_.items()}, "columns": self.columns_}

    def _set_state(self, arrays: dict[str, np.ndarray]) -> None:
        self._set_trees({k: np.ascontiguousarray(arrays[f"tree_{k}"]) for k in TREE_ARRAYS})
        self.columns_ = np.asarray(arrays["columns"], np.int64)


class PrefixBoostStream:
    """Push samples of the open contact, read the model's score of the prefix so far (O(1) per sample)."""

    needs_row = True

    def __init__(self, model: PrefixBoost):
        self.model = model
        self.features = PrefixStream(model.uses_device)
        self.needs_row = model.uses_device

    def reset(self) -> None:
        self.features.reset()

    def push(self, fbar: float, penetration: float, row=None) -> None:
        self.features.push(fbar, penetration, row)

    def score(self) -> float:
        """Equal to `score_over_time(prefix, [n / 1000])` of the samples pushed since the reset."""
        return raw_score_one(self.model._tuple, self.features.features())
