"""/api/tasks: CRUD of path-following and target-reaching tasks, and geometry preview without saving.

A body's spec is the task kind's spec type (device/tasks: the pydantic rules of every field, so a bad
field is FastAPI's 422 at ["body", "spec", field]); building it against the workspace (build_task →
task_geometry_dict) adds the checks of where things lie, TaskValidationError(field, reason) → the same 422
shape.  A spec without "seed" gets a random seed (the body schema draws it), stored with the task so the
geometry never changes.  Deleting a task that trials or a protocol use
→ 409 (trials keep a snapshot of their task, but the row is the link back to the design).
"""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Response
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.api.deps import get_db_session, require_operator
from backend.api.paging import Page
from backend.db.models import Protocol, ProtocolTask, Task, Trial
from backend.design import current_workspace
from backend.schemas import GeometryOut, TaskIn, TaskOut, TaskPreviewIn, field_error, loc_of
from device.contract import TaskKind
from device.tasks import TaskSpec, TaskValidationError, build_task, spec_to_dict, task_geometry_dict
from device.workspace import Workspace

router = APIRouter(prefix="/api/tasks", tags=["tasks"], dependencies=[Depends(require_operator)])


def build_from_body(spec: TaskSpec, ws: Workspace) -> tuple[dict, dict]:
    """(the spec's stored dict, geometry dict) or a 422 naming the spec field the workspace refuses."""
    try:
        task = build_task(spec, ws)
    except TaskValidationError as exc:
        raise field_error(["body", "spec", *loc_of(exc.field)], exc.reason, "value_error.task") from None
    return spec_to_dict(spec), task_geometry_dict(task)


def _get(s: Session, task_id: int) -> Task:
    t = s.get(Task, task_id)
    if t is None:
        raise HTTPException(404, f"no task {task_id}")
    return t


def _out(t: Task, geometry: dict | None = None) -> TaskOut:
    return TaskOut(
        id=t.id,
        kind=TaskKind(t.kind),
        name=t.name,
        spec=t.spec,
        created_at=t.created_at,
        updated_at=t.updated_at,
        geometry=geometry,
    )


@router.get("", response_model=list[TaskOut])
def list_tasks(kind: TaskKind | None = None, page: Page = Depends(Page.of), s: Session = Depends(get_db_session)):
    q = select(Task).order_by(Task.id)
    if kind:
        q = q.where(Task.kind == kind)
    return [_out(t) for t in page.scalars(s, q)]


@router.post("/preview", response_model=GeometryOut)
def preview(body: TaskPreviewIn, s: Session = Depends(get_db_session)):
    spec, geometry = build_from_body(body.spec, current_workspace(s))
    return GeometryOut(kind=body.kind, spec=spec, geometry=geometry)


@router.post("", response_model=TaskOut, status_code=201)
def create_task(body: TaskIn, s: Session = Depends(get_db_session)):
    spec, geometry = build_from_body(body.spec, current_workspace(s))
    t = Task(kind=body.kind, name=body.name, spec=spec)
    s.add(t)
    s.commit()
    return _out(t, geometry)


@router.get("/{task_id}", response_model=TaskOut)
def get_task(task_id: int, s: Session = Depends(get_db_session)):
    t = _get(s, task_id)
    try:
        geometry = task_geometry_dict(build_task(t.task_spec, current_workspace(s)))
    except TaskValidationError:  # saved before the workspace shrank: still readable, not drawable
        geometry = None
    return _out(t, geometry)


@router.put("/{task_id}", response_model=TaskOut)
def update_task(task_id: int, body: TaskIn, s: Session = Depends(get_db_session)):
    t = _get(s, task_id)
    spec, geometry = build_from_body(body.spec, current_workspace(s))
    t.kind, t.name, t.spec = body.kind, body.name, spec
    s.commit()
    return _out(t, geometry)


@router.delete("/{task_id}", status_code=204, response_class=Response)
def delete_task(task_id: int, s: Session = Depends(get_db_session)):
    t = _get(s, task_id)
    n_trials = s.scalar(select(func.count(Trial.id)).where(Trial.task_id == task_id))
    if n_trials:
        raise HTTPException(409, f"task {task_id} is used by {n_trials} trial(s); it cannot be deleted")
    protos = s.scalars(select(Protocol.name).join(ProtocolTask).where(ProtocolTask.task_id == task_id).distinct()).all()
    if protos:
        raise HTTPException(409, f"task {task_id} is in protocol(s) {', '.join(protos)}; remove it there first")
    s.delete(t)
    s.commit()
    return Response(status_code=204)
