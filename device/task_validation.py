"""Task-setting errors: TaskValidationError(field, reason), from a pydantic rule (device/tasks/fields.py,
`from_validation`) or from a builder's check against the workspace (`check_inside`).

Reasons quote lengths in millimetres, as the settings pages show them.
"""

from __future__ import annotations

from pydantic import ValidationError

from device.workspace import Workspace


class TaskValidationError(ValueError):
    """A task setting is invalid: `field` names the spec field, `reason` says why (mm in the text)."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


# pydantic's own error types (structure, not a rule of ours) in words; "{kind}" is the task kind
WORDS = {
    "missing": "is required",
    "unexpected_keyword_argument": "unknown field for a {kind} task",
    "extra_forbidden": "unknown field for a {kind} task",
    "dataclass_type": "must be an object",
    "dataclass_args_type": "must be an object",
    "model_type": "must be an object",
}


def from_validation(exc: ValidationError, kind: str = "", skip: int = 0) -> TaskValidationError:
    """The first error of a spec's validation as TaskValidationError; `skip` leading parts of its location
    (e.g. the discriminated union's tag and "spec") are left out of the field; an error of the spec as a
    whole names the field "spec"."""
    err = exc.errors(include_url=False)[0]
    loc = err["loc"][skip:]
    field = str(loc[0]) if loc else "spec"
    reason = WORDS.get(err["type"], err["msg"]).format(kind=kind)
    return TaskValidationError(field, reason)


def mm(v: float) -> str:
    return f"{v * 1e3:.1f} mm"


def outside_bound(ws: Workspace, x: float, y: float, margin: float = 0.0) -> str | None:
    """Which workspace bound (x, y) ± margin crosses, in words; None when inside."""
    for axis, v in (("x", x), ("y", y)):
        lo, hi = getattr(ws, f"{axis}_min"), getattr(ws, f"{axis}_max")
        if v - margin < lo - 1e-12:
            return f"{axis} = {mm(v - margin)} is below {axis}_min = {mm(lo)}"
        if v + margin > hi + 1e-12:
            return f"{axis} = {mm(v + margin)} is above {axis}_max = {mm(hi)}"
    return None


def check_inside(ws: Workspace, field: str, what: str, point, *, margin: float = 0.0) -> None:
    """TaskValidationError on `field` unless `point` (x, y) in m, with `margin` of clearance, lies in the workspace."""
    x, y = float(point[0]), float(point[1])
    why = outside_bound(ws, x, y, margin)
    if why:
        extra = f" (with its {mm(margin)} clearance)" if margin else ""
        raise TaskValidationError(field, f"{what} at ({mm(x)}, {mm(y)}){extra} is outside the workspace: {why}")
