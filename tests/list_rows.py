"""Rows of every stored list, written straight into a server's store beside it (tests of paged lists).

`add_rows(url, n)` adds n subjects, n path and n target tasks (each with a real spec of its kind),
protocols, sessions (status created, of the first protocol, spread over four subjects), datasets, fitted
models (over three datasets), evaluations (over five models), trials, reports, sweeps and 2n finished jobs
(cohort and training in turn, two a second so that the id breaks ties): a few ids to filter by come back."""

from __future__ import annotations

import secrets
import time

from sqlalchemy import create_engine, select
from sqlalchemy.orm import Session

from backend.db.models import (
    Dataset,
    Evaluation,
    FittedModel,
    JobRow,
    Protocol,
    Report,
    Subject,
    SubjectSession,
    Sweep,
    Task,
    Trial,
)


def add_rows(database_url: str, n: int) -> dict:
    engine = create_engine(database_url)
    try:
        with Session(engine, expire_on_commit=False) as s, s.begin():
            return _add(s, n)
    finally:
        engine.dispose()


def _add(s: Session, n: int) -> dict:
    protocol = s.scalar(select(Protocol).order_by(Protocol.id))
    specs = {k: s.scalar(select(Task.spec).where(Task.kind == k).order_by(Task.id)) for k in ("path", "target")}
    subjects = [Subject(code=f"P{i:04d}") for i in range(n)]
    s.add_all(subjects)
    s.add_all(Task(kind=k, name=f"paging {k} {i}", spec=specs[k]) for i in range(n) for k in ("path", "target"))
    s.add_all(Protocol(name=f"paging-{i}") for i in range(n))
    s.flush()
    s.add_all(
        SubjectSession(
            subject_id=subjects[i % 4].id, protocol_id=protocol.id, token=secrets.token_urlsafe(24), status="created"
        )
        for i in range(n)
    )
    datasets = [Dataset(name=f"d{i}", kind="synthetic", meta={}) for i in range(n)]
    s.add_all(datasets)
    s.flush()
    models = [FittedModel(dataset_id=datasets[i % 3].id, name="HMM", meta={}) for i in range(n)]
    s.add_all(models)
    s.flush()
    s.add_all(Evaluation(model_id=models[i % 5].id, dataset_id=datasets[0].id, meta={}) for i in range(n))
    s.add_all(Trial(task_kind="path", task_snapshot={}, source="virtual", status="done", channels=[]) for _ in range(n))
    s.add_all(Report(title=f"r{i}", meta={"status": "done"}) for i in range(n))
    s.add_all(Sweep(name=f"s{i}", meta={"status": "done"}) for i in range(n))
    now = time.time()
    s.add_all(
        JobRow(
            id=f"paging{i:04d}",
            kind=("cohort", "training")[i % 2],
            status="done",
            station="elsewhere",
            owner="paging-test",
            created=now - 3600 + (i // 2),  # pairs created at the same second: the id orders them
            finished=now,
        )
        for i in range(2 * n)
    )
    return {"subject": subjects[1].id, "dataset": datasets[2].id, "model": models[4].id}
