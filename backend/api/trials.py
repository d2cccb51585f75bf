"""/api/trials: recorded trials (metadata incl. the task snapshot and the real-time block m, q, ΔT_real)
and their samples as CSV (one row per sample, header "name [unit]") or .npz.

The list filters by task kind, task, subject, session, cohort, source and status and pages with limit/offset
(backend/api/paging.py: PAGE by default, at most MAX_PAGE); the total number of matches is in the X-Total-Count
header and the next page, while there is one, in a Link header (rel="next").  GET /api/trials/{id}/trace is a decimated view of
the traces the trial page plots (|f|, penetration, tip and hand) with the task geometry rebuilt from the
trial's own task snapshot (so a task edited later does not change an old trial's picture)."""

from __future__ import annotations

from typing import Literal

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Query, Response
from fastapi.responses import StreamingResponse
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.deps import get_db, get_db_session, require_operator
from backend.api.paging import Page
from backend.db import Database
from backend.db.adaptive_store import read_channels
from backend.db.guards import trial_delete_refusal
from backend.db.models import TRIAL_SOURCES, TRIAL_STATUSES, Subject, Trial, TrialStatus
from backend.db.samples import iter_csv, read_samples, trial_npz
from backend.schemas import TrialAdaptiveOut, TrialDetail, TrialOut, TrialTraceOut
from device.recorder import COL
from device.tasks import build_task, parse_spec, task_geometry_dict
from device.workspace import DEFAULT_WORKSPACE, Workspace

router = APIRouter(prefix="/api/trials", tags=["trials"], dependencies=[Depends(require_operator)])


def _row(s: Session, trial_id: int) -> tuple[Trial, str | None]:
    row = s.execute(
        select(Trial, Subject.code).outerjoin(Subject, Subject.id == Trial.subject_id).where(Trial.id == trial_id)
    ).first()
    if row is None:
        raise HTTPException(404, f"no trial {trial_id}")
    return row[0], row[1]


def _fields(t: Trial, code: str | None) -> dict:
    return dict(
        id=t.id,
        task_id=t.task_id,
        task_kind=t.task_kind,
        subject_id=t.subject_id,
        subject_code=code,
        session_id=t.session_id,
        cohort_id=t.cohort_id,
        source=t.source,
        status=t.status,
        started_at=t.started_at,
        ended_at=t.ended_at,
        m=t.m,
        q=t.q,
        dt_real=t.dt_real,
        n_samples=t.n_samples,
        params=t.params,
        quality=t.quality,
        flagged=bool(t.flagged),
    )


@router.get("", response_model=list[TrialOut])
def list_trials(
    task_kind: Literal["path", "target"] | None = None,
    task_id: int | None = Query(None, ge=1),
    subject_id: int | None = Query(None, ge=1),
    source: Literal[TRIAL_SOURCES] | None = None,  # type: ignore[valid-type]  # one of TrialSource
    *,
    status: Literal[TRIAL_STATUSES] | None = None,  # type: ignore[valid-type]  # one of TrialStatus
    session_id: int | None = Query(None, ge=1),
    cohort_id: int | None = Query(None, ge=1),
    flagged: bool | None = None,
    order: Literal["oldest", "newest"] = Query("oldest", description="by trial id: oldest (default) or newest first"),
    page: Page = Depends(Page.of),
    s: Session = Depends(get_db_session),
):
    q = select(Trial, Subject.code).outerjoin(Subject, Subject.id == Trial.subject_id)
    for col, val in (
        (Trial.task_kind, task_kind),
        (Trial.task_id, task_id),
        (Trial.subject_id, subject_id),
        (Trial.source, source),
        (Trial.status, status),
        (Trial.session_id, session_id),
        (Trial.cohort_id, cohort_id),
        (Trial.flagged, flagged),
    ):
        if val is not None:
            q = q.where(col == val)
    rows = page.rows(s, q.order_by(Trial.id.desc() if order == "newest" else Trial.id))
    return [TrialOut(**_fields(t, code)) for t, code in rows]


