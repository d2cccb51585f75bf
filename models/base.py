"""The classifier interface (docs/contracts.md, reference note "Classifiers — one interface").

In the spirit of scikit-learn estimators: `fit(training segments)` returns self; `score_over_time(segment,
times)` gives one score per time t (s after the segment start), higher = more intentional, causal: the
score at t uses only `force[: round(t·1000)]` (at least one sample; beyond the segment end, the whole
segment).  `save(path)` writes one .npz file (or into a binary file object) (arrays + a JSON header, no pickle) and `load(path)` reads it
back — `models.registry.load` dispatches on the stored classifier name (so base never imports the registry).  `metadata` holds the dataset,
seed, hyper-parameters and library versions.
"""
from __future__ import annotations

import hashlib
import json
from importlib.metadata import version
from pathlib import Path
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from models.segments import FS, Segment


@runtime_checkable
class Classifier(Protocol):
    name: str
    metadata: dict

    def fit(self, segments: Sequence[Segment]) -> "Classifier": ...
    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray: ...
    def save(self, path) -> None: ...


def library_versions() -> dict[str, str]:
    """Installed distribution versions (importlib.metadata: pywt's own __version__ lags its wheel)."""
    dists = {"numpy": "numpy", "torch": "torch", "hmmlearn": "hmmlearn", "pywt": "PyWavelets",
             "sklearn": "scikit-learn"}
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
        raise ValueError(f"segments: training needs both classes (got {len(pos)} intentional, "
                         f"{len(neg)} unintentional)")
    return pos, neg


class BaseClassifier:
    """Shared plumbing: hyper-parameters, metadata, save/load.  Subclasses set `name`, implement
    `fit`, `score_over_time`, `_get_state() -> dict[str, np.ndarray]` and `_set_state(arrays)`."""

    name = "base"

    def __init__(self, **params):
        self.params = dict(params)
        self.metadata: dict = {"classifier": self.name, "params": dict(params)}
        self.fitted = False

    def _fitted_metadata(self, segments: Sequence[Segment], **extra) -> None:
        self.metadata.update({
            "classifier": self.name, "params": dict(self.params), "versions": library_versions(),
            "n_train": len(segments), "n_intentional": sum(s.label == 1 for s in segments),
            "n_unintentional": sum(s.label == -1 for s in segments),
            "train_digest": training_digest(segments), **extra})
        self.fitted = True

    def set_dataset(self, dataset_id, seed=None) -> None:
        self.metadata["dataset"] = dataset_id
        if seed is not None:
            self.metadata["dataset_seed"] = seed

    def _check_fitted(self) -> None:
        if not self.fitted:
            raise RuntimeError(f"{self.name}: not fitted")

    def _get_state(self) -> dict[str, np.ndarray]:
        return {}

    def _set_state(self, arrays: dict[str, np.ndarray]) -> None:
        pass

    def save(self, path) -> None:
        self._check_fitted()
        header = json.dumps({"name": self.name, "params": self.params, "metadata": self.metadata})
        arrays = {f"s_{k}": np.asarray(v) for k, v in self._get_state().items()}
        if hasattr(path, "write"):          # a binary file object (e.g. io.BytesIO for the store)
            np.savez(path, header=np.array(header), **arrays)
            return
        with open(Path(path), "wb") as fh:
            np.savez(fh, header=np.array(header), **arrays)

    @classmethod
    def load(cls, path) -> "BaseClassifier":
        """Read a saved classifier of this class (`models.registry.load` reads one of any class)."""
        header, arrays = read_saved(path)
        if header["name"] != cls.name:
            raise ValueError(f"path: holds a {header['name']!r} model, not {cls.name!r}")
        return cls.from_saved(header, arrays)

    @classmethod
    def from_saved(cls, header: dict, arrays: dict[str, np.ndarray]) -> "BaseClassifier":
        """The fitted classifier of a saved header and state (see `read_saved`)."""
        obj = cls(**header["params"])
        obj.metadata = header["metadata"]
        obj._set_state(arrays)
        obj.fitted = True
        return obj


def read_saved(path) -> tuple[dict, dict[str, np.ndarray]]:
    """(JSON header, state arrays) of a file written by `BaseClassifier.save` (a path or binary file object)."""
    with np.load(path if hasattr(path, "read") else Path(path), allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        arrays = {k[2:]: z[k] for k in z.files if k.startswith("s_")}
    return header, arrays
