"""Either kind of task: dispatch on the spec's kind, and the JSON-ready dicts of specs and geometry.

`spec_kind` / `build_task` dispatch to device/tasks/path.py or device/tasks/target.py; `spec_to_dict` /
`spec_from_dict` round-trip a spec (every field required, unknown fields refused, TaskValidationError
naming the field); `task_geometry_dict` is the drawable geometry the API and the pages get.
"""

from __future__ import annotations

import math
from dataclasses import asdict, fields

from device.contract import TaskKind
from device.task_validation import TaskValidationError
from device.tasks.path import build_path_task
from device.tasks.specs import PathTask, PathTaskSpec, TargetTask, TargetTaskSpec
from device.tasks.target import build_target_task
from device.workspace import DEFAULT_WORKSPACE, Workspace


def spec_kind(spec) -> TaskKind:
    """Return the task kind of a spec (its class's `kind`).

    Parameters
    ----------
    spec : PathTaskSpec or TargetTaskSpec
        The spec.

    Returns
    -------
    TaskKind
        PATH or TARGET.

    Raises
    ------
    TypeError
        For anything that is not a spec.
    """
    if isinstance(spec, (PathTaskSpec, TargetTaskSpec)):
        return spec.kind
    raise TypeError(f"not a task spec: {type(spec).__name__}")


def build_task(spec, workspace: Workspace = DEFAULT_WORKSPACE):
    """Build the task of either kind (`build_path_task` or `build_target_task`).

    Parameters
    ----------
    spec : PathTaskSpec or TargetTaskSpec
        The settings.
    workspace : Workspace, optional
        Default DEFAULT_WORKSPACE.

    Returns
    -------
    PathTask or TargetTask
        The built task.

    Raises
    ------
    TaskValidationError
        For invalid settings.
    TypeError
        For anything that is not a spec.
    """
    if isinstance(spec, PathTaskSpec):
        return build_path_task(spec, workspace)
    if isinstance(spec, TargetTaskSpec):
        return build_target_task(spec, workspace)
    raise TypeError(f"not a task spec: {type(spec).__name__}")


_SPECS = {TaskKind.PATH: PathTaskSpec, TaskKind.TARGET: TargetTaskSpec}
_POINTS = {"start": 3, "end": 3, "centre": 2}
_INTS = {"n_middle", "n_obstacles", "n_targets", "seed"}


def spec_to_dict(spec) -> dict:
    """Return a spec as a JSON-ready dict.

    Parameters
    ----------
    spec : PathTaskSpec or TargetTaskSpec
        The spec.

    Returns
    -------
    dict
        Every field, SI units, points as lists.
    """
    d = asdict(spec)
    for k in _POINTS:
        if k in d:
            d[k] = [float(v) for v in d[k]]
    return d


def spec_from_dict(kind: str, d: dict):
    """Build a spec from a JSON dict; every field required, unknown fields refused.

    Parameters
    ----------
    kind : str
        "path" or "target".
    d : dict
        Field values, SI units (points as lists of numbers in m).

    Returns
    -------
    PathTaskSpec or TargetTaskSpec
        The spec (not yet validated against a workspace; see `build_task`).

    Raises
    ------
    TaskValidationError
        For an unknown kind, a missing or unknown field, or a value of the wrong type.
    """
    if kind not in _SPECS:
        raise TaskValidationError("kind", 'must be "path" or "target"')
    if not isinstance(d, dict):
        raise TaskValidationError("spec", "must be an object")
    cls = _SPECS[TaskKind(kind)]
    names = [f.name for f in fields(cls)]
    for key in d:
        if key not in names:
            raise TaskValidationError(str(key), f"unknown field for a {kind} task")
    values = {}
    for name in names:
        if name not in d:
            raise TaskValidationError(name, "is required")
        v = d[name]
        if name in _POINTS:
            if (
                not isinstance(v, (list, tuple))
                or len(v) != _POINTS[name]
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
            ):
                raise TaskValidationError(name, f"must be a list of {_POINTS[name]} numbers (m)")
            v = tuple(float(c) for c in v)
        elif name in _INTS:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v != int(v):
                raise TaskValidationError(name, "must be a whole number")
            v = int(v)
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TaskValidationError(name, "must be a number")
        values[name] = v
    return cls(**values)


def task_geometry_dict(task) -> dict:
    """Return the drawable geometry for the API and the pages (docs/contracts.md).

    Parameters
    ----------
    task : PathTask or TargetTask
        A built task.

    Returns
    -------
    dict
        "kind" plus the geometry as lists, SI units (m).

    Raises
    ------
    TypeError
        For anything that is not a task.
    """
    if isinstance(task, PathTask):
        s = task.spec
        return {
            "kind": TaskKind.PATH.value,
            "control_points": task.control_points.tolist(),
            "path": task.path.points.tolist(),
            "obstacles": task.obstacles.tolist(),
            "obstacle_radius": task.obstacle_radius,
            "tube_radius": task.tube_radius,
            "start": [float(v) for v in s.start],
            "end": [float(v) for v in s.end],
            "length": task.length,
        }
    if isinstance(task, TargetTask):
        walls = [
            {"a": seg[0].tolist(), "b": seg[1].tolist(), "normal": nrm.tolist(), "helpful": bool(h), "target": k}
            for k, (seg, nrm, h) in enumerate(zip(task.wall_segments, task.normals, task.helpful))
        ]
        return {
            "kind": TaskKind.TARGET.value,
            "centre": task.centre.tolist(),
            "targets": task.targets.tolist(),
            "walls": walls,
            "radius": float(task.spec.radius),
        }
    raise TypeError(f"not a task: {type(task).__name__}")
