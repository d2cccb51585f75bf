"""/api/simulate: start a virtual cohort as a background job and follow its progress.

POST /api/simulate {subjects, seed, protocol_id?, workers?, preset?} → {job, status} (preset: the population
of device.virtual.params.PRESETS, default "novice"; anything else is a 422 naming body.preset); GET /api/simulate/{job} → the
job (status queued|running|done|failed, progress 0…1, message, result {cohort_id, trials, …}, error);
GET /api/simulate → the lab's cohort jobs (every station's, from the store), newest first.
On server start with ACLAB_AUTO_COHORT=1 (the Makefile's `run` sets it) and no trial in the store, the
default cohort (12 subjects, seed 1, thesis-default, the default preset "novice") is generated in a background job so the analysis
pages have data on a fresh install.
"""

from __future__ import annotations

import os
from typing import Any, Literal

from fastapi import APIRouter, Depends, HTTPException
from pydantic import ConfigDict, Field
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.deps import get_db_session, get_jobs, get_settings, require_operator
from backend.api.paging import Page
from backend.cohorts import cohort_job
from backend.config import Settings
from backend.db.models import Protocol, Trial
from backend.jobs import JobManager
from backend.limits import MAX_COHORT_SUBJECTS, max_workers
from backend.runner import lsl_link
from backend.schemas import Body, CohortJobStarted, JobOut, field_error
from device.virtual.params import PRESETS

router = APIRouter(prefix="/api/simulate", tags=["simulate"], dependencies=[Depends(require_operator)])

DEFAULT_COHORT: dict[str, Any] = {"subjects": 12, "seed": 1, "preset": "novice"}


class SimulateIn(Body):
    model_config = ConfigDict(extra="forbid")
    subjects: int = Field(12, ge=1, le=MAX_COHORT_SUBJECTS, description="number of virtual subjects")
    seed: int = Field(1, ge=0, le=2**63 - 1, description="cohort seed")
    protocol_id: int | None = Field(None, description="protocol id (default: thesis-default)")
    workers: int = Field(
        min(2, max_workers()), ge=1, le=max_workers(), description="worker processes (at most the CPUs of this machine)"
    )
    preset: Literal[tuple(PRESETS)] = Field(  # type: ignore[valid-type]  # one of PRESETS
        "novice", description="population preset of the subjects"
    )


def _submit(
    jobs: JobManager, settings: Settings, subjects: int, seed: int, protocol_id: int | None, workers: int, preset: str
):
    return jobs.submit(
        "cohort",
        cohort_job,
        database_url=settings.database_url,
        subjects=subjects,
        seed=seed,
        protocol_id=protocol_id,
        workers=workers,
        preset=preset,
        max_trial_s=settings.max_trial_s,
        lsl=lsl_link.cohort_job(settings),
    )


@router.post("", status_code=202, response_model=CohortJobStarted)
def start(
    body: SimulateIn,
    s: Session = Depends(get_db_session),
    jobs: JobManager = Depends(get_jobs),
    settings: Settings = Depends(get_settings),
) -> dict:
    if body.protocol_id is not None and s.get(Protocol, body.protocol_id) is None:
        raise field_error(["body", "protocol_id"], f"no protocol {body.protocol_id}")
    job = _submit(jobs, settings, body.subjects, body.seed, body.protocol_id, body.workers, body.preset)
    return {"job": job.id, "status": job.status}


@router.get("", response_model=list[JobOut], response_model_exclude_unset=True)
def list_jobs(page: Page = Depends(Page.of), jobs: JobManager = Depends(get_jobs)) -> list[dict]:
    """The lab's cohort jobs (every station's), newest first, a page at a time."""
    return page.mark(*jobs.listing("cohort", limit=page.limit, offset=page.offset))


@router.get("/{job_id}", response_model=JobOut, response_model_exclude_unset=True)
def status(job_id: str, jobs: JobManager = Depends(get_jobs)) -> dict:
    job = jobs.info(job_id)
    if job is None or job["kind"] != "cohort":
        raise HTTPException(404, f"no simulation job {job_id}")
    return job


async def startup(app) -> None:
    if not app.state.settings.auto_cohort:
        return
    with app.state.db.session() as s:
        if s.scalar(select(Trial.id).limit(1)) is not None:
            return
    job = _submit(
        app.state.jobs,
        app.state.settings,
        DEFAULT_COHORT["subjects"],
        DEFAULT_COHORT["seed"],
        None,
        os.cpu_count() or 2,
        DEFAULT_COHORT["preset"],
    )
    app.state.auto_cohort_job = job.id
    print(f"aclab: empty store — generating the default virtual cohort in the background (job {job.id})")
