"""The lab's jobs in the store (issue 29 §2): every station's background jobs are rows of table `jobs`, so any
station lists, follows and cancels any job, and a job outlives the memory of the process that ran it.

The station that submits a job owns it: its JobManager (backend/jobs.py) runs the job's process and writes
the row — status changes at once, progress at most every FLUSH_S — and renews the heartbeat of its queued and
running jobs every HEARTBEAT_S on the database's clock.  Reading the same loop, it finds the jobs another
station asked to cancel (`cancel_by`) and ends them (their whole process group).  A job whose
heartbeat is older than LEASE_S belongs to a station that is gone: any station marks it `interrupted`
(`reap`), and a restarted station marks its own previous process's jobs at once (`startup`).  What a job
works on (`target`: the sweep, report, cohort or dataset ids and settings — never a URL, which may carry a
password, nor a station's paths) is settled with it: a cohort, sweep or report left running or building by a
job that failed, was cancelled or interrupted takes that status too.

Why not a library queue (docs/decisions.md "Jobs in the store"): procrastinate and pgqueuer need PostgreSQL
(a one-station lab runs on SQLite), huey/rq/celery/dramatiq a broker (Redis, RabbitMQ) the lab does not run,
and a job would still need the JobManager's process group, memory limit and end-with-the-server around it.  The table holds a few
hundred rows; its traffic is one UPDATE and one SELECT a second per station with jobs running.
"""

from __future__ import annotations

import hashlib
import json
import socket
from collections.abc import Iterable, Sequence
from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

from sqlalchemy import Select, func, select, type_coerce, update
from sqlalchemy.orm import Session

from backend.db.engine import get_engine
from backend.db.models import Cohort, JobRow, Report, Sweep, Trial, UTCDateTime

ACTIVE = ("queued", "running")
HEARTBEAT_S = 1.0  # the owner renews its jobs and reads cancel requests this often
LEASE_S = 15.0  # a job not renewed for this long (database clock) is interrupted
FLUSH_S = 0.5  # progress reaches the store at most this often per station
REAP_S = 5.0  # how often a station looks for other stations' dead jobs
PRIVATE = ("url", "dir", "password", "out", "path")  # kwargs never copied into a job's target


def default_station(data_dir: str | Path) -> str:
    """This machine's name and a short hash of its data folder: two stations on one machine differ."""
    return f"{socket.gethostname()}-{hashlib.sha1(str(Path(data_dir).resolve()).encode()).hexdigest()[:6]}"


def target_of(kwargs: dict) -> dict:
    """What a job works on, from its keyword arguments: numbers, strings and short lists of them, except
    anything that is a URL or a path of the station (PRIVATE)."""
    out: dict[str, Any] = {}
    for key, value in kwargs.items():
        if any(p in key.lower() for p in PRIVATE):
            continue
        if isinstance(value, bool | int | float | str) or value is None:
            out[key] = value if not isinstance(value, str) else value[:200]
        elif isinstance(value, list | tuple) and all(isinstance(v, bool | int | float | str) for v in value):
            out[key] = list(value[:50]) + (["…"] if len(value) > 50 else [])
    return out


def jsonable(value: Any) -> Any:
    """A job's result as JSON the store keeps (numpy numbers, paths and the like become numbers or text)."""
    return json.loads(json.dumps(value, default=lambda v: v.item() if hasattr(v, "item") else str(v)))


def db_now(s: Session) -> datetime:
    """The database's clock (one round trip), to the millisecond: heartbeats and their age, and the order of
    jobs, are judged on it, never on a station's clock.  SQLite's CURRENT_TIMESTAMP has whole seconds only;
    its strftime('%f') has milliseconds, padded here to the microseconds SQLAlchemy reads."""
    if s.get_bind().dialect.name == "sqlite":
        q = select(cast_utc(func.strftime("%Y-%m-%d %H:%M:%f", "now").concat("000")))
    else:
        q = select(func.statement_timestamp(type_=UTCDateTime()))
    now = s.scalar(q)
    assert now is not None  # a SELECT of a value has its row
    return now


def cast_utc(expr):
    return type_coerce(expr, UTCDateTime())


def _epoch(t: datetime) -> float:
    return t.timestamp()


def _stale(row: JobRow, now: datetime) -> bool:
    return row.heartbeat_at is None or (now - row.heartbeat_at).total_seconds() > LEASE_S


def row_dict(row: JobRow, now: datetime | None = None) -> dict:
    """A row as the API's JobOut; an active job whose heartbeat is stale shows as interrupted."""
    status, error = row.status, row.error
    if now is not None and status in ACTIVE and _stale(row, now):
        status, error = "interrupted", f"station {row.station} stopped answering while the job was {row.status}"
    return {
        "id": row.id,
        "kind": row.kind,
        "status": status,
        "progress": row.progress,
        "message": row.message,
        "result": row.result,
        "error": error,
        "created": row.created,
        "finished": row.finished,
        "station": row.station,
        "owner": row.owner,
        "target": row.target or {},
        "cancel_requested": row.cancel_by is not None,
    }


def settle_targets(s: Session, rows: Iterable[JobRow]) -> None:
    """A cohort, sweep or report that a failed, cancelled or interrupted job left running takes its status."""
    for row in rows:
        if row.status not in ("failed", "cancelled", "interrupted"):
            continue
        t, why = row.target or {}, (row.error or row.status).splitlines()[0][:500]
        cohort = s.get(Cohort, t["cohort_id"]) if isinstance(t.get("cohort_id"), int) else None
        if cohort is not None and (cohort.params or {}).get("status") == "running":
            n = s.scalar(select(func.count()).select_from(Trial).where(Trial.cohort_id == cohort.id))
            cohort.params = {**cohort.params, "status": row.status, "error": why, "n_trials": n}
        sweep = s.get(Sweep, t["sweep_id"]) if isinstance(t.get("sweep_id"), int) else None
        if sweep is not None and (sweep.meta or {}).get("status") in ("pending", "running"):
            sweep.meta = {**sweep.meta, "status": row.status, "error": why}
        report = s.get(Report, t["report_id"]) if isinstance(t.get("report_id"), int) else None
        if report is not None and (report.meta or {}).get("status") == "building":
            report.meta = {**report.meta, "status": row.status, "error": why}


