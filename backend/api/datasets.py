"""/api/datasets (building side): preview the counts per class per task kind of a selection, build the
datasets (refused with 422 naming the field when the selection cannot train, 409 when the name is taken)
and delete one (409 while it has trained models, unless asked to delete them with it).  Listing and reading datasets, training and reports: backend/api/analysis.py.
"""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Depends, HTTPException, Query, Response
from fastapi.exceptions import RequestValidationError
from pydantic import ConfigDict, Field
from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.analysis import dataset_check
from backend.analysis.datasets import build_datasets
from backend.analysis.selection import TrialFilter, select_trials
from backend.api.analysis import _get, _submit, _unprocessable
from backend.api.deps import get_db, get_db_session, get_jobs, require_operator
from backend.db import Database, Store
from backend.db.models import TRIAL_SOURCES, Dataset, Evaluation, FittedModel, Report, Subject
from backend.jobs import JobManager
from backend.limits import MAX_SUBJECT_CODES, MAX_TRIAL_IDS
from backend.schemas import Body, DatasetPreviewOut, IdList, JobStarted

router = APIRouter(tags=["analysis"], dependencies=[Depends(require_operator)])


class DatasetPreviewIn(Body):
    model_config = ConfigDict(extra="forbid")
    task_kind: Literal["path", "target", "both"] = "both"
    subjects: IdList(MAX_SUBJECT_CODES, "subject", item=str) | None = Field(  # type: ignore[valid-type]
        None, description="subject codes; null = all"
    )
    source: Literal[TRIAL_SOURCES] = Field(  # type: ignore[valid-type]  # one of TrialSource
        description="where the trials come from (required: sources are never mixed in one dataset)"
    )
    trial_ids: IdList(MAX_TRIAL_IDS, "trial") | None = None  # type: ignore[valid-type]
    method: Literal["random", "subject"] = "random"
    label_margin: float | None = Field(None, ge=0.0, le=0.02, description="labeller margin, m")
    include_flagged: bool = Field(
        False,
        description="also use trials whose input-quality record carries a "
        "flag (left out by default); the dataset records the choice",
    )
    cohorts: list[int] | None = Field(None, max_length=1000, description="cohort ids; null = every cohort")
    protocol_id: int | None = Field(
        None, ge=1, description="only trials of this protocol (their session's or cohort's)"
    )
    mix: bool = Field(
        False, description="allow trials of several cohorts or protocols in one dataset (refused by default)"
    )


class DatasetIn(DatasetPreviewIn):
    seed: int = Field(0, ge=0, le=2**31 - 1)
    name: str = Field("", max_length=200, description="unique among datasets; empty = a generated name")


def _filter(body: DatasetPreviewIn) -> tuple[TrialFilter, str]:
    """The trial filter of a request and the field that chose the trials (blamed when they are too few)."""
    flt = TrialFilter(
        None if body.task_kind == "both" else body.task_kind,
        body.subjects,
        body.source,
        body.trial_ids,
        body.include_flagged,
        cohorts=body.cohorts,
        protocol_id=body.protocol_id,
        mix=body.mix,
    )
    return flt, "trial_ids" if body.trial_ids else ("subjects" if body.subjects else "source")


def _preview(body: DatasetPreviewIn, store: Store, s: Session) -> dict:
    flt, field = _filter(body)
    if body.subjects:
        known = set(s.scalars(select(Subject.code).where(Subject.code.in_(body.subjects))))
        unknown = [c for c in body.subjects if c not in known]
        if unknown:
            raise _unprocessable("subjects", f"no subject {unknown[0]!r}")
    by_kind = dataset_check.counts(store, flt, body.label_margin)
    flagged = {} if body.include_flagged else select_trials(store, flt, flagged=True)
    found = []
    for f, m in dataset_check.problems(by_kind, body.method, field):
        kind = next((k for k, c in by_kind.items() if c["trials"] == 0 and k in flagged), None)
        if f == "task_kind" and kind:  # only flagged trials match: say so, and how to use them
            f, m = (
                "include_flagged",
                (
                    f"the {len(flagged[kind])} matching {dataset_check.KIND_NAMES[kind]} trial(s) "
                    "are flagged by their input-quality record and left out; include flagged "
                    "trials to use them"
                ),
            )
        found.append({"loc": ["body", f], "msg": m, "type": "value_error"})
    came_from = dataset_check.origins(store, flt)
    found += [{"loc": ["body", f], "msg": m, "type": "value_error"} for f, m in dataset_check.mixing(came_from, flt)]
    return {
        "origins": came_from,
        "kinds": by_kind,
        "min_per_class": dataset_check.MIN_PER_CLASS,
        "problems": found,
        "can_train": not found,
        "flagged_left_out": sum(map(len, flagged.values())),
    }


