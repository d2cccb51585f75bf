"""Either kind of task: the settings' JSON form as one discriminated union, dispatch on the kind, and the
JSON-ready dicts of specs and geometry.

`TaskDesign` (PathDesign | TargetDesign on "kind") is the JSON form {kind, spec} every store row, snapshot,
servo job and trial file carries; `parse_spec` reads one through pydantic (TaskValidationError naming the
field), `spec_to_dict` writes a spec back, `spec_with` changes fields through the same rules.  `spec_kind` /
`build_task` dispatch to device/tasks/path.py or device/tasks/target.py; `task_geometry_dict` is the
drawable geometry the API and the pages get.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, Literal

from pydantic import ConfigDict, Field, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass as settings

from device.contract import TASK_KINDS, TaskKind
from device.task_validation import TaskValidationError, from_validation
from device.tasks.path import build_path_task
from device.tasks.specs import PathTask, PathTaskSpec, TargetTask, TargetTaskSpec, TaskSpec
from device.tasks.target import build_target_task
from device.workspace import DEFAULT_WORKSPACE, Workspace


def spec_kind(spec: TaskSpec) -> TaskKind:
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


def build_task(spec: TaskSpec, workspace: Workspace = DEFAULT_WORKSPACE) -> PathTask | TargetTask:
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


@settings(frozen=True, config=ConfigDict(extra="forbid"))
class PathDesign:
    """A path-following task's kind and settings: the JSON form {"kind": "path", "spec": {…}}."""

    kind: Literal[TaskKind.PATH]
    spec: PathTaskSpec


@settings(frozen=True, config=ConfigDict(extra="forbid"))
class TargetDesign:
    """A target-reaching task's kind and settings: the JSON form {"kind": "target", "spec": {…}}."""

    kind: Literal[TaskKind.TARGET]
    spec: TargetTaskSpec


# The one union of the task settings, discriminated on `kind`: what the store's task rows (kind, spec), the
# trials' task snapshots, the servo job and imported trial files carry, read through the same rules.
TaskDesign = Annotated[PathDesign | TargetDesign, Field(discriminator="kind")]
DESIGN: TypeAdapter[PathDesign | TargetDesign] = TypeAdapter(TaskDesign)
_SPEC: TypeAdapter[TaskSpec] = TypeAdapter(TaskSpec)


def parse_spec(kind: object, spec: object) -> TaskSpec:
    """The spec of a task's JSON form (kind, spec dict), validated by `TaskDesign`.

    Parameters
    ----------
    kind : str
        "path" or "target".
    spec : dict
        Every field of that kind's spec, SI units (points as lists of numbers in m); no other field.

    Returns
    -------
    PathTaskSpec or TargetTaskSpec
        The spec (not yet checked against a workspace; see `build_task`).

    Raises
    ------
    TaskValidationError
        For an unknown kind, a missing or unknown field, or a value its rule refuses (the first error).
    """
    if kind not in TASK_KINDS:
        raise TaskValidationError("kind", 'must be "path" or "target"')
    try:
        return DESIGN.validate_python({"kind": kind, "spec": spec}).spec
    except ValidationError as exc:
        raise from_validation(exc, str(kind), skip=2) from None  # the union's tag and "spec"


def spec_to_dict(spec: TaskSpec) -> dict:
    """Return a spec as a JSON-ready dict (every field, SI units, points as lists)."""
    return _SPEC.dump_python(spec, mode="json")


def spec_with(spec: TaskSpec, **changes) -> TaskSpec:
    """A copy of `spec` with `changes`, through the same rules (TaskValidationError naming the field)."""
    try:
        return replace(spec, **changes)
    except ValidationError as exc:
        raise from_validation(exc, str(spec.kind)) from None


def task_geometry_dict(task: PathTask | TargetTask) -> dict:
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
