"""Analysis endpoints: datasets from trial filters, training, evaluations, reports, job progress.

Long work runs as background jobs (backend/jobs.py, own processes): POST returns 202 with the job; poll
GET /api/jobs/{id}.  Validation → 422 naming the field; unknown ids → 404.  Reports are served from
<data dir>/reports/<id>/: GET /api/reports/{id} (HTML, its relative links rewritten to /api/reports/{id}/…),
/api/reports/{id}.zip, /api/reports/{id}.pdf, /api/reports/{id}/csv/<key>.csv, /api/reports/{id}/<file>.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Literal

from fastapi import APIRouter, Depends, HTTPException, Query, Response
from fastapi.responses import FileResponse, HTMLResponse
from pydantic import BaseModel, Field, field_validator
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.analysis import evaluation_store, reports, training
from backend.analysis.hyperparams import TrainingParams
from backend.api.deps import get_db, get_db_session, get_jobs, get_settings, require_operator
from backend.config import Settings
from backend.db import Database
from backend.db.models import Dataset, Evaluation, FittedModel, Report, Subject, Trial
from backend.jobs import JobManager
from backend.schemas import (
    ConfusionOut,
    DatasetDetail,
    DatasetOut,
    EvaluationOut,
    JobOut,
    JobStarted,
    ModelDetail,
    ModelOut,
    OptionsOut,
    ReportOut,
    ReportStarted,
)
from models import registry
from models.evaluation import confusion_at
from models.report.html import rebase

router = APIRouter(tags=["analysis"], dependencies=[Depends(require_operator)])

ClassifierName = Literal[tuple(registry.names())]  # type: ignore[valid-type]  # the registered classifiers


class TrainingIn(BaseModel):
    dataset_id: int
    classifiers: list[ClassifierName] = Field(default_factory=lambda: list(training.DEFAULT_CLASSIFIERS), min_length=1)
    mode: Literal["whole", "prefixes"] = training.DEFAULT_MODE
    seed: int = Field(0, ge=0, le=2**31 - 1)
    params: TrainingParams = Field(
        default_factory=TrainingParams,
        description='bounded hyper-parameter overrides per classifier, e.g. {"hmm": {"n_states": 5}}',
    )

    @field_validator("classifiers")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("each classifier at most once")
        return v


class EvaluationIn(BaseModel):
    model_ids: list[int] = Field(min_length=1)
    t_max: float = Field(4.0, gt=0.1, le=10.0, description="s")
    step: float = Field(0.035, ge=0.001, le=0.5, description="s")


class ReportIn(BaseModel):
    dataset_ids: list[int] = Field(min_length=1, max_length=2)
    title: str = Field("aclab study", min_length=1, max_length=200)
    repeats: int = Field(0, ge=0, le=20, description="repeat split + training + evaluation with seeds 0..R-1")
    methods: list[Literal["random", "subject", "loso"]] = Field(["random", "subject"], min_length=1, max_length=3)


def _unprocessable(field: str, msg: str) -> HTTPException:
    return HTTPException(422, [{"loc": ["body", field], "msg": msg, "type": "value_error"}])


def _job_out(job) -> dict:
    d = job.to_dict()
    d["error_message"] = job.error.splitlines()[0] if job.error else None
    return d


def _submit(jobs: JobManager, kind: str, fn, **kw) -> dict:
    job = jobs.submit(kind, fn, **kw)
    return {"job_id": job.id, "job": _job_out(job)}


@router.get("/api/analysis/options", response_model=OptionsOut)
def options(s: Session = Depends(get_db_session)) -> dict:
    """What the analysis page offers: subject codes, sources and completed trials per task kind."""
    rows = s.execute(
        select(Trial.source, Trial.task_snapshot, Subject.code)
        .outerjoin(Subject, Subject.id == Trial.subject_id)
        .where(Trial.status == "completed")
    ).all()
    counts: dict[str, int] = {}
    for _src, snap, _code in rows:
        k = (snap or {}).get("kind")
        counts[k] = counts.get(k, 0) + 1
    return {
        "subjects": sorted({c for _, _, c in rows if c}),
        "sources": sorted({r for r, _, _ in rows}),
        "trials": counts,
        "classifiers": list(training.DEFAULT_CLASSIFIERS),
        "modes": list(training.MODES),
        "default_mode": training.DEFAULT_MODE,
    }


# ------------------------------------------------------------------ datasets
@router.get("/api/datasets", response_model=list[DatasetOut], response_model_exclude_unset=True)
def list_datasets(s: Session = Depends(get_db_session)) -> list[dict]:
    return [training.dataset_info(r) for r in s.scalars(select(Dataset).order_by(Dataset.id))]


def _get(s: Session, model, oid: int, what: str):
    row = s.get(model, oid)
    if row is None:
        raise HTTPException(404, f"no {what} {oid}")
    return row


@router.get("/api/datasets/{dataset_id}", response_model=DatasetDetail, response_model_exclude_unset=True)
def get_dataset(dataset_id: int, s: Session = Depends(get_db_session)) -> dict:
    row = _get(s, Dataset, dataset_id, "dataset")
    n_models = s.scalar(select(func.count()).select_from(FittedModel).where(FittedModel.dataset_id == row.id))
    return {**training.dataset_info(row), "n_models": n_models}


# ------------------------------------------------------------------ training, models, evaluations
@router.post("/api/training", status_code=202, response_model=JobStarted, response_model_exclude_unset=True)
def start_training(
    body: TrainingIn,
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
    jobs: JobManager = Depends(get_jobs),
) -> dict:
    _get(s, Dataset, body.dataset_id, "dataset")
    url = db.url
    return _submit(
        jobs,
        "training",
        training.train,
        database_url=url,
        dataset_id=body.dataset_id,
        classifiers=list(body.classifiers),
        mode=body.mode,
        seed=body.seed,
        params=body.params.overrides(),
    )


@router.get("/api/jobs/{job_id}", response_model=JobOut, response_model_exclude_unset=True)
def get_job(job_id: str, jobs: JobManager = Depends(get_jobs)) -> dict:
    job = jobs.get(job_id)
    if job is None:
        raise HTTPException(404, f"no job {job_id}")
    return _job_out(job)


@router.post(
    "/api/jobs/{job_id}/cancel",
    response_model=JobOut,
    response_model_exclude_unset=True,
    responses={404: {"description": "no such job"}, 409: {"description": "the job is already over"}},
)
def cancel_job(job_id: str, jobs: JobManager = Depends(get_jobs)) -> dict:
    """Cancel a queued job, or stop a running one (its process is terminated); 409 if already over."""
    job = jobs.get(job_id)
    if job is None:
        raise HTTPException(404, f"no job {job_id}")
    if not jobs.cancel(job_id):
        raise HTTPException(409, f"job {job_id} is already {job.status}")
    return _job_out(job)


@router.get("/api/models", response_model=list[ModelOut], response_model_exclude_unset=True)
def list_models(dataset_id: int | None = None, s: Session = Depends(get_db_session)) -> list[dict]:
    q = select(FittedModel).order_by(FittedModel.id)
    if dataset_id is not None:
        q = q.where(FittedModel.dataset_id == dataset_id)
    return [training.model_info(r) for r in s.scalars(q)]


@router.get("/api/models/{model_id}", response_model=ModelDetail, response_model_exclude_unset=True)
def get_model(model_id: int, s: Session = Depends(get_db_session)) -> dict:
    row = _get(s, FittedModel, model_id, "model")
    return {**training.model_info(row), "metadata": row.meta or {}}


@router.post("/api/evaluations", status_code=202, response_model=JobStarted, response_model_exclude_unset=True)
def start_evaluation(
    body: EvaluationIn,
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
    jobs: JobManager = Depends(get_jobs),
) -> dict:
    for mid in body.model_ids:
        _get(s, FittedModel, mid, "model")
    url = db.url
    return _submit(
        jobs,
        "evaluation",
        evaluation_store.evaluate_models,
        database_url=url,
        model_ids=list(body.model_ids),
        t_max=body.t_max,
        step=body.step,
    )


@router.get("/api/evaluations", response_model=list[EvaluationOut], response_model_exclude_unset=True)
def list_evaluations(
    model_id: int | None = None, dataset_id: int | None = None, s: Session = Depends(get_db_session)
) -> list[dict]:
    q = select(Evaluation).order_by(Evaluation.id)
    if model_id is not None:
        q = q.where(Evaluation.model_id == model_id)
    if dataset_id is not None:
        q = q.where(Evaluation.dataset_id == dataset_id)
    return [evaluation_store.evaluation_info(r) for r in s.scalars(q)]


@router.get("/api/evaluations/{evaluation_id}", response_model=EvaluationOut, response_model_exclude_unset=True)
def get_evaluation(evaluation_id: int, s: Session = Depends(get_db_session)) -> dict:
    return evaluation_store.evaluation_info(_get(s, Evaluation, evaluation_id, "evaluation"))


@router.get("/api/evaluations/{evaluation_id}/confusion", response_model=ConfusionOut)
def evaluation_confusion(
    evaluation_id: int,
    t: float = Query(..., gt=0, description="s after violation start"),
    threshold: float | None = None,
    sp_level: float | None = Query(None, gt=0, le=1, description="use Γ(t) of this level"),
    s: Session = Depends(get_db_session),
) -> dict:
    """Confusion matrix [[TN, FP], [FN, TP]] at the grid time nearest `t`, for an explicit threshold or the
    specificity-first threshold Γ(t) of `sp_level` (one of the evaluated levels)."""
    row = _get(s, Evaluation, evaluation_id, "evaluation")
    e, scores, labels, _ = evaluation_store.unpack(row.data)
    if not e.times[0] - 1e-9 <= t <= e.times[-1] + 1e-9:
        raise HTTPException(
            422,
            [{"loc": ["query", "t"], "msg": f"must lie in [{e.times[0]:g}, {e.times[-1]:g}] s", "type": "value_error"}],
        )
    j = int(abs(e.times - t).argmin())
    if (threshold is None) == (sp_level is None):
        raise HTTPException(
            422,
            [{"loc": ["query", "threshold"], "msg": "give exactly one of threshold, sp_level", "type": "value_error"}],
        )
    if sp_level is not None:
        matches = [i for i, lv in enumerate(e.levels) if abs(lv - sp_level) < 1e-9]
        if not matches:
            raise HTTPException(
                422,
                [
                    {
                        "loc": ["query", "sp_level"],
                        "type": "value_error",
                        "msg": f"not an evaluated level; choose from {list(e.levels)}",
                    }
                ],
            )
        threshold = float(e.thresholds[matches[0], j])
    cm = confusion_at(scores[:, j], labels, threshold)
    (tn, fp), (fn, tp) = cm.tolist()
    return {
        "t": float(e.times[j]),
        "threshold": threshold,
        "matrix": cm.tolist(),
        "se": tp / (tp + fn),
        "sp": tn / (tn + fp),
        "rule": "intentional iff score > threshold",
    }


# ------------------------------------------------------------------ reports
@router.post("/api/reports", status_code=202, response_model=ReportStarted, response_model_exclude_unset=True)
def start_report(
    body: ReportIn,
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
    jobs: JobManager = Depends(get_jobs),
    settings: Settings = Depends(get_settings),
) -> dict:
    for did in body.dataset_ids:
        _get(s, Dataset, did, "dataset")
        if not s.scalar(select(func.count()).select_from(FittedModel).where(FittedModel.dataset_id == did)):
            raise _unprocessable("dataset_ids", f"dataset {did} has no trained models; train it first")
    url, data_dir = db.url, str(settings.data_dir)
    rid = reports.create_report_row(url, body.dataset_ids, body.title)
    out = _submit(
        jobs,
        "report",
        reports.build_report,
        database_url=url,
        data_dir=data_dir,
        report_id=rid,
        dataset_ids=list(body.dataset_ids),
        title=body.title,
        repeats_n=body.repeats,
        methods=list(dict.fromkeys(body.methods)),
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
def list_reports(s: Session = Depends(get_db_session)) -> list[dict]:
    return [_report_info(r) for r in s.scalars(select(Report).order_by(Report.id))]


@router.delete("/api/reports/{report_id:int}", status_code=204, response_class=Response)
def delete_report(
    report_id: int,
    s: Session = Depends(get_db_session),
    settings: Settings = Depends(get_settings),
    jobs: JobManager = Depends(get_jobs),
):
    """A report's row and its folder of files (409 while it is being built)."""
    row = _get(s, Report, report_id, "report")
    building = any(j.kind == "report" and j.status in ("queued", "running") for j in jobs.jobs.values())
    if (row.meta or {}).get("status") == "building" and building:
        raise HTTPException(409, f"report {report_id} is still being built")
    folder = Path(
        ((row.meta or {}).get("files") or {}).get("folder") or reports.report_folder(settings.data_dir, report_id)
    )
    s.delete(row)
    s.commit()
    shutil.rmtree(folder, ignore_errors=True)
    return Response(status_code=204)


