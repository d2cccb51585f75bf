"""Report endpoints: POST /api/reports starts a report job (backend/analysis/reports.py); reports are
served from the store (backend/analysis/report_files.py), so every station serves every report — a report
built before the files went into the store, from the folder it was written to: GET /api/reports/{id} (HTML,
its relative links rewritten to /api/reports/{id}/…), /api/reports/{id}.json, .zip, .pdf,
/api/reports/{id}/csv/<key>.csv and /api/reports/{id}/<file>; DELETE removes a report and its files (409
while a job of any station builds it).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from fastapi import APIRouter, Depends, HTTPException, Response
from fastapi.responses import FileResponse, HTMLResponse
from pydantic import Field
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.analysis import report_files, reports
from backend.analysis.chain_config import DEFAULTS
from backend.api.analysis import _get, _submit, _unprocessable
from backend.api.deps import get_db, get_db_session, get_jobs, get_settings, require_operator
from backend.api.openapi_errors import errors
from backend.api.paging import Page
from backend.config import Settings
from backend.db import Database
from backend.db.models import Dataset, FittedModel, Report
from backend.jobs import JobManager
from backend.limits import MAX_PAGE
from backend.schemas import Body, IdList, ReportOut, ReportStarted
from models.evaluation.bootstrap import B_MAX, B_MIN
from models.report.html import rebase

router = APIRouter(tags=["analysis"], dependencies=[Depends(require_operator)])


class ReportIn(Body):
    dataset_ids: IdList(2, "dataset", min_items=1)  # type: ignore[valid-type]
    title: str = Field(DEFAULTS.title, min_length=1, max_length=200)
    replicate: bool = Field(
        False,
        description="also run the held-out protocol over the virtual cohorts behind the datasets' trials "
        "(by subject, Γ from other subjects, intervals over cohorts and subjects) and write headline.json",
    )
    boot: int = Field(
        DEFAULTS.n_boot, ge=B_MIN, le=B_MAX, description="cluster-bootstrap resamples (over subjects) per interval"
    )


@router.post(
    "/api/reports",
    status_code=202,
    response_model=ReportStarted,
    response_model_exclude_unset=True,
    responses=errors(404),
)
def start_report(
    body: ReportIn,
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
    jobs: JobManager = Depends(get_jobs),
    *,
    settings: Settings = Depends(get_settings),
) -> dict:
    for did in body.dataset_ids:
        _get(s, Dataset, did, "dataset")
        if not s.scalar(select(func.count()).select_from(FittedModel).where(FittedModel.dataset_id == did)):
            raise _unprocessable("dataset_ids", f"dataset {did} has no trained models; train it first")
    rid = reports.create_report_row(db.store, body.dataset_ids, body.title)
    out = _submit(
        jobs,
        "report",
        reports.build_report,
        store=db.store,
        data_dir=str(settings.data_dir),
        report_id=rid,
        dataset_ids=list(body.dataset_ids),
        title=body.title,
        n_boot=body.boot,
        replicate=body.replicate,
    )
    return {**out, "report_id": rid}


def _report_info(row: Report) -> dict:
    m = row.meta or {}
    return {
        "id": row.id,
        "title": row.title,
        "status": m.get("status"),
        "error": m.get("error"),
        "dataset_ids": m.get("dataset_ids", []),
        "headline": m.get("headline"),
        "created_at": row.created_at.isoformat() if row.created_at else None,
        "html": f"/api/reports/{row.id}",
        "zip": f"/api/reports/{row.id}.zip",
        "pdf": f"/api/reports/{row.id}.pdf",
    }


@router.get("/api/reports", response_model=list[ReportOut], response_model_exclude_unset=True)
def list_reports(page: Page = Depends(Page.of), s: Session = Depends(get_db_session)) -> list[dict]:
    return [_report_info(r) for r in page.scalars(s, select(Report).order_by(Report.id))]


@router.delete("/api/reports/{report_id:int}", status_code=204, response_class=Response)
def delete_report(
    report_id: int,
    s: Session = Depends(get_db_session),
    settings: Settings = Depends(get_settings),
    jobs: JobManager = Depends(get_jobs),
):
    """A report's row and its folder of files (409 while it is being built)."""
    row = _get(s, Report, report_id, "report")
    active, _ = jobs.listing("report", active=True, limit=MAX_PAGE)
    building = any(j["target"].get("report_id") == report_id for j in active)
    if (row.meta or {}).get("status") == "building" and building:
        raise HTTPException(409, f"report {report_id} is still being built")
    folder = Path(
        ((row.meta or {}).get("files") or {}).get("folder") or reports.report_folder(settings.data_dir, report_id)
    )
    s.delete(row)
    s.flush()
    report_files.drop_unused_blobs(s)
    s.commit()
    if folder.resolve().is_relative_to(Path(settings.data_dir).resolve()):  # this station's copy only
        shutil.rmtree(folder, ignore_errors=True)
    return Response(status_code=204)


def _report_file(settings: Settings, s: Session, report_id: int, name: str) -> Response:
    """A report's file: from the store, or (a report from before the store kept them) its folder here."""
    row = _get(s, Report, report_id, "report")
    if (row.meta or {}).get("status") != "done":
        raise HTTPException(404, f"report {report_id} is not ready (status {(row.meta or {}).get('status')})")
    if "\x00" in name:
        raise HTTPException(404, f"report {report_id} has no such file")
    found = report_files.read_file(s, report_id, name)
    if found is not None:
        return Response(found[0], media_type=found[1])
    if report_files.has_files(s, report_id):
        raise HTTPException(404, f"report {report_id} has no file {name}")
    stored = ((row.meta or {}).get("files") or {}).get("folder")
    folder = Path(stored or reports.report_folder(settings.data_dir, report_id)).resolve()
    path = (folder / name).resolve()
    if folder not in path.parents or not path.is_file():
        raise HTTPException(404, f"report {report_id} has no file {name}")
    return FileResponse(path)


@router.get("/api/reports/{report_id:int}.json", response_model=ReportOut, response_model_exclude_unset=True)
def report_json(report_id: int, s: Session = Depends(get_db_session)) -> dict:
    return _report_info(_get(s, Report, report_id, "report"))


def _download(settings: Settings, s: Session, report_id: int, ext: str, media_type: str) -> Response:
    out = _report_file(settings, s, report_id, f"report.{ext}")
    out.headers["content-type"] = media_type
    out.headers["content-disposition"] = f'attachment; filename="aclab-report-{report_id}.{ext}"'
    return out


@router.get("/api/reports/{report_id:int}.zip", response_class=FileResponse)
def report_zip(report_id: int, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)):
    return _download(settings, s, report_id, "zip", "application/zip")


@router.get("/api/reports/{report_id:int}.pdf", response_class=FileResponse)
def report_pdf(report_id: int, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)):
    return _download(settings, s, report_id, "pdf", "application/pdf")


@router.get("/api/reports/{report_id:int}", response_class=HTMLResponse)
@router.get("/api/reports/{report_id:int}/", response_class=HTMLResponse, include_in_schema=False)
def report_html(report_id: int, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)):
    out = _report_file(settings, s, report_id, "index.html")
    page = bytes(out.body).decode("utf-8") if not isinstance(out, FileResponse) else Path(out.path).read_text("utf-8")
    return HTMLResponse(rebase(page, f"/api/reports/{report_id}/"))


@router.get("/api/reports/{report_id:int}/{name:path}", response_class=FileResponse)
def report_file(
    report_id: int, name: str, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)
):
    return _report_file(settings, s, report_id, name)
