"""Small real instances of every class whose to_dict/from_dict became device.json_fields (issue 28 §2), built
the same way by tests/unit/test_json_fields.py and by reference/make_json_fields.py (which saved what the
hand-written to_dict of commit 8974a31 wrote for them, reference/json_fields_old.json)."""

from __future__ import annotations

import numpy as np

from device.virtual.params import NOVICE, draw_subjects
from device.workspace import DEFAULT_WORKSPACE, Workspace
from models import evaluation as ev
from models.datasets import make_dataset
from models.evaluation.active import evaluate_active
from models.labels import LabelSettings
from models.report import ExampleTrial, ScoreTrace, Study, TaskStudy
from tests.unit.synthetic_segments import synthetic_segments


def _task(kind: str, seed: int) -> TaskStudy:
    rng = np.random.default_rng(seed)
    times = np.array([0.05, 0.1, 0.2, 0.4, 0.8])
    labels = np.r_[np.ones(6, int), -np.ones(8, int)]
    pen = np.vstack([np.tile(1e-3 * times, (6, 1)), np.zeros((8, len(times)))])
    scores = rng.normal(size=(14, len(times))) + 2 * times * (labels[:, None] == 1)
    e = ev.evaluate_scores("HMM", scores, labels, times, penetration=pen, atp=0.3)
    past_end = scores[3].copy()
    past_end[4] = np.nan  # a trace's score past its segment's end
    t = np.arange(0, 0.02, 1e-3)
    example = ExampleTrial(7, t, 0.1 * t, 0.002 * np.sin(t), np.clip(np.sin(300 * t), 0, None), [(0.0, 0.01, 1)])
    traces = [ScoreTrace("HMM", 1, "seg 0", times, scores[0]), ScoreTrace("HMM", 1, "seg 3", times, past_end)]
    dataset = {"id": seed, "split": "random", "seed": seed, "sizes": {"validation": {"intentional": 6}}}
    agreement = {"n": 14, "accuracy": 0.9, "kappa": 0.8, "confusion": [[7, 1], [0, 6]]}
    conf = ev.confusion_entries(e, scores, labels)
    return TaskStudy(kind, dataset, [e], 1.0e-3, 0.3, example, traces, agreement, conf, {"note": [1, 2]})


def objects() -> dict[str, object]:
    """name → instance; deterministic (seeded numpy streams, no timing)."""
    segs = synthetic_segments(6, seed=3)
    rng = np.random.default_rng(5)
    times = np.array([0.05, 0.1, 0.3, 0.6, 1.2])
    labels = np.array([s.label for s in segs])
    scores = rng.normal(size=(len(segs), len(times))) + (labels[:, None] == 1)
    lengths = np.array([s.end - s.start for s in segs])
    active = evaluate_active("HMM", scores, labels, times, lengths=lengths, min_active=3)
    task = _task("path", 1)
    subjects = draw_subjects(2, 11, NOVICE)
    return {
        "ActiveEvaluation": active,
        "Dataset": make_dataset(segs, "path", seed=0),
        "Dataset(subject)": make_dataset(segs, "path", "subject", seed=1),
        "LabelSettings": LabelSettings(margin=3e-3),
        "SubjectParams": subjects[0],
        "SubjectParams(1)": subjects[1],
        "Population": NOVICE,
        "Workspace": DEFAULT_WORKSPACE,
        "Workspace(custom)": Workspace(x_min=-0.05, tau_max=(0.3, 0.2, 0.1)),
        "ExampleTrial": task.example_trial,
        "ScoreTrace": task.score_traces[1],
        "TaskStudy": task,
        "Study": Study("t", [task, _task("target", 2)], {"seed": 1, "versions": {"numpy": "x"}}),
    }
