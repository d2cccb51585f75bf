"""/api/workspace: the one workspace row (thesis Fig. 2.6), SI units; WorkspaceError → 422 ["body", field]."""
from __future__ import annotations

from fastapi import APIRouter, Depends
from sqlalchemy.orm import Session

from backend.auth import require_operator
from backend.db import get_db_session
from backend.db.bootstrap import ensure_defaults
from backend.db.models import WorkspaceSettings
from backend.schemas import WorkspaceIO, WorkspaceSaved, field_error, loc_of
from device.workspace import Workspace, WorkspaceError

router = APIRouter(prefix="/api/workspace", tags=["workspace"], dependencies=[Depends(require_operator)])
FIELDS = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max", "tau_max")


def workspace_row(s: Session) -> WorkspaceSettings:
    row = s.get(WorkspaceSettings, 1)
    if row is None:
        ensure_defaults(s)
        s.commit()
        row = s.get(WorkspaceSettings, 1)
    return row


def current_workspace(s: Session) -> Workspace:
    row = workspace_row(s)
    return Workspace.from_dict({k: getattr(row, k) for k in FIELDS})


def parse_workspace(d: dict, loc_prefix: tuple = ("body",)) -> Workspace:
    try:
        return Workspace.from_dict(d)
    except WorkspaceError as exc:
        raise field_error([*loc_prefix, *loc_of(exc.field)], exc.reason, "value_error.workspace") from None


@router.get("", response_model=WorkspaceIO)
def get_workspace(s: Session = Depends(get_db_session)) -> dict:
    return current_workspace(s).to_dict()


@router.put("", response_model=WorkspaceSaved)
def put_workspace(body: WorkspaceIO, s: Session = Depends(get_db_session)) -> dict:
    ws = parse_workspace(body.model_dump())
    row = workspace_row(s)
    for k, v in ws.to_dict().items():
        setattr(row, k, v)
    s.commit()
    from backend.api.tasks import tasks_outside

    return {**ws.to_dict(), "tasks_outside": tasks_outside(s, ws)}
