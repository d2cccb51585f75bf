"""Feed-forward classifiers on force features (thesis §2.3.2.2, Fig. 2.32): one tanh hidden layer and a
tanh output in [−1, 1] (+1 intentional), trained with Levenberg–Marquardt (models.lm) on targets ±1.

- StNN: 7 statistical features (Eq. 2.49–2.55) → 15 tanh → 1 tanh.
- SpNN: 10 wavelet-energy percentages (Eq. 2.83, db1) → 30 tanh → 1 tanh.

Training vectors, `mode`: "whole" (thesis: one feature vector per whole training segment) or "prefixes"
(vectors at the prefix lengths `prefix_ms` shorter than the segment, plus the whole segment, each with
the segment's label, so the net also learns what early force looks like).  Held back for early stopping:
`holdout` (15 %) of the training *segments*, stratified by label (all prefixes of a segment stay on one
side).  Inputs are z-scored with the statistics of the training vectors only.  Weights are initialised
U(±1/√fan_in) from a seeded torch.Generator; the nets run in float64.
Scoring over time: the net's output on the features of the prefix force[: round(t·1000)].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from sklearn.model_selection import train_test_split

from models.base import BaseClassifier, prefix_lengths, split_by_label
from models.features import prefix_features, wavelet_prefix_features
from models.lm import flat_parameters, levenberg_marquardt, set_flat_parameters
from models.net_modes import DEFAULT_MODE, MODES  # noqa: F401  (MODES: re-exported)
from models.segments import Segment

DEFAULT_PREFIX_MS = (35, 50, 75, 100, 150, 250, 400, 600, 1000, 1500, 2000, 3000)


class TanhNet(torch.nn.Module):
    def __init__(self, n_in: int, n_hidden: int):
        super().__init__()
        self.hidden = torch.nn.Linear(n_in, n_hidden, dtype=torch.float64)
        self.out = torch.nn.Linear(n_hidden, 1, dtype=torch.float64)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.out(torch.tanh(self.hidden(x))))


def seeded_net(n_in: int, n_hidden: int, seed: int) -> TanhNet:
    net = TanhNet(n_in, n_hidden)
    gen = torch.Generator().manual_seed(int(seed))
    with torch.no_grad():
        for layer in (net.hidden, net.out):
            bound = 1.0 / layer.in_features**0.5
            torch.nn.init.uniform_(layer.weight, -bound, bound, generator=gen)
            torch.nn.init.uniform_(layer.bias, -bound, bound, generator=gen)
    return net


class _FeatureNet(BaseClassifier):
    """A one-hidden-layer tanh net on force features, trained by Levenberg–Marquardt on targets ±1.

    Parameters
    ----------
    n_hidden : int, optional
        Hidden tanh units (default: the class's `default_hidden`, 15 for StNN, 30 for SpNN).
    mode : {"whole", "prefixes"}
        Training vectors: one per whole segment (thesis), or also one per prefix in `prefix_ms`.
    prefix_ms : sequence of int
        Prefix lengths, ms, used when `mode="prefixes"`.
    holdout : float
        Fraction of the training segments held back for early stopping, in [0, 1).
    seed : int
        Seed of the weight initialisation and of the hold-out split.
    epochs : int
        Levenberg–Marquardt epochs at most.
    max_fail : int
        Epochs without a validation improvement before stopping.
    mu : float
        Initial Levenberg–Marquardt damping.

    Attributes
    ----------
    net_ : TanhNet
        The trained net.
    x_mean_, x_std_ : ndarray
        z-score statistics of the training vectors.
    training_ : LMResult
        The training history (absent after `load`).
    """

    n_inputs = 0
    default_hidden = 0

    def __init__(
        self,
        *,
        n_hidden: int | None = None,
        mode: str = DEFAULT_MODE,
        prefix_ms: Sequence[int] = DEFAULT_PREFIX_MS,
        holdout: float = 0.15,
        seed: int = 0,
        epochs: int = 200,
        max_fail: int = 6,
        mu: float = 1e-3,
    ):
        self.n_hidden = n_hidden
        self.mode = mode
        self.prefix_ms = prefix_ms
        self.holdout = holdout
        self.seed = seed
        self.epochs = epochs
        self.max_fail = max_fail
        self.mu = mu
        super().__init__()

    def _validate_params(self) -> None:
        if self.n_hidden is None:
            self.n_hidden = self.default_hidden
        if self.mode not in MODES:
            raise ValueError(f"mode: must be one of {MODES}, got {self.mode!r}")
        if not 0 <= self.holdout < 1:
            raise ValueError("holdout: must be in [0, 1)")
        self.prefix_ms = [int(v) for v in self.prefix_ms]

    def features_at(self, force: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Feature vectors of the prefixes force[:n] for n in lengths → (len(lengths), n_inputs)."""
        raise NotImplementedError

    def _training_lengths(self, n: int) -> np.ndarray:
        if self.mode == "whole":
            return np.array([n])
        return np.array(sorted({v for v in self.prefix_ms if v < n} | {n}))

    def _vectors(self, segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
        X, y = [], []
        for s in segments:
            f = np.asarray(s.force, float)
            feats = self.features_at(f, self._training_lengths(len(f)))
            X.append(feats)
            y.append(np.full(len(feats), float(s.label)))
        return np.concatenate(X), np.concatenate(y)

    def fit(self, segments: Sequence[Segment]) -> _FeatureNet:
        """Train the net on the segments' feature vectors (z-scored, early stopping on the held back).

        Parameters
        ----------
        segments : sequence of Segment
            Labelled training segments (both classes).

        Returns
        -------
        self
        """
        split_by_label(segments)  # both classes present
        p = self.get_params()
        segs = list(segments)
        labels = [s.label for s in segs]
        held: list[Segment] = []
        fit_segs = segs
        if p["holdout"] > 0 and len(segs) >= 10:
            stratify = labels if min(labels.count(1), labels.count(-1)) >= 2 else None
            fit_segs, held = train_test_split(segs, test_size=p["holdout"], stratify=stratify, random_state=p["seed"])
        X, y = self._vectors(fit_segs)
        hx, hy = self._vectors(held) if held else (np.zeros((0, self.n_inputs)), np.zeros(0))
        all_X = np.concatenate([X, hx])  # the training set (fit part + held back) only
        self.x_mean_ = all_X.mean(axis=0)
        std = all_X.std(axis=0)
        self.x_std_ = np.where(std > 0, std, 1.0)
        Xt, yt = self._tensor(X), torch.from_numpy(y)
        Xv, yv = (self._tensor(hx), torch.from_numpy(hy)) if held else (None, None)
        self.net_ = seeded_net(self.n_inputs, int(p["n_hidden"]), int(p["seed"]))
        self._np_weights: tuple[np.ndarray, ...] | None = None
        res = levenberg_marquardt(
            self.net_, Xt, yt, X_val=Xv, y_val=yv, mu=p["mu"], epochs=p["epochs"], max_fail=p["max_fail"]
        )
        self.training_ = res
        self._fitted_metadata(
            segments,
            n_vectors=int(len(X) + (len(Xv) if Xv is not None else 0)),
            n_held_back=len(held),
            epochs=res.epochs,
            best_epoch=res.best_epoch,
            stop_reason=res.stop_reason,
            final_train_mse=res.train_mse[-1],
            final_val_mse=res.val_mse[-1] if res.val_mse else None,
        )
        return self

    def _tensor(self, X: np.ndarray) -> torch.Tensor:
        return torch.from_numpy((np.asarray(X, float) - self.x_mean_) / self.x_std_)

    def predict_features(self, X: np.ndarray) -> np.ndarray:
        """The net's output on raw feature vectors.

        Parameters
        ----------
        X : ndarray, shape (n, n_inputs) or (n_inputs,)
            Feature vectors before z-scoring.

        Returns
        -------
        ndarray, shape (n,)
            Outputs in [−1, 1], +1 intentional.
        """
        with torch.no_grad():
            return self.net_(self._tensor(np.atleast_2d(X))).numpy().reshape(-1)

    def predict_one(self, x) -> float:
        """The net on one raw feature vector with numpy (the online path: no torch call overhead)."""
        w = getattr(self, "_np_weights", None)
        if w is None:
            w = self._np_weights = tuple(
                p.detach().numpy().copy()
                for p in (self.net_.hidden.weight, self.net_.hidden.bias, self.net_.out.weight, self.net_.out.bias)
            )
        z = (np.asarray(x, float) - self.x_mean_) / self.x_std_
        return float(np.tanh(w[2] @ np.tanh(w[0] @ z + w[1]) + w[3])[0])

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        """The net's output in [−1, 1] on the features of the prefix force[: round(t·1000)] at each time t
        (see `Classifier.score_over_time`)."""
        self._check_fitted()
        f = np.asarray(segment.force, float)
        n = prefix_lengths(times, len(f))
        uniq, inv = np.unique(n, return_inverse=True)
        return self.predict_features(self.features_at(f, uniq))[inv]

    def _get_state(self) -> dict[str, np.ndarray]:
        return {"theta": flat_parameters(self.net_).numpy(), "x_mean": self.x_mean_, "x_std": self.x_std_}

    def _set_state(self, arrays: dict[str, np.ndarray]) -> None:
        self.net_ = seeded_net(self.n_inputs, int(self.n_hidden or self.default_hidden), int(self.seed))
        set_flat_parameters(self.net_, torch.from_numpy(np.asarray(arrays["theta"], float)))
        self._np_weights = None
        self.x_mean_, self.x_std_ = np.asarray(arrays["x_mean"], float), np.asarray(arrays["x_std"], float)


class StNN(_FeatureNet):
    """Statistical-feature net, 7 → 15 tanh → 1 tanh."""

    name = "stnn"
    n_inputs = 7
    default_hidden = 15

    def features_at(self, force, lengths):
        return prefix_features(force)[np.asarray(lengths, dtype=np.int64) - 1]


class SpNN(_FeatureNet):
    """Wavelet-energy net, 10 → 30 tanh → 1 tanh."""

    name = "spnn"
    n_inputs = 10
    default_hidden = 30

    def features_at(self, force, lengths):
        return wavelet_prefix_features(force, lengths)
