"""/api/sweeps: a sweep over a grid of task and population parameters as a background job (backend/sweeps.py).

POST /api/sweeps {tube_radius?: [m], stiffness?: [N/m], preset: [...], seeds: [...], subjects, protocol_id?,
classifiers, method, n_boot, boot_seed, name} → 202 {job, status, sweep_id, points}; a bad grid is a 422 naming
the field (body.tube_radius.1, body.preset.0, body.points for a grid over the cap, …) and stores nothing.
GET /api/sweeps → the stored sweeps, newest first; GET /api/sweeps/{id} → the sweep with its points (status
pending | running | done | failed, results) and the report rows; GET /api/sweeps/{id}/report.csv | report.html →
the report; GET /api/sweeps/jobs/{job} → the job (progress, message naming the point running).
"""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException
from fastapi.responses import HTMLResponse, Response
from sqlalchemy import delete, func, select
from sqlalchemy.orm import Session

from backend.analysis.sweep_report import render_html, sweep_csv, sweep_rows
from backend.api.deps import get_db, get_db_session, get_jobs, get_settings, require_operator
from backend.api.paging import Page
from backend.config import Settings
from backend.db import Database
from backend.db.models import Protocol, Sweep, SweepPoint
from backend.jobs import JobManager, JobQueueFull
from backend.schemas import JobOut, SweepIn, SweepOut, SweepStarted, SweepSummary, field_error, loc_of
from backend.sweeps import SweepError, SweepGrid, create_sweep, sw_points, sweep_job

router = APIRouter(prefix="/api/sweeps", tags=["sweeps"], dependencies=[Depends(require_operator)])


@router.post("", status_code=202, response_model=SweepStarted)
def start(
    body: SweepIn,
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
    jobs: JobManager = Depends(get_jobs),
    *,
    settings: Settings = Depends(get_settings),
) -> dict:
    if body.protocol_id is not None and s.get(Protocol, body.protocol_id) is None:
        raise field_error(["body", "protocol_id"], f"no protocol {body.protocol_id}")
    grid = SweepGrid(**body.model_dump(exclude={"name", "protocol_id"}), protocol=body.protocol_id)
    try:
        sweep_id = create_sweep(db.url, grid, body.name, command="POST /api/sweeps")
    except SweepError as exc:
        raise field_error(["body", *loc_of(exc.field)], exc.reason) from None
    try:
        job = jobs.submit(
            "sweep",
            sweep_job,
            database_url=db.url,
            sweep_id=sweep_id,
            data_dir=str(settings.data_dir),
            max_trial_s=settings.max_trial_s,
        )
    except JobQueueFull:  # 429 (backend/security/errors.py): the sweep never started, so it is not kept
        with db.session() as ds, ds.begin():
            ds.execute(delete(SweepPoint).where(SweepPoint.sweep_id == sweep_id))
            ds.execute(delete(Sweep).where(Sweep.id == sweep_id))
        raise
    with db.session() as ds, ds.begin():
        row = ds.get(Sweep, sweep_id)
        assert row is not None  # made above
        row.meta = {**(row.meta or {}), "job": job.id}
    return {"job": job.id, "status": job.status, "sweep_id": sweep_id, "points": len(grid.points())}


def _status(meta: dict, jobs: JobManager) -> tuple[str | None, str | None]:
    """(status, error): the stored ones, unless the sweep's job (of any station) ended without finishing it
    (cancelled, failed, interrupted: the job's own error) or is unknown to the lab's store ("interrupted")."""
    status, error = meta.get("status"), meta.get("error")
    if status in ("pending", "running") and meta.get("job"):
        job = jobs.info(meta["job"])
        if job is None:
            return "interrupted", error or "the sweep's job is unknown to the lab's store"
        if job["status"] in ("cancelled", "failed", "interrupted"):
            return job["status"], error or (job.get("error") or job["status"]).splitlines()[0]
    return status, error


@router.get("", response_model=list[SweepSummary])
def list_sweeps(
    page: Page = Depends(Page.of), s: Session = Depends(get_db_session), jobs: JobManager = Depends(get_jobs)
) -> list[dict]:
    """The sweeps, newest first (by id), a page at a time, with their points done and in all."""
    sweeps = page.scalars(s, select(Sweep).order_by(Sweep.id.desc()))
    counts = (
        select(SweepPoint.sweep_id, func.count(SweepPoint.id))
        .where(SweepPoint.sweep_id.in_([sw.id for sw in sweeps]))
        .group_by(SweepPoint.sweep_id)
    )
    done = dict(s.execute(counts.where(SweepPoint.status.in_(("done", "failed")))).all())
    total = dict(s.execute(counts).all())
    return [
        {
            "id": sw.id,
            "name": sw.name,
            **dict(zip(("status", "error"), _status(sw.meta or {}, jobs), strict=True)),
            "job": (sw.meta or {}).get("job"),
            "points": total.get(sw.id, 0),
            "done": done.get(sw.id, 0),
            "created_at": sw.created_at.isoformat() if sw.created_at else None,
        }
        for sw in sweeps
    ]


@router.get("/jobs/{job_id}", response_model=JobOut, response_model_exclude_unset=True)
def job_status(job_id: str, jobs: JobManager = Depends(get_jobs)) -> dict:
    job = jobs.info(job_id)
    if job is None or job["kind"] != "sweep":
        raise HTTPException(404, f"no sweep job {job_id}")
    return job


def _rows(db: Database, sweep_id: int) -> tuple[dict, list[dict]]:
    try:
        return sweep_rows(db.store, sweep_id)
    except KeyError:
        raise HTTPException(404, f"no sweep {sweep_id}") from None


@router.get("/{sweep_id}", response_model=SweepOut)
def get_sweep(
    sweep_id: int,
    db: Database = Depends(get_db),
    s: Session = Depends(get_db_session),
    jobs: JobManager = Depends(get_jobs),
) -> dict:
    head, rows = _rows(db, sweep_id)
    head["meta"]["status"], head["meta"]["error"] = _status(head["meta"], jobs)
    points = [
        {"position": p.position, "params": p.params, "cohort_id": p.cohort_id, "status": p.status, "results": p.results}
        for p in sw_points(s, sweep_id)
    ]
    return {**head, "points": points, "rows": rows}


@router.get(
    "/{sweep_id}/report.csv",
    response_class=Response,
    responses={200: {"content": {"text/csv": {"schema": {"type": "string"}}}, "description": "the report rows"}},
)
def report_csv(sweep_id: int, db: Database = Depends(get_db)):
    _, rows = _rows(db, sweep_id)
    return Response(sweep_csv(rows), media_type="text/csv")


@router.get("/{sweep_id}/report.html", response_class=HTMLResponse)
def report_html(sweep_id: int, db: Database = Depends(get_db)):
    head, rows = _rows(db, sweep_id)
    return HTMLResponse(render_html(head, rows, (f"/api/sweeps/{sweep_id}/report.csv", f"/api/sweeps/{sweep_id}")))
