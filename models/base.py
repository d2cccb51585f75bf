"""The classifier interface (docs/contracts.md; docs/method.md §7).

In the spirit of scikit-learn estimators: `fit(training segments)` returns self; `score_over_time(segment,
times)` gives one score per time t (s after the segment start), higher = more intentional, causal: the
score at t uses only `force[: round(t·1000)]` (at least one sample; beyond the segment end, the whole
segment).  `save(path)` writes one .npz file (or into a binary file object) (arrays + a JSON header, no pickle) and `load(path)` reads it
back — `models.registry.load` dispatches on the stored classifier name (so base never imports the registry).  `metadata` holds the dataset,
seed, hyper-parameters and library versions.
"""

from __future__ import annotations

import hashlib
import inspect
import json
from collections.abc import Sequence
from importlib.metadata import version
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from models.segments import FS, Segment

# Model file layout: one .npz with `header` (JSON: name, format, params, metadata) and `s_<key>` arrays.
# Format 1 is the only layout so far; files written before the `format` field existed are format 1.
FORMAT_VERSION = 1


@runtime_checkable
class Classifier(Protocol):
    name: str
    metadata: dict

    def fit(self, segments: Sequence[Segment]) -> Classifier:
        """Learn from labelled training segments (both classes).

        Parameters
        ----------
        segments : sequence of Segment
            Training segments, label +1 (intentional) or −1 (unintentional).

        Returns
        -------
        Classifier
            self, fitted.
        """
        ...

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        """Causal scores of one segment: the score at t uses only force[: round(t·1000)].

        Parameters
        ----------
        segment : Segment
            The violation segment.
        times : ndarray
            Times after the segment start, s (beyond the segment end: the whole segment).

        Returns
        -------
        ndarray
            One score per time, higher = more intentional.
        """
        ...

    def save(self, path) -> None: ...


def library_versions() -> dict[str, str]:
    """Installed distribution versions (importlib.metadata: pywt's own __version__ lags its wheel)."""
    dists = {
        "numpy": "numpy",
        "torch": "torch",
        "hmmlearn": "hmmlearn",
        "pywt": "PyWavelets",
        "sklearn": "scikit-learn",
    }
    return {key: version(dist) for key, dist in dists.items()}


def prefix_lengths(times: np.ndarray, n_samples: int) -> np.ndarray:
    """Samples available at each time t: round(t·1000) clipped to [1, n_samples]."""
    t = np.asarray(times, dtype=float)
    if n_samples < 1:
        raise ValueError("segment: has no samples")
    if not np.all(np.isfinite(t)):
        raise ValueError("times: must be finite")
    return np.clip(np.rint(t * FS).astype(np.int64), 1, n_samples)


def training_digest(segments: Sequence[Segment]) -> str:
    """SHA-1 of the sorted segment keys and labels: identifies the exact training set of a fitted model."""
    text = "\n".join(sorted(f"{s.key}:{s.label}" for s in segments))
    return hashlib.sha1(text.encode()).hexdigest()


def split_by_label(segments: Sequence[Segment]) -> tuple[list[Segment], list[Segment]]:
    pos = [s for s in segments if s.label == 1]
    neg = [s for s in segments if s.label == -1]
    if not pos or not neg:
        raise ValueError(
            f"segments: training needs both classes (got {len(pos)} intentional, {len(neg)} unintentional)"
        )
    return pos, neg


