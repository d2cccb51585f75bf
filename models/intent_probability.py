"""Calibrated probability of intent p(score) for the "modulate" policy (docs/method.md "Online recognition").

Fitted on a model's validation segments at the online decision instants (models.online `instant_scores`):
every instant at which a segment is scored is one (score, label) pair, the label of its segment (+1 → 1,
−1 → 0).  Two methods, both scikit-learn:

* "isotonic" — `IsotonicRegression(increasing=True, out_of_bounds="clip")`: p is non-decreasing in the
  score (the interface's "higher = more intentional"), piecewise linear between its thresholds;
* "platt" — logistic regression of the label on the standardised score (`LogisticRegression`, C = 1e4:
  almost unregularised), p = 1 / (1 + exp(−(a·(x − μ)/σ + b))); a slope a ≤ 0 (the classifier ranks the
  unintentional instants higher) is refused.

The fitted map is kept as plain numbers (thresholds, or μ, σ, a, b) and evaluated with numpy, so a call costs
microseconds in the servo loop and the map round-trips through `to_dict`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from models.base import Classifier
from models.online import instant_scores
from models.online_settings import CALIBRATION_METHODS, DECISION_PERIOD
from models.segments import Segment

METHODS = CALIBRATION_METHODS
PLATT_C = 1e4


class IntentCalibrator:
    """p(intentional | score), fitted by `fit` (or built from `to_dict` output by `from_dict`).

    Parameters
    ----------
    method : str, optional
        "isotonic" (default) or "platt".
    """

    def __init__(self, method: str = "isotonic"):
        if method not in METHODS:
            raise ValueError(f"calibration: must be one of {', '.join(METHODS)}, got {method!r}")
        self.method = method
        self.params: dict = {}

    def fit(self, scores: np.ndarray, labels: np.ndarray) -> IntentCalibrator:
        """Fit the map on (score, label) pairs.

        Parameters
        ----------
        scores : numpy.ndarray
            Shape (n,), finite scores.
        labels : numpy.ndarray
            Shape (n,), +1 intentional / −1 unintentional; both needed.

        Returns
        -------
        IntentCalibrator
            self.
        """
        x = np.asarray(scores, dtype=float).ravel()
        y = (np.asarray(labels).ravel() == 1).astype(float)
        if x.shape != y.shape or x.size == 0:
            raise ValueError(f"scores: need as many scores as labels (got {x.size} and {y.size})")
        if not np.all(np.isfinite(x)):
            raise ValueError("scores: must be finite")
        if y.min() == y.max():
            raise ValueError("labels: calibration needs both intentional (+1) and unintentional (−1) instants")
        from sklearn.isotonic import IsotonicRegression  # lazy: not at server start-up
        from sklearn.linear_model import LogisticRegression

        if self.method == "isotonic":
            iso = IsotonicRegression(increasing=True, out_of_bounds="clip", y_min=0.0, y_max=1.0).fit(x, y)
            self.params = {"x": iso.X_thresholds_.tolist(), "p": iso.y_thresholds_.tolist()}
        else:
            mu, sd = float(x.mean()), float(x.std()) or 1.0
            lr = LogisticRegression(C=PLATT_C).fit(((x - mu) / sd).reshape(-1, 1), y)
            a, b = float(lr.coef_[0, 0]), float(lr.intercept_[0])
            if not a > 0.0:
                raise ValueError(f"scores: Platt slope {a:.3g} ≤ 0 — the scores rank unintentional instants higher")
            self.params = {"mu": mu, "sd": sd, "a": a, "b": b}
        return self

    def __call__(self, score: float) -> float:
        """p for one score (NaN → 0: no evidence of intent).

        Parameters
        ----------
        score : float
            A classifier score.

        Returns
        -------
        float
            Probability in [0, 1].
        """
        if not self.params:
            raise RuntimeError("calibration: not fitted")
        if not math.isfinite(score):
            return 0.0
        q = self.params
        if self.method == "isotonic":
            return float(np.interp(score, q["x"], q["p"]))
        z = q["a"] * (score - q["mu"]) / q["sd"] + q["b"]
        return 1.0 / (1.0 + math.exp(-z)) if z > -700.0 else 0.0

    def to_dict(self) -> dict:
        """JSON-ready {method, params}.  Hand-written, not device.json_fields: not a dataclass, `params` is the
        state `fit` sets (isotonic knots or Platt coefficients)."""
        return {"method": self.method, "params": dict(self.params)}

    @classmethod
    def from_dict(cls, d: dict) -> IntentCalibrator:
        """Rebuild from `to_dict` output."""
        out = cls(d["method"])
        out.params = dict(d["params"])
        return out


def fit_calibrator(
    model: Classifier, segments: Sequence[Segment], method: str = "isotonic", period: int = DECISION_PERIOD
) -> IntentCalibrator:
    """Fit p(score) on labelled segments at the online decision instants.

    Parameters
    ----------
    model : Classifier
        A fitted classifier.
    segments : sequence of Segment
        Labelled validation segments (both classes).
    method : str, optional
        "isotonic" (default) or "platt".
    period : int, optional
        Samples between decision instants (default 35).

    Returns
    -------
    IntentCalibrator
    """
    _, scores, scored = instant_scores(model, segments, period)
    labels = np.repeat(np.array([s.label for s in segments])[:, None], scores.shape[1], axis=1)
    return IntentCalibrator(method).fit(scores[scored], labels[scored])