class JobStore:
    """One station's view of table `jobs`: `station` its name, `owner` this server process."""

    def __init__(self, database_url: str, station: str, owner: str):
        self.engine = get_engine(database_url)
        self.station, self.owner = station, owner

    def _session(self) -> Session:
        return Session(self.engine, expire_on_commit=False)

    def insert(self, job_id: str, kind: str, target: dict) -> float:
        """Record a new queued job of this station; returns its creation time (database clock, epoch s)."""
        with self._session() as s, s.begin():
            now = db_now(s)
            s.add(
                JobRow(
                    id=job_id,
                    kind=kind,
                    status="queued",
                    progress=0.0,
                    message="",
                    target=target,
                    station=self.station,
                    owner=self.owner,
                    created=_epoch(now),
                    heartbeat_at=now,
                )
            )
        return _epoch(now)

    def write(self, job_id: str, **values) -> None:
        """The owner's state of its job (status, progress, message, result, error, target)."""
        with self._session() as s, s.begin():
            now = db_now(s)
            row = s.get(JobRow, job_id)
            if row is None or row.owner != self.owner:
                return
            for k, v in values.items():
                setattr(row, k, jsonable(v) if k == "result" else v)
            row.heartbeat_at = now
            if row.status not in ACTIVE and row.finished is None:
                row.finished = _epoch(now)
            settle_targets(s, [row])

    def tick(self) -> list[tuple[str, str]]:
        """Renew the heartbeat of this process's active jobs; (job id, station) of each cancel asked for."""
        with self._session() as s, s.begin():
            now = db_now(s)
            mine = (JobRow.owner == self.owner, JobRow.status.in_(ACTIVE))
            s.execute(update(JobRow).where(*mine).values(heartbeat_at=now))
            return [
                (str(r[0]), str(r[1]))
                for r in s.execute(select(JobRow.id, JobRow.cancel_by).where(*mine, JobRow.cancel_by.is_not(None)))
            ]

    def _interrupt(self, s: Session, rows: Sequence[JobRow], now: datetime, why) -> int:
        for row in rows:
            row.status, row.error, row.finished = "interrupted", why(row), _epoch(now)
        settle_targets(s, rows)
        return len(rows)

    def startup(self) -> int:
        """Jobs this station's previous process left queued or running: interrupted (it is gone)."""
        with self._session() as s, s.begin():
            now = db_now(s)
            rows = s.scalars(
                select(JobRow).where(
                    JobRow.station == self.station, JobRow.owner != self.owner, JobRow.status.in_(ACTIVE)
                )
            ).all()
            return self._interrupt(
                s, rows, now, lambda r: f"station {r.station} restarted while the job was {r.status}"
            )

    def reap(self) -> int:
        """Any station's active jobs whose heartbeat is older than LEASE_S: interrupted."""
        with self._session() as s, s.begin():
            now = db_now(s)
            rows = [r for r in s.scalars(select(JobRow).where(JobRow.status.in_(ACTIVE))) if _stale(r, now)]
            return self._interrupt(
                s, rows, now, lambda r: f"station {r.station} stopped answering while the job was {r.status}"
            )

    def get(self, job_id: str) -> dict | None:
        with self._session() as s:
            row = s.get(JobRow, job_id)
            return None if row is None else row_dict(row, db_now(s))

    @staticmethod
    def _query(q: Select, kind: str | None, active: bool, now: datetime) -> Select:
        """`q` narrowed to jobs of `kind` (None: all) and, if `active`, to queued or running ones not stale."""
        if kind is not None:
            q = q.where(JobRow.kind == kind)
        if active:
            fresh = JobRow.heartbeat_at >= now - timedelta(seconds=LEASE_S)
            q = q.where(JobRow.status.in_(ACTIVE), JobRow.heartbeat_at.is_not(None), fresh)
        return q

    def list(self, kind: str | None = None, active: bool = False, limit: int = 50, offset: int = 0) -> list[dict]:
        """Newest first (ties by id: a stable order to page through); `active`: queued or running (and not stale)."""
        with self._session() as s:
            now = db_now(s)
            q = self._query(select(JobRow).order_by(JobRow.created.desc(), JobRow.id), kind, active, now)
            out = [row_dict(r, now) for r in s.scalars(q.limit(limit).offset(offset))]
        return [j for j in out if not active or j["status"] in ACTIVE]

    def count(self, kind: str | None = None, active: bool = False) -> int:
        """How many jobs `list` would page through (in SQL)."""
        with self._session() as s:
            return int(s.scalar(self._query(select(func.count(JobRow.id)), kind, active, db_now(s))) or 0)

    def request_cancel(self, job_id: str, by: str) -> dict | None:
        """Ask the owner of an active job to cancel it; a job whose station is gone is cancelled here."""
        with self._session() as s, s.begin():
            row = s.get(JobRow, job_id, with_for_update=True)
            if row is None:
                return None
            now = db_now(s)
            if row.status in ACTIVE and _stale(row, now):
                row.status, row.finished = "cancelled", _epoch(now)
                row.error = f"cancelled by the operator at station {by} (station {row.station} no longer answers)"
                settle_targets(s, [row])
            elif row.status in ACTIVE:
                row.cancel_by = by
            return row_dict(row, now)
