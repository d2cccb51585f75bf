"""Stored models for the live-recognition tests (API and browser; no tests here), written straight into a
server's store: a force baseline trained on two short virtual path trials with its validation half (so Γ
comes from it), and a target-kind one (for the wrong-task-kind refusal)."""

from __future__ import annotations

from backend.analysis.datasets_store import load_dataset, save_dataset, save_fitted_model
from backend.analysis.segments_store import segment_trial
from backend.db.sample_writer import write_trial
from device.default_protocol import DEFAULT_PROTOCOL
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects, population
from models.baseline import ForceBaseline
from models.datasets import make_dataset
from tests.unit.synthetic_segments import synthetic_segments


def adaptive_models(url: str) -> dict:
    """{"path": model id, "target": model id, "dataset": the path model's dataset id} in the store at `url`."""
    subject = draw_subjects(1, 5, population("novice"))[0]
    segs = []
    for j in (0, 1):
        samples, meta = simulate_trial(subject, DEFAULT_PROTOCOL[j], 5, j, max_trial_s=6.0)
        segs += segment_trial(url, write_trial(url, samples, task_snapshot={"kind": "path", "spec": meta["task_spec"]}))
    ds_id = save_dataset(url, make_dataset(segs, "path", seed=0))
    _, train, _ = load_dataset(url, ds_id)
    clf = ForceBaseline().fit(train)
    clf.set_dataset(ds_id)
    clf.metadata["dataset_kind"] = "path"
    target = ForceBaseline().fit(synthetic_segments(3, kind="target"))
    target.metadata["dataset_kind"] = "target"
    return {"path": save_fitted_model(url, clf, ds_id), "target": save_fitted_model(url, target), "dataset": ds_id}
