"""Task design (thesis §2.2.1.1, Fig. 2.7–2.9): path-following and target-reaching geometry from settings.

Pure functions, SI units (m, N/m, N·s/m), every random draw from a seeded ``numpy.random.Generator`` so the
same spec is the same geometry forever.

The modules, in the order of the data:
    specs.py    the settings (PathTaskSpec, TargetTaskSpec), their bounds and the built tasks (PathTask, TargetTask)
    path.py     path-following (Fig. 2.8): seeded spline through scattered points, tube, obstacles on the path
    target.py   target-reaching (Eq. 2.6): targets on a circle, one helpful / not-helpful wall each
    fields.py   the rules of each setting (pydantic field types: bounds, whole numbers, points)
    design.py   the JSON form {kind, spec} as one discriminated union (TaskDesign, parse_spec, spec_to_dict),
                dispatch on the kind (build_task, spec_kind) and the drawable geometry (task_geometry_dict)
The names below are the package's public face (imported as ``from device.tasks import ...``).
"""

from device.task_validation import TaskValidationError
from device.tasks.design import (
    DESIGN,
    PathDesign,
    TargetDesign,
    TaskDesign,
    build_task,
    parse_spec,
    spec_kind,
    spec_to_dict,
    spec_with,
    task_geometry_dict,
)
from device.tasks.path import build_path_task, path_spline
from device.tasks.specs import PATH_SPACING, PathTask, PathTaskSpec, TargetTask, TargetTaskSpec, TaskSpec
from device.tasks.target import build_target_task
from device.workspace import DEFAULT_WORKSPACE

__all__ = [
    "PathTaskSpec",
    "TargetTaskSpec",
    "PathTask",
    "TargetTask",
    "TaskValidationError",
    "build_path_task",
    "build_target_task",
    "build_task",
    "path_spline",
    "task_geometry_dict",
    "spec_to_dict",
    "parse_spec",
    "spec_with",
    "TaskSpec",
    "TaskDesign",
    "PathDesign",
    "TargetDesign",
    "DESIGN",
    "spec_kind",
    "DEFAULT_WORKSPACE",
    "PATH_SPACING",
]
