"""/api/workspace: the one workspace row (thesis Fig. 2.6), SI units; WorkspaceError → 422 ["body", field].

A PUT that would leave saved tasks outside the new workspace (they would no longer build) is refused with 409,
listing them in `tasks_outside`, and stores nothing — unless it is confirmed (`?confirm=true`): then it is
stored and the answer still lists them."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Query
from fastapi.responses import JSONResponse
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


@router.put(
    "",
    response_model=WorkspaceSaved,
    responses={409: {"description": "saved tasks would no longer fit (nothing stored); `tasks_outside` lists them"}},
)
def put_workspace(
    body: WorkspaceIO,
    confirm: bool = Query(False, description="store it even if saved tasks no longer fit"),
    s: Session = Depends(get_db_session),
):
    ws = parse_workspace(body.model_dump())
    outside = tasks_outside(s, ws)
    if outside and not confirm:
        names = ", ".join(f"#{t['id']} {t['name']}" for t in outside[:5]) + (" …" if len(outside) > 5 else "")
        return JSONResponse(
            status_code=409,
            content={
                "detail": f"{len(outside)} saved task(s) would no longer fit this workspace ({names}); nothing was "
                "stored — confirm to save it anyway",
                "tasks_outside": outside,
            },
        )
    row = workspace_row(s)
    for k, v in ws.to_dict().items():
        setattr(row, k, v)
    s.commit()
    return {**ws.to_dict(), "tasks_outside": outside}
