"""What the thesis convention returns for one classifier: `ClassifierEvaluation` and its t_min rows.

`TminRow` / `tmin_rows` are the rows of Tables 3.2–3.8 (t_min: the first grid time with Se > SE_TARGET at
a specificity level, with t_min < ATP, Tables 3.1/3.5); `ClassifierEvaluation` holds AUC, thresholds,
Se/Sp profiles and ROC curves over time (Eq. 2.84–2.85) and round-trips through a JSON-ready dict.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from device.json_safe import json_safe
from models.evaluation.roc import SP_LEVELS, confusion_at

SE_TARGET = 0.90


@dataclass
class TminRow:
    """One row of Tables 3.2–3.8 (see the field comments; t in s, penetration in m)."""

    sp_level: float
    reached: bool  # Se(t) > 90 % somewhere on the grid
    t: float  # t_min (s) if reached, else the first time of the asymptotic (maximum) Se
    se: float  # Se at t
    penetration: float  # mean penetration (m) of intentional segments at t
    before_atp: bool | None  # t < ATP (rising phase); None when ATP unknown
    marked: bool  # the thesis's *: not reached, or reached only after the peak

    def label(self) -> str:
        """Return the table cell text: t_min (s) with the thesis's * and the Se when not reached."""
        star = "*" if self.marked else ""
        extra = "" if self.reached else f" (Se = {100 * self.se:.1f} %)"
        return f"{self.t:.3f}{star}{extra}"


def tmin_rows(
    times: np.ndarray,
    sensitivity: np.ndarray,
    mean_pen_pos: np.ndarray,
    levels: Sequence[float] = SP_LEVELS,
    *,
    atp: float | None = None,
    target: float = SE_TARGET,
) -> list[TminRow]:
    """Return the t_min rows of Tables 3.2–3.8, one per Sp level.

    Parameters
    ----------
    times : numpy.ndarray
        Shape (n_t,), grid times (s).
    sensitivity : numpy.ndarray
        Shape (n_levels, n_t), Se(t) per level.
    mean_pen_pos : numpy.ndarray
        Shape (n_t,), mean penetration of intentional segments (m).
    levels : sequence of float, optional
        Specificity levels; default SP_LEVELS.
    atp : float or None, optional
        Average time to peak (s); None if unknown.
    target : float, optional
        Se to exceed; default SE_TARGET = 0.9.

    Returns
    -------
    list of TminRow
    """
    rows = []
    for i, level in enumerate(levels):
        se = sensitivity[i]
        hit = np.flatnonzero(se > target)
        reached = hit.size > 0
        j = int(hit[0]) if reached else int(np.argmax(se))
        before = None if atp is None else bool(times[j] < atp)
        rows.append(
            TminRow(
                float(level),
                reached,
                float(times[j]),
                float(se[j]),
                float(mean_pen_pos[j]),
                before,
                (not reached) or before is False,
            )
        )
    return rows


@dataclass
class ClassifierEvaluation:
    """Everything the reports need for one classifier on one validation set (see the field comments)."""

    name: str
    times: np.ndarray  # (n_t,) s
    auc: np.ndarray  # (n_t,)
    levels: tuple[float, ...]
    thresholds: np.ndarray  # (n_levels, n_t)
    sensitivity: np.ndarray  # (n_levels, n_t)
    specificity: np.ndarray  # (n_levels, n_t) achieved (≥ level)
    tmin: list[TminRow]
    roc: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]]  # t → (fpr, tpr, thresholds)
    n_pos: int
    n_neg: int
    mean_penetration_pos: np.ndarray  # (n_t,) m
    extra: dict = field(default_factory=dict)

    def confusion(self, scores: np.ndarray, labels: np.ndarray, t: float, threshold: float) -> np.ndarray:
        """Return the confusion matrix at the grid time nearest `t` (see `confusion_at`).

        Parameters
        ----------
        scores : numpy.ndarray
            Shape (n_segments, n_t), on `self.times`.
        labels : numpy.ndarray
            Shape (n_segments,), ±1.
        t : float
            Time (s).
        threshold : float
            Γ.

        Returns
        -------
        numpy.ndarray
            [[TN, FP], [FN, TP]].
        """
        j = int(np.argmin(np.abs(self.times - t)))
        return confusion_at(scores[:, j], labels, threshold)

    def to_dict(self) -> dict:
        """Return a JSON-ready dict (infinite ROC thresholds as None).  Hand-written, not device.json_fields:
        `roc` (a {t: (fpr, tpr, thresholds)} map) is written as a list of {t, fpr, tpr, thresholds} records,
        and only the ROC thresholds turn non-finite values into null."""
        return {
            "name": self.name,
            "times": self.times.tolist(),
            "auc": self.auc.tolist(),
            "levels": list(self.levels),
            "thresholds": self.thresholds.tolist(),
            "sensitivity": self.sensitivity.tolist(),
            "specificity": self.specificity.tolist(),
            "tmin": [asdict(r) for r in self.tmin],
            "roc": [
                {
                    "t": t,
                    "fpr": f.tolist(),
                    "tpr": p.tolist(),
                    "thresholds": json_safe(np.asarray(th, float)),
                }
                for t, (f, p, th) in self.roc.items()
            ],
            "n_pos": self.n_pos,
            "n_neg": self.n_neg,
            "mean_penetration_pos": self.mean_penetration_pos.tolist(),
            "extra": self.extra,
        }

    @classmethod
    def from_dict(cls, d: dict) -> ClassifierEvaluation:
        """Build a ClassifierEvaluation from `to_dict` output.

        Parameters
        ----------
        d : dict
            As written by `to_dict`.

        Returns
        -------
        ClassifierEvaluation
        """
        roc = {
            float(r["t"]): (
                np.array(r["fpr"]),
                np.array(r["tpr"]),
                np.array([np.inf if x is None else x for x in r["thresholds"]]),
            )
            for r in d["roc"]
        }
        return cls(
            d["name"],
            np.array(d["times"]),
            np.array(d["auc"]),
            tuple(d["levels"]),
            np.array(d["thresholds"]),
            np.array(d["sensitivity"]),
            np.array(d["specificity"]),
            [TminRow(**r) for r in d["tmin"]],
            roc,
            int(d["n_pos"]),
            int(d["n_neg"]),
            np.array(d["mean_penetration_pos"]),
            dict(d.get("extra", {})),
        )
