"""What a report is made of: a study = per task kind, a dataset, its evaluations (three classifiers and the
baseline), APP/ATP, an example trial, example score traces, the labeller's agreement; plus reproducibility.

All quantities SI (m, s, N); the report converts to mm for display.  JSON round-trip (`to_dict`/`from_dict`,
device.json_fields: the JSON mirrors the fields) so a study can be stored beside its report and rebuilt.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from device.json_fields import JsonFields
from models.evaluation import ClassifierEvaluation

TASK_TITLES = {"path": "Path-following (guidance constraints)", "target": "Target-reaching (regional constraints)"}


@dataclass
class ExampleTrial(JsonFields):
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


@dataclass
class ScoreTrace(JsonFields):
    classifier: str
    label: int  # +1 / −1 of the segment
    segment: str  # identifier, e.g. "trial 3 @ 12.345 s"
    times: np.ndarray
    scores: np.ndarray


@dataclass
class TaskStudy(JsonFields):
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


@dataclass
class Study(JsonFields):
    title: str
    tasks: list[TaskStudy]
    reproducibility: dict  # seeds, settings, library versions, training mode, dataset ids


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
