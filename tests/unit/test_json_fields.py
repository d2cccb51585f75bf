"""device.json_fields: the shared serialiser that replaced the hand-written to_dict/from_dict pairs which only
mirrored a dataclass's fields (issue 28 §2).  The JSON text is the one the old methods wrote
(reference/json_fields_old.json, saved with them), and every instance reads back equal, arrays exactly."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from device.json_fields import as_json, from_json
from device.virtual.params import SubjectParams
from device.workspace import Workspace, WorkspaceError
from models.evaluation import ClassifierEvaluation
from models.report import ExampleTrial, TaskStudy
from tests.unit.json_fields_objects import objects

OLD = json.loads((Path(__file__).parent / "reference" / "json_fields_old.json").read_text())
OBJECTS = objects()


def same(a, b) -> bool:
    """Deep equality: arrays by dtype kind, shape and value (NaN equal to NaN), containers by type."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype.kind == b.dtype.kind
            and a.shape == b.shape
            and bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"))
        )
    if type(a) is not type(b):
        return False
    if dataclasses.is_dataclass(a):
        return all(same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and np.isnan(a):
        return bool(np.isnan(b))
    return a == b


def test_the_reference_covers_every_object():
    assert set(OLD) == set(OBJECTS)


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_the_json_text_is_what_the_old_to_dict_wrote(name):
    assert json.dumps(as_json(OBJECTS[name])) == OLD[name]
    assert json.dumps(OBJECTS[name].to_dict()) == OLD[name]  # the classes' to_dict is the shared one


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_from_json_of_as_json_is_the_object(name):
    """Through the JSON text, as stored: nested dataclasses, arrays (with NaN), tuples and Optional come back."""
    x = OBJECTS[name]
    back = from_json(type(x), json.loads(json.dumps(as_json(x))))
    assert same(back, x)
    assert same(type(x).from_dict(json.loads(OLD[name])), x)  # what was stored before reads back too


def test_same_can_fail():
    """The comparison the round trip relies on tells apart what the serialiser could lose."""
    a = OBJECTS["ExampleTrial"]
    assert not same(dataclasses.replace(a, t=a.t.astype(np.float32).astype(int)), a)  # dtype kind
    assert not same(dataclasses.replace(a, segments=[list(s) for s in a.segments]), a)  # tuple vs list
    assert not same(dataclasses.replace(a, t=a.t + 1e-15), a)  # exact values
    assert not same(dataclasses.replace(a, t=a.t[:-1]), a)


def test_nested_and_optional_fields_are_rebuilt_as_their_types():
    study = OBJECTS["Study"]
    back = type(study).from_dict(json.loads(json.dumps(study.to_dict())))
    task = back.tasks[0]
    assert isinstance(task, TaskStudy) and isinstance(task.example_trial, ExampleTrial)
    assert isinstance(task.evaluations[0], ClassifierEvaluation)  # its own (kept) from_dict
    assert task.example_trial.segments == [(0.0, 0.01, 1)] and isinstance(task.example_trial.segments[0], tuple)
    assert np.isnan(task.score_traces[1].scores[4])  # NaN written as NaN, read back as NaN
    no_example = dataclasses.replace(task, example_trial=None)
    assert from_json(TaskStudy, as_json(no_example)).example_trial is None
    ws = Workspace.from_dict(Workspace(tau_max=(0.3, 0.2, 0.1)).to_dict())
    assert ws.tau_max == (0.3, 0.2, 0.1) and hash(ws) == hash(Workspace(tau_max=(0.3, 0.2, 0.1)))


def test_null_auc_reads_back_as_nan():
    active = OBJECTS["ActiveEvaluation"]
    d = active.to_dict()
    assert d["auc"][-1] is None and np.isnan(active.auc[-1])
    assert np.isnan(type(active).from_dict(d).auc[-1])


def test_unknown_and_bad_fields_are_named():
    with pytest.raises(TypeError, match=r"Workspace: unknown field\(s\) \['x_mni'\]"):
        Workspace.from_dict({"x_mni": 0.0})
    with pytest.raises(WorkspaceError, match="x_min") as e:  # not coerced: the class's own validation names it
        Workspace.from_dict({"x_min": "far"})
    assert e.value.field == "x_min"
    with pytest.raises(WorkspaceError, match="three torques|one maximum torque") as e:
        Workspace.from_dict({"tau_max": [0.3, 0.3]})
    assert e.value.field == "tau_max"
    subject = OBJECTS["SubjectParams"]
    newer = {**subject.to_dict(), "a_field_of_a_later_version": 1.0}  # SubjectParams reads other versions
    assert SubjectParams.from_dict(newer) == subject
    missing = {k: v for k, v in Workspace().to_dict().items() if k != "z_max"}
    assert Workspace.from_dict(missing) == Workspace()  # a missing field takes its default