@router.get("/{trial_id}", response_model=TrialDetail)
def get_trial(trial_id: int, s: Session = Depends(get_db_session)):
    t, code = _row(s, trial_id)
    return TrialDetail(**_fields(t, code), task_snapshot=t.task_snapshot, channels=[list(c) for c in t.channels])


def _geometry(snapshot: dict) -> tuple[dict | None, dict]:
    """The task geometry of a trial's snapshot and the workspace it was recorded in (SI)."""
    try:
        ws = Workspace.from_dict(snapshot["workspace"]) if snapshot.get("workspace") else DEFAULT_WORKSPACE
    except (ValueError, TypeError, KeyError):
        ws = DEFAULT_WORKSPACE
    try:
        geometry = task_geometry_dict(build_task(parse_spec(snapshot["kind"], snapshot["spec"]), ws))
    except (ValueError, TypeError, KeyError):
        geometry = None  # an imported trial may carry a snapshot this version cannot rebuild
    return geometry, ws.to_dict()


@router.get("/{trial_id}/trace", response_model=TrialTraceOut)
def trace(
    trial_id: int,
    points: int = Query(2000, ge=10, le=20000),
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
):
    """Every k-th sample (k = ceil(N / points)) of t [s], |f| [N], penetration, x, y, hx, hy [m]."""
    t, _ = _row(s, trial_id)
    a = read_samples(db, trial_id)
    step = max(1, -(-len(a) // points))
    a = a[::step]
    f = np.linalg.norm(a[:, [COL["fx"], COL["fy"], COL["fz"]]], axis=1) if len(a) else np.empty(0)
    geometry, ws = _geometry(t.task_snapshot or {})
    col = {k: a[:, COL[k]].tolist() for k in ("x", "y", "hx", "hy", "penetration")}
    return TrialTraceOut(
        trial_id=trial_id,
        step=step,
        n_samples=int(t.n_samples),
        t=a[:, COL["t_sim"]].tolist(),
        f=f.tolist(),
        geometry=geometry,
        workspace=ws,
        **col,
    )


@router.get("/{trial_id}/samples.csv", response_class=StreamingResponse)
def samples_csv(trial_id: int, s: Session = Depends(get_db_session), db: Database = Depends(get_db)):
    _row(s, trial_id)
    return StreamingResponse(
        iter_csv(db, trial_id),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="trial-{trial_id}.csv"'},
    )


@router.get("/{trial_id}/samples.npz", response_class=Response)
def samples_npz(trial_id: int, s: Session = Depends(get_db_session), db: Database = Depends(get_db)):
    _row(s, trial_id)
    return Response(
        trial_npz(db, trial_id),
        media_type="application/octet-stream",
        headers={"Content-Disposition": f'attachment; filename="trial-{trial_id}.npz"'},
    )


@router.get("/{trial_id}/adaptive", response_model=TrialAdaptiveOut)
def adaptive_channels(trial_id: int, s: Session = Depends(get_db_session), db: Database = Depends(get_db)):
    """The recogniser's channels of a live adaptive trial (NaN scores as null); 404 for a fixed trial."""
    t, _ = _row(s, trial_id)
    stored = read_channels(db, trial_id)
    if stored is None:
        raise HTTPException(404, f"trial {trial_id} ran without live recognition (no adaptive channels)")
    channels, _meta = stored
    out = {k: [None if x != x else x for x in v.tolist()] for k, v in channels.items()}
    n = len(next(iter(channels.values()))) if channels else 0
    return {"trial_id": trial_id, "n": n, "settings": (t.params or {}).get("adaptive") or {}, "channels": out}


@router.delete("/{trial_id}", status_code=204, response_class=Response)
def delete_trial(trial_id: int, s: Session = Depends(get_db_session)):
    t, _ = _row(s, trial_id)
    if t.status == TrialStatus.RUNNING:
        raise HTTPException(409, f"trial {trial_id} is still running")
    refusal = trial_delete_refusal(s, trial_id)
    if refusal:
        raise HTTPException(409, refusal)
    s.delete(t)
    s.commit()
    return Response(status_code=204)
