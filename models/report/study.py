"""What a report is made of: a study = per task kind, a dataset, its evaluations (three classifiers and the
baseline), APP/ATP, an example trial, example score traces, the labeller's agreement; plus reproducibility.

All quantities SI (m, s, N); the report converts to mm for display.  JSON round-trip (`to_dict`/`from_dict`)
so a study can be stored beside its report and rebuilt.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from models.evaluation import ClassifierEvaluation

TASK_TITLES = {"path": "Path-following (guidance constraints)", "target": "Target-reaching (regional constraints)"}


@dataclass
class ExampleTrial:
    """One trial's tip trace and force with its segments marked (Fig. 3.1/3.12 style)."""

    trial_id: int
    t: np.ndarray  # s
    x: np.ndarray  # m
    y: np.ndarray  # m
    force: np.ndarray  # N, f̄ = sqrt(fx² + fy²)
    segments: list[tuple[float, float, int]]  # (t_start, t_end, label)
    geometry: dict = field(default_factory=dict)
    # device.tasks.task_geometry_dict: path {"path", "tube_radius", "obstacles", "obstacle_radius"};
    # target {"centre", "targets", "walls": [{"a": [x, y], "b": [x, y], "helpful": bool}, ...]}

    def to_dict(self) -> dict:
        return {
            "trial_id": self.trial_id,
            "t": self.t.tolist(),
            "x": self.x.tolist(),
            "y": self.y.tolist(),
            "force": self.force.tolist(),
            "segments": [list(s) for s in self.segments],
            "geometry": self.geometry,
        }

    @classmethod
    def from_dict(cls, d: dict) -> ExampleTrial:
        return cls(
            int(d["trial_id"]),
            np.array(d["t"]),
            np.array(d["x"]),
            np.array(d["y"]),
            np.array(d["force"]),
            [tuple(s) for s in d["segments"]],
            dict(d.get("geometry", {})),
        )


@dataclass
class ScoreTrace:
    classifier: str
    label: int  # +1 / −1 of the segment
    segment: str  # identifier, e.g. "trial 3 @ 12.345 s"
    times: np.ndarray
    scores: np.ndarray

    def to_dict(self) -> dict:
        return {
            "classifier": self.classifier,
            "label": self.label,
            "segment": self.segment,
            "times": self.times.tolist(),
            "scores": self.scores.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> ScoreTrace:
        return cls(d["classifier"], int(d["label"]), d["segment"], np.array(d["times"]), np.array(d["scores"]))


@dataclass
class TaskStudy:
    task_kind: str  # "path" | "target"
    dataset: dict  # id, split, seed, sizes {"train"|"validation": {"intentional", "unintentional"}}
    evaluations: list[ClassifierEvaluation]
    app: float  # m (validation intentional segments)
    atp: float  # s
    example_trial: ExampleTrial | None = None
    score_traces: list[ScoreTrace] = field(default_factory=list)
    labeller: dict | None = None  # models.labels.agreement: n, accuracy, kappa, confusion
    confusion: list[dict] = field(default_factory=list)  # {classifier, t, sp_level, threshold, matrix}
    analysis: dict = field(default_factory=dict)  # backend.analysis.reports.conventions_analysis

    @property
    def title(self) -> str:
        return TASK_TITLES.get(self.task_kind, self.task_kind)

    def to_dict(self) -> dict:
        return {
            "task_kind": self.task_kind,
            "dataset": self.dataset,
            "evaluations": [e.to_dict() for e in self.evaluations],
            "app": self.app,
            "atp": self.atp,
            "example_trial": self.example_trial.to_dict() if self.example_trial else None,
            "score_traces": [s.to_dict() for s in self.score_traces],
            "labeller": self.labeller,
            "confusion": self.confusion,
            "analysis": self.analysis,
        }

    @classmethod
    def from_dict(cls, d: dict) -> TaskStudy:
        return cls(
            d["task_kind"],
            d["dataset"],
            [ClassifierEvaluation.from_dict(e) for e in d["evaluations"]],
            float(d["app"]),
            float(d["atp"]),
            ExampleTrial.from_dict(d["example_trial"]) if d.get("example_trial") else None,
            [ScoreTrace.from_dict(s) for s in d.get("score_traces", [])],
            d.get("labeller"),
            list(d.get("confusion", [])),
            dict(d.get("analysis") or {}),
        )


@dataclass
class Study:
    title: str
    tasks: list[TaskStudy]
    reproducibility: dict  # seeds, settings, library versions, training mode, dataset ids

    def to_dict(self) -> dict:
        return {
            "title": self.title,
            "tasks": [t.to_dict() for t in self.tasks],
            "reproducibility": self.reproducibility,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Study:
        return cls(d["title"], [TaskStudy.from_dict(t) for t in d["tasks"]], dict(d["reproducibility"]))


def library_versions() -> dict[str, str]:
    """Versions of the libraries a result depends on (for the reproducibility section)."""
    import importlib.metadata as md
    import platform

    out = {"python": platform.python_version()}
    for name in (
        "numpy",
        "scipy",
        "torch",
        "hmmlearn",
        "scikit-learn",
        "PyWavelets",
        "numba",
        "pin",
        "matplotlib",
        "plotly",
    ):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out
