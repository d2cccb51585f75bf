"""Task design against the stored workspace (thesis Fig. 2.6): the one workspace row, the current
Workspace, and the saved tasks a workspace no longer fits.  Used by the workspace and task routers."""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.bootstrap import ensure_defaults
from backend.db.models import Task, WorkspaceSettings
from device.tasks import TaskValidationError, build_task
from device.workspace import Workspace

FIELDS = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max", "tau_max")


def workspace_row(s: Session) -> WorkspaceSettings:
    """The workspace row (id 1), created with the defaults if missing."""
    row = s.get(WorkspaceSettings, 1)
    if row is None:
        ensure_defaults(s)
        s.commit()
        row = s.get(WorkspaceSettings, 1)
    if row is None:  # ensure_defaults writes it: only a store refusing the write gets here
        raise RuntimeError("the workspace row (id 1) could not be created")
    return row


def current_workspace(s: Session) -> Workspace:
    row = workspace_row(s)
    return Workspace.from_dict({k: getattr(row, k) for k in FIELDS})


def tasks_outside(s: Session, ws: Workspace) -> list[dict]:
    """Saved tasks that fail validation against workspace `ws`, with the field and reason."""
    bad = []
    for t in s.scalars(select(Task).order_by(Task.id)):
        try:
            build_task(t.task_spec, ws)
        except TaskValidationError as exc:
            bad.append({"id": t.id, "name": t.name, "field": exc.field, "reason": exc.reason})
    return bad
