"""Task design (thesis §2.2.1.1, Fig. 2.7–2.9): path-following and target-reaching geometry from settings.

Pure functions, SI units (m, N/m, N·s/m), every random draw from a seeded ``numpy.random.Generator`` so the
same spec is the same geometry forever.

The modules, in the order of the data:
    specs.py    the settings (PathTaskSpec, TargetTaskSpec), their bounds and the built tasks (PathTask, TargetTask)
    path.py     path-following (Fig. 2.8): seeded spline through scattered points, tube, obstacles on the path
    target.py   target-reaching (Eq. 2.6): targets on a circle, one helpful / not-helpful wall each
    by_kind.py  dispatch on the kind (build_task, spec_kind) and the JSON-ready dicts of specs and geometry
The names below are the package's public face (imported as ``from device.tasks import ...``).
"""

from device.task_validation import TaskValidationError
from device.tasks.by_kind import build_task, spec_from_dict, spec_kind, spec_to_dict, task_geometry_dict
from device.tasks.path import build_path_task, path_spline
from device.tasks.specs import PATH_SPACING, PathTask, PathTaskSpec, TargetTask, TargetTaskSpec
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
    "spec_from_dict",
    "spec_kind",
    "DEFAULT_WORKSPACE",
    "PATH_SPACING",
]
