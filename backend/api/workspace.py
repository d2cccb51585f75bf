"""/api/workspace: the one workspace row (thesis Fig. 2.6), SI units; WorkspaceError → 422 ["body", field]."""

from __future__ import annotations

from fastapi import APIRouter, Depends
from sqlalchemy.orm import Session

from backend.api.deps import get_db_session, require_operator
from backend.design import current_workspace, tasks_outside, workspace_row
from backend.schemas import WorkspaceIO, WorkspaceSaved, field_error, loc_of
from device.workspace import Workspace, WorkspaceError

router = APIRouter(prefix="/api/workspace", tags=["workspace"], dependencies=[Depends(require_operator)])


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
    return {**ws.to_dict(), "tasks_outside": tasks_outside(s, ws)}