def _report_file(settings: Settings, s: Session, report_id: int, name: str) -> Path:
    row = _get(s, Report, report_id, "report")
    if (row.meta or {}).get("status") != "done":
        raise HTTPException(404, f"report {report_id} is not ready (status {(row.meta or {}).get('status')})")
    stored = ((row.meta or {}).get("files") or {}).get("folder")
    if "\x00" in name:
        raise HTTPException(404, f"report {report_id} has no such file")
    folder = Path(stored or reports.report_folder(settings.data_dir, report_id)).resolve()
    path = (folder / name).resolve()
    if folder not in path.parents or not path.is_file():
        raise HTTPException(404, f"report {report_id} has no file {name}")
    return path


@router.get("/api/reports/{report_id:int}.json", response_model=ReportOut, response_model_exclude_unset=True)
def report_json(report_id: int, s: Session = Depends(get_db_session)) -> dict:
    return _report_info(_get(s, Report, report_id, "report"))


@router.get("/api/reports/{report_id:int}.zip", response_class=FileResponse)
def report_zip(report_id: int, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)):
    return FileResponse(
        _report_file(settings, s, report_id, "report.zip"),
        media_type="application/zip",
        filename=f"aclab-report-{report_id}.zip",
    )


@router.get("/api/reports/{report_id:int}.pdf", response_class=FileResponse)
def report_pdf(report_id: int, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)):
    return FileResponse(
        _report_file(settings, s, report_id, "report.pdf"),
        media_type="application/pdf",
        filename=f"aclab-report-{report_id}.pdf",
    )


@router.get("/api/reports/{report_id:int}", response_class=HTMLResponse)
@router.get("/api/reports/{report_id:int}/", response_class=HTMLResponse, include_in_schema=False)
def report_html(report_id: int, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)):
    page = _report_file(settings, s, report_id, "index.html").read_text(encoding="utf-8")
    return HTMLResponse(rebase(page, f"/api/reports/{report_id}/"))


@router.get("/api/reports/{report_id:int}/{name:path}", response_class=FileResponse)
def report_file(
    report_id: int, name: str, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)
):
    return FileResponse(_report_file(settings, s, report_id, name))
