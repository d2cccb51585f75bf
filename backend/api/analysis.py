"""Analysis endpoints: datasets, training, evaluations, job progress (reports: backend/api/reports.py).

Long work runs as background jobs (backend/jobs.py, own processes): POST returns 202 with the job; poll
GET /api/jobs/{id}.  Validation → 422 naming the field; unknown ids → 404.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from fastapi import APIRouter, Depends, HTTPException, Query
from fastapi.exceptions import RequestValidationError
from pydantic import Field, field_validator
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.analysis import evaluation_store, train_pool
from backend.analysis.chain_config import DEFAULTS
from backend.analysis.datasets import dataset_info
from backend.analysis.hyperparams import TrainingParams
from backend.analysis.training import model_info
from backend.api.deps import get_db, get_db_session, get_jobs, require_operator
from backend.api.openapi_errors import errors
from backend.api.paging import Page
from backend.db import Database
from backend.db.models import Cohort, Dataset, Evaluation, FittedModel, Protocol, Subject, Trial, TrialStatus
from backend.jobs import JobManager
from backend.limits import MAX_MODEL_IDS
from backend.schemas import (
    Body,
    ConfusionOut,
    DatasetDetail,
    DatasetOut,
    EvaluationOut,
    IdList,
    JobOut,
    JobStarted,
    ModelDetail,
    ModelOut,
    OptionsOut,
    field_error,
)
from models import registry
from models.evaluation import confusion_at
from models.net_modes import DEFAULT_MODE, MODES

router = APIRouter(tags=["analysis"], dependencies=[Depends(require_operator)])

if TYPE_CHECKING:  # a Literal built at run time is no static type: mypy sees a str
    ClassifierName = str
else:
    ClassifierName = Literal[tuple(registry.names())]  # the registered classifiers


class TrainingIn(Body):
    dataset_id: int
    classifiers: list[ClassifierName] = Field(
        default_factory=lambda: list(DEFAULTS.classifiers), min_length=1, max_length=len(registry.names())
    )
    mode: Literal["whole", "prefixes"] = DEFAULTS.mode  # type: ignore[assignment]  # one of models.net_modes.MODES
    seed: int = Field(DEFAULTS.seed, ge=0, le=2**31 - 1)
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


class EvaluationIn(Body):
    model_ids: IdList(MAX_MODEL_IDS, "model", min_items=1)  # type: ignore[valid-type]
    t_max: float = Field(4.0, gt=0.1, le=10.0, description="s")
    step: float = Field(0.035, ge=0.001, le=0.5, description="s")


def _unprocessable(field: str, msg: str) -> RequestValidationError:
    return field_error(["body", field], msg)


def _job_out(job) -> dict:
    d = job if isinstance(job, dict) else job.to_dict()
    d["error_message"] = d["error"].splitlines()[0] if d.get("error") else None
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
        .where(Trial.status == TrialStatus.COMPLETED)
    ).all()
    counts: dict[str | None, int] = {}  # None: a snapshot without a kind (OptionsOut.trials)
    for _src, snap, _code in rows:
        k = (snap or {}).get("kind")
        counts[k] = counts.get(k, 0) + 1
    cohort_trials = dict(
        s.execute(
            select(Trial.cohort_id, func.count(Trial.id))
            .where(Trial.status == TrialStatus.COMPLETED, Trial.cohort_id.is_not(None))
            .group_by(Trial.cohort_id)
        ).all()
    )
    cohorts = [
        {
            "id": c.id,
            "name": c.name,
            "preset": (c.params or {}).get("preset"),
            "protocol_id": (c.params or {}).get("protocol_id"),
            "sweep": _sweep_of(c.name),
            "trials": cohort_trials[c.id],
        }
        for c in s.scalars(select(Cohort).where(Cohort.id.in_(list(cohort_trials))).order_by(Cohort.id))
    ]
    protocols = [{"id": p.id, "name": p.name} for p in s.scalars(select(Protocol).order_by(Protocol.id))]
    return {
        "cohorts": cohorts,
        "protocols": protocols,
        "subjects": sorted({c for _, _, c in rows if c}),
        "sources": sorted({r for r, _, _ in rows}),
        "trials": counts,
        "classifiers": list(registry.DEFAULT_CLASSIFIERS),
        "modes": list(MODES),
        "default_mode": DEFAULT_MODE,
    }


def _sweep_of(cohort_name: str) -> int | None:
    """The sweep a cohort belongs to (backend/sweeps.py names them "sweep <id> point <k>"), else None."""
    parts = (cohort_name or "").split()
    return (
        int(parts[1])
        if len(parts) >= 4 and parts[0] == "sweep" and parts[1].isdigit() and parts[2] == "point"
        else None
    )


# ------------------------------------------------------------------ datasets
@router.get("/api/datasets", response_model=list[DatasetOut], response_model_exclude_unset=True)
def list_datasets(page: Page = Depends(Page.of), s: Session = Depends(get_db_session)) -> list[dict]:
    return [dataset_info(r) for r in page.scalars(s, select(Dataset).order_by(Dataset.id))]


def _get(s: Session, model, oid: int, what: str):
    row = s.get(model, oid)
    if row is None:
        raise HTTPException(404, f"no {what} {oid}")
    return row


@router.get("/api/datasets/{dataset_id}", response_model=DatasetDetail, response_model_exclude_unset=True)
def get_dataset(dataset_id: int, s: Session = Depends(get_db_session)) -> dict:
    row = _get(s, Dataset, dataset_id, "dataset")
    n_models = s.scalar(select(func.count()).select_from(FittedModel).where(FittedModel.dataset_id == row.id))
    return {**dataset_info(row), "n_models": n_models}


# ------------------------------------------------------------------ training, models, evaluations
@router.post(
    "/api/training",
    status_code=202,
    response_model=JobStarted,
    response_model_exclude_unset=True,
    responses=errors(404),
)
def start_training(
    body: TrainingIn,
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
    jobs: JobManager = Depends(get_jobs),
) -> dict:
    _get(s, Dataset, body.dataset_id, "dataset")
    return _submit(
        jobs,
        "training",
        train_pool.train_job,  # the HMM's EM restarts on the job's pool of TRAIN_WORKERS processes
        store=db.store,
        dataset_id=body.dataset_id,
        classifiers=list(body.classifiers),
        mode=body.mode,
        seed=body.seed,
        params=body.params.overrides(),
    )


@router.get("/api/jobs", response_model=list[JobOut], response_model_exclude_unset=True)
def list_jobs(
    kind: str | None = Query(None, max_length=40, description="only jobs of this kind (cohort, sweep, training, …)"),
    active: bool = Query(False, description="only queued or running jobs"),
    page: Page = Depends(Page.of),
    jobs: JobManager = Depends(get_jobs),
) -> list[dict]:
    """The lab's jobs — every station's, from the store — newest first: what a page reattaches to after a
    reload, and what an operator cancels (POST /api/jobs/{id}/cancel).  `station` names the station running
    each; a job whose station stopped is `interrupted`."""
    rows, total = jobs.listing(kind, active, page.limit, page.offset)
    return [_job_out(j) for j in page.mark(rows, total)]


@router.get("/api/jobs/{job_id}", response_model=JobOut, response_model_exclude_unset=True)
def get_job(job_id: str, jobs: JobManager = Depends(get_jobs)) -> dict:
    job = jobs.info(job_id)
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
    """Cancel a queued job, or stop a running one (its process group is terminated) — at any station: a job
    of another station is ended by that station, which reads the request within a second (this waits for it;
    `cancel_requested` true and the status still running if it did not confirm in 10 s); 409 if already over."""
    outcome, job = jobs.cancel_anywhere(job_id)
    if outcome == "unknown" or job is None:
        raise HTTPException(404, f"no job {job_id}")
    if outcome == "over":
        raise HTTPException(409, f"job {job_id} is already {job['status']}")
    return _job_out(job)


@router.get("/api/models", response_model=list[ModelOut], response_model_exclude_unset=True)
def list_models(
    dataset_id: int | None = None, page: Page = Depends(Page.of), s: Session = Depends(get_db_session)
) -> list[dict]:
    q = select(FittedModel).order_by(FittedModel.id)
    if dataset_id is not None:
        q = q.where(FittedModel.dataset_id == dataset_id)
    return [model_info(r) for r in page.scalars(s, q)]


@router.get("/api/models/{model_id}", response_model=ModelDetail, response_model_exclude_unset=True)
def get_model(model_id: int, s: Session = Depends(get_db_session)) -> dict:
    row = _get(s, FittedModel, model_id, "model")
    return {**model_info(row), "metadata": row.meta or {}}


@router.post(
    "/api/evaluations",
    status_code=202,
    response_model=JobStarted,
    response_model_exclude_unset=True,
    responses=errors(404),
)
def start_evaluation(
    body: EvaluationIn,
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
    jobs: JobManager = Depends(get_jobs),
) -> dict:
    for mid in body.model_ids:
        _get(s, FittedModel, mid, "model")
    return _submit(
        jobs,
        "evaluation",
        evaluation_store.evaluate_models,
        store=db.store,
        model_ids=list(body.model_ids),
        t_max=body.t_max,
        step=body.step,
    )


@router.get("/api/evaluations", response_model=list[EvaluationOut], response_model_exclude_unset=True)
def list_evaluations(
    model_id: int | None = None,
    dataset_id: int | None = None,
    page: Page = Depends(Page.of),
    s: Session = Depends(get_db_session),
) -> list[dict]:
    q = select(Evaluation).order_by(Evaluation.id)
    if model_id is not None:
        q = q.where(Evaluation.model_id == model_id)
    if dataset_id is not None:
        q = q.where(Evaluation.dataset_id == dataset_id)
    return [evaluation_store.evaluation_info(r) for r in page.scalars(s, q)]


@router.get("/api/evaluations/{evaluation_id}", response_model=EvaluationOut, response_model_exclude_unset=True)
def get_evaluation(evaluation_id: int, s: Session = Depends(get_db_session)) -> dict:
    return evaluation_store.evaluation_info(_get(s, Evaluation, evaluation_id, "evaluation"))


@router.get("/api/evaluations/{evaluation_id}/confusion", response_model=ConfusionOut)
def evaluation_confusion(
    evaluation_id: int,
    t: float = Query(..., gt=0, description="s after violation start"),
    threshold: float | None = None,
    sp_level: float | None = Query(None, gt=0, le=1, description="use Γ(t) of this level"),
    *,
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
    assert threshold is not None  # given, or Γ(t) of sp_level (exactly one of them, checked above)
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
