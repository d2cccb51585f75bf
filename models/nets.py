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

from typing import Sequence

import numpy as np
import torch
from sklearn.model_selection import train_test_split

from models.base import BaseClassifier, prefix_lengths, split_by_label
from models.features import prefix_features, wavelet_prefix_features
from models.lm import flat_parameters, levenberg_marquardt, set_flat_parameters
from models.segments import Segment

MODES = ("whole", "prefixes")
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
            bound = 1.0 / layer.in_features ** 0.5
            torch.nn.init.uniform_(layer.weight, -bound, bound, generator=gen)
            torch.nn.init.uniform_(layer.bias, -bound, bound, generator=gen)
    return net


class _FeatureNet(BaseClassifier):
    n_inputs = 0
    n_hidden = 0

    @classmethod
    def defaults(cls) -> dict:
        return {"n_hidden": cls.n_hidden, "mode": "whole", "prefix_ms": list(DEFAULT_PREFIX_MS),
                "holdout": 0.15, "seed": 0, "epochs": 200, "max_fail": 6, "mu": 1e-3}

    def __init__(self, **params):
        params = {**self.defaults(), **params}
        if params["mode"] not in MODES:
            raise ValueError(f"mode: must be one of {MODES}, got {params['mode']!r}")
        if not 0 <= params["holdout"] < 1:
            raise ValueError("holdout: must be in [0, 1)")
        params["prefix_ms"] = [int(v) for v in params["prefix_ms"]]
        super().__init__(**params)
        self.net = seeded_net(self.n_inputs, int(params["n_hidden"]), int(params["seed"]))
        self.x_mean = np.zeros(self.n_inputs)
        self.x_std = np.ones(self.n_inputs)

    def features_at(self, force: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Feature vectors of the prefixes force[:n] for n in lengths → (len(lengths), n_inputs)."""
        raise NotImplementedError

    def _training_lengths(self, n: int) -> np.ndarray:
        if self.params["mode"] == "whole":
            return np.array([n])
        return np.array(sorted({v for v in self.params["prefix_ms"] if v < n} | {n}))

    def _vectors(self, segments: Sequence[Segment]) -> tuple[np.ndarray, np.ndarray]:
        X, y = [], []
        for s in segments:
            f = np.asarray(s.force, float)
            feats = self.features_at(f, self._training_lengths(len(f)))
            X.append(feats)
            y.append(np.full(len(feats), float(s.label)))
        return np.concatenate(X), np.concatenate(y)

    def fit(self, segments: Sequence[Segment]) -> "_FeatureNet":
        split_by_label(segments)  # both classes present
        p = self.params
        segs = list(segments)
        labels = [s.label for s in segs]
        held: list[Segment] = []
        fit_segs = segs
        if p["holdout"] > 0 and len(segs) >= 10:
            stratify = labels if min(labels.count(1), labels.count(-1)) >= 2 else None
            fit_segs, held = train_test_split(segs, test_size=p["holdout"], stratify=stratify,
                                              random_state=p["seed"])
        X, y = self._vectors(fit_segs)
        hx, hy = self._vectors(held) if held else (np.zeros((0, self.n_inputs)), np.zeros(0))
        all_X = np.concatenate([X, hx])              # the training set (fit part + held back) only
        self.x_mean = all_X.mean(axis=0)
        std = all_X.std(axis=0)
        self.x_std = np.where(std > 0, std, 1.0)
        Xt, yt = self._tensor(X), torch.from_numpy(y)
        Xv, yv = (self._tensor(hx), torch.from_numpy(hy)) if held else (None, None)
        self.net = seeded_net(self.n_inputs, int(p["n_hidden"]), int(p["seed"]))
        self._np_weights = None
        res = levenberg_marquardt(self.net, Xt, yt, Xv, yv, mu=p["mu"], epochs=p["epochs"],
                                  max_fail=p["max_fail"])
        self.training = res
        self._fitted_metadata(segments, n_vectors=int(len(X) + (len(Xv) if Xv is not None else 0)),
                              n_held_back=len(held), epochs=res.epochs, best_epoch=res.best_epoch,
                              stop_reason=res.stop_reason, final_train_mse=res.train_mse[-1],
                              final_val_mse=res.val_mse[-1] if res.val_mse else None)
        return self

    def _tensor(self, X: np.ndarray) -> torch.Tensor:
        return torch.from_numpy((np.asarray(X, float) - self.x_mean) / self.x_std)

    def predict_features(self, X: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.net(self._tensor(np.atleast_2d(X))).numpy().reshape(-1)

    def predict_one(self, x) -> float:
        """The net on one raw feature vector with numpy (the online path: no torch call overhead)."""
        w = getattr(self, "_np_weights", None)
        if w is None:
            w = self._np_weights = tuple(p.detach().numpy().copy() for p in
                                         (self.net.hidden.weight, self.net.hidden.bias,
                                          self.net.out.weight, self.net.out.bias))
        z = (np.asarray(x, float) - self.x_mean) / self.x_std
        return float(np.tanh(w[2] @ np.tanh(w[0] @ z + w[1]) + w[3])[0])

    def score_over_time(self, segment: Segment, times: np.ndarray) -> np.ndarray:
        self._check_fitted()
        f = np.asarray(segment.force, float)
        n = prefix_lengths(times, len(f))
        uniq, inv = np.unique(n, return_inverse=True)
        return self.predict_features(self.features_at(f, uniq))[inv]

    def _get_state(self) -> dict[str, np.ndarray]:
        return {"theta": flat_parameters(self.net).numpy(), "x_mean": self.x_mean, "x_std": self.x_std}

    def _set_state(self, arrays: dict[str, np.ndarray]) -> None:
        set_flat_parameters(self.net, torch.from_numpy(np.asarray(arrays["theta"], float)))
        self._np_weights = None
        self.x_mean, self.x_std = np.asarray(arrays["x_mean"], float), np.asarray(arrays["x_std"], float)


class StNN(_FeatureNet):
    """Statistical-feature net, 7 → 15 tanh → 1 tanh."""
    name = "stnn"
    n_inputs = 7
    n_hidden = 15

    def features_at(self, force, lengths):
        return prefix_features(force)[np.asarray(lengths, dtype=np.int64) - 1]


class SpNN(_FeatureNet):
    """Wavelet-energy net, 10 → 30 tanh → 1 tanh."""
    name = "spnn"
    n_inputs = 10
    n_hidden = 30

    def features_at(self, force, lengths):
        return wavelet_prefix_features(force, lengths)