@router.post("/api/datasets/preview", response_model=DatasetPreviewOut)
def preview_datasets(
    body: DatasetPreviewIn, db: Database = Depends(get_db), s: Session = Depends(get_db_session)
) -> dict:
    """Counts per class per task kind of the trials a dataset request selects, before anything is built
    (segments are cut once per trial and reused by the build); `problems` say why it could not train."""
    return _preview(body, db.store, s)


def _names(s: Session, body: DatasetIn, kinds: list[str]) -> dict[str, str]:
    """The stored name per kind: the given name (", path"/", target" added for both kinds), unique; a
    generated name gets the first free " #k"."""
    taken = set(s.scalars(select(Dataset.name)))
    if body.name.strip():
        base = body.name.strip()
        names = {k: base if len(kinds) == 1 else f"{base}, {k}" for k in kinds}
        clash = [n for n in names.values() if n in taken]
        if clash:
            raise HTTPException(
                409,
                [
                    {
                        "loc": ["body", "name"],
                        "type": "value_error",
                        "msg": f"a dataset named {clash[0]!r} exists; pick another name",
                    }
                ],
            )
        return names
    out = {}
    for k in kinds:
        base = f"{k} {body.source} {body.method} seed {body.seed}"
        n, i = base, 2
        while n in taken:
            n, i = f"{base} #{i}", i + 1
        out[k] = n
    return out


@router.post("/api/datasets", status_code=202, response_model=JobStarted, response_model_exclude_unset=True)
def create_datasets(
    body: DatasetIn,
    s: Session = Depends(get_db_session),
    db: Database = Depends(get_db),
    jobs: JobManager = Depends(get_jobs),
) -> dict:
    """Build one dataset per task kind; refused (422, the field and the reason) when the selection cannot
    train — a task kind without trials, fewer than dataset_check.MIN_PER_CLASS segments of a class, one
    subject for a split by subject — and 409 when the name is taken."""
    check = _preview(body, db.store, s)
    if check["problems"]:
        raise RequestValidationError(check["problems"])  # every problem at once, each naming its field
    names = _names(s, body, list(check["kinds"]))
    flt, _ = _filter(body)
    return _submit(
        jobs,
        "dataset",
        build_datasets,
        store=db.store,
        filters=flt.to_dict(),
        method=body.method,
        seed=body.seed,
        name=names,
        margin=body.label_margin,
    )


@router.delete("/api/datasets/{dataset_id}", status_code=204, response_class=Response)
def delete_dataset(
    dataset_id: int,
    with_models: bool = Query(False, description="also delete its trained models and their evaluations"),
    s: Session = Depends(get_db_session),
):
    """A dataset; 409 if a report uses it, and 409 naming its trained models unless `with_models` says to
    delete them (and their evaluations) with it."""
    row = _get(s, Dataset, dataset_id, "dataset")
    using = [r.id for r in s.scalars(select(Report)) if dataset_id in ((r.meta or {}).get("dataset_ids") or [])]
    if using:
        raise HTTPException(
            409, f"dataset {dataset_id} is used by report(s) {', '.join(map(str, using))}; delete those first"
        )
    model_ids = list(s.scalars(select(FittedModel.id).where(FittedModel.dataset_id == dataset_id)))
    if model_ids and not with_models:
        raise HTTPException(
            409,
            f"dataset {dataset_id} has {len(model_ids)} trained model(s) ({', '.join(map(str, model_ids[:20]))}"
            f"{', …' if len(model_ids) > 20 else ''}); delete it with ?with_models=true to remove them too",
        )
    if model_ids:
        s.execute(delete(Evaluation).where(Evaluation.model_id.in_(model_ids)))
        s.execute(delete(FittedModel).where(FittedModel.id.in_(model_ids)))
    s.execute(delete(Evaluation).where(Evaluation.dataset_id == dataset_id))
    s.delete(row)
    s.commit()
    return Response(status_code=204)