class BaseClassifier:
    """Shared plumbing of the classifiers, in the scikit-learn estimator style.

    Subclasses set `name`, take their hyper-parameters as explicit keyword arguments of `__init__`
    (stored unchanged under the same attribute names, then `_validate_params()`), and implement `fit`,
    `score_over_time`, `_get_state() -> dict[str, np.ndarray]` and `_set_state(arrays)`.  Attributes
    learnt by `fit` (or restored by `load`) end with an underscore; `metadata` records the dataset,
    seed, hyper-parameters and library versions.
    """

    name = "base"
    parallel_fit = False  # True: `fit(segments, executor=...)` runs its independent parts on the executor

    def __init__(self) -> None:
        self._validate_params()
        self.metadata: dict = {"classifier": self.name, "params": self.get_params()}

    @classmethod
    def param_names(cls) -> list[str]:
        """The hyper-parameter names: the keyword arguments of the constructor.

        Returns
        -------
        list of str
        """
        sig = inspect.signature(cls.__init__)
        return [
            p.name
            for p in sig.parameters.values()
            if p.name != "self" and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
        ]

    @classmethod
    def defaults(cls) -> dict:
        """The default hyper-parameters (those of an instance built without arguments).

        Returns
        -------
        dict
            Hyper-parameter name to default value.
        """
        return cls().get_params()

    def get_params(self, deep: bool = True) -> dict:
        """The hyper-parameters (scikit-learn `get_params`).

        Parameters
        ----------
        deep : bool
            Accepted for scikit-learn compatibility; the classifiers hold no nested estimators.

        Returns
        -------
        dict
            Hyper-parameter name to value.
        """
        return {k: getattr(self, k) for k in self.param_names()}

    @property
    def params(self) -> dict:
        """The hyper-parameters as a dict (read-only view of `get_params()`)."""
        return self.get_params()

    def set_params(self, **params) -> BaseClassifier:
        """Change hyper-parameters (scikit-learn `set_params`); an unknown name is a ValueError.

        Parameters
        ----------
        **params
            Hyper-parameter name to new value; each name must be one of `param_names()`.

        Returns
        -------
        BaseClassifier
            self.
        """
        known = self.param_names()
        unknown = sorted(set(params) - set(known))
        if unknown:
            raise ValueError(
                f"{self.name}: unknown hyper-parameter(s) {', '.join(unknown)}; known: {', '.join(known) or 'none'}"
            )
        old = self.get_params()
        for k, v in params.items():
            setattr(self, k, v)
        try:
            self._validate_params()
        except (TypeError, ValueError):
            for k, v in old.items():
                setattr(self, k, v)
            raise
        self.metadata["params"] = self.get_params()
        return self

    def fit(self, segments: Sequence[Segment]) -> BaseClassifier:
        """Learn from labelled training segments; returns self (the `Classifier` protocol, above)."""
        raise NotImplementedError(f"{type(self).__name__}: fit is not implemented")

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        """Causal scores of one segment, one per time (the `Classifier` protocol, above)."""
        raise NotImplementedError(f"{type(self).__name__}: score_over_time is not implemented")

    def _validate_params(self) -> None:
        """Check (and normalise) the hyper-parameter attributes; raise ValueError naming the field."""

    @property
    def is_fitted(self) -> bool:
        """True once `fit` (or `load`) has set the fitted attributes."""
        return hasattr(self, "n_train_")

    def _fitted_metadata(self, segments: Sequence[Segment], **extra) -> None:
        self.metadata.update(
            {
                "classifier": self.name,
                "params": dict(self.params),
                "versions": library_versions(),
                "n_train": len(segments),
                "n_intentional": sum(s.label == 1 for s in segments),
                "n_unintentional": sum(s.label == -1 for s in segments),
                "train_digest": training_digest(segments),
                **extra,
            }
        )
        self.n_train_ = len(segments)

    def set_dataset(self, dataset_id, seed=None) -> None:
        self.metadata["dataset"] = dataset_id
        if seed is not None:
            self.metadata["dataset_seed"] = seed

    def _check_fitted(self) -> None:
        if not self.is_fitted:
            raise RuntimeError(f"{self.name}: not fitted")

    def _get_state(self) -> dict[str, np.ndarray]:
        return {}

    def _set_state(self, arrays: dict[str, np.ndarray]) -> None:
        pass

    def save(self, path) -> None:
        self._check_fitted()
        header = json.dumps(
            {"name": self.name, "format": FORMAT_VERSION, "params": self.get_params(), "metadata": self.metadata}
        )
        arrays = {f"s_{k}": np.asarray(v) for k, v in self._get_state().items()}
        if hasattr(path, "write"):  # a binary file object (e.g. io.BytesIO for the store)
            np.savez(path, header=np.array(header), **arrays)  # type: ignore[arg-type]  # numpy stub: **kwds vs allow_pickle
            return
        with open(Path(path), "wb") as fh:
            np.savez(fh, header=np.array(header), **arrays)  # type: ignore[arg-type]  # numpy stub: **kwds vs allow_pickle

    @classmethod
    def load(cls, path) -> BaseClassifier:
        """Read a saved classifier of this class (`models.registry.load` reads one of any class)."""
        header, arrays = read_saved(path)
        if header["name"] != cls.name:
            raise ValueError(f"path: holds a {header['name']!r} model, not {cls.name!r}")
        return cls.from_saved(header, arrays)

    @classmethod
    def from_saved(cls, header: dict, arrays: dict[str, np.ndarray]) -> BaseClassifier:
        """The fitted classifier of a saved header and state (see `read_saved`)."""
        if header.get("format", 1) > FORMAT_VERSION:  # files before the field was added are format 1
            raise ValueError(
                f"path: model file format {header['format']} is newer than this aclab reads ({FORMAT_VERSION})"
            )
        obj = cls(**header["params"])
        obj.metadata = header["metadata"]
        obj._set_state(arrays)
        obj.n_train_ = int(obj.metadata.get("n_train", 0))
        return obj


def read_saved(path) -> tuple[dict, dict[str, np.ndarray]]:
    """(JSON header, state arrays) of a file written by `BaseClassifier.save` (a path or binary file object)."""
    with np.load(path if hasattr(path, "read") else Path(path), allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        arrays = {k[2:]: z[k] for k in z.files if k.startswith("s_")}
    return header, arrays
