"""Writing trials into the sample store (docs/method.md §5, docs/contracts.md).

Each chunk (~250 samples = 250 ms) is one row of table `samples`, committed as it arrives, so a crash
loses at most the chunk not yet handed over; the trial's n_samples is updated in the same transaction.
`TrialWriter` is the device Recorder's sink (open → write_chunk → finish); it works from a server thread
or a worker process (pass the database URL: each process gets its own engine).  `write_trial` stores a
whole trial in one transaction, `write_trials` many (virtual cohorts), `insert_trial` one inside the
caller's transaction (the importer).  Chunks are encoded by backend/db/sample_codec.py.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import Engine, func, insert, select, update

from backend.db.engine import get_engine
from backend.db.models import (
    TRIAL_SOURCES,
    TRIAL_STATUSES,
    SampleChunk,
    Task,
    Trial,
    TrialStatus,
    WorkspaceSettings,
    utcnow,
)
from backend.db.sample_codec import DEFAULT_ENCODING, encode_chunk
from backend.db.samples import CHANNELS, CHUNK_SAMPLES


def _check_rows(arr: np.ndarray, c: int) -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != c:
        raise ValueError(f"samples: expected an array of shape (n, {c}), got {a.shape}")
    return a


def _task_snapshot(conn, task_id: int | None) -> dict:
    if task_id is None:
        raise ValueError("task_id: a trial needs a task (or an explicit task_snapshot)")
    row = conn.execute(select(Task.kind, Task.spec, Task.name).where(Task.id == task_id)).first()
    if row is None:
        raise ValueError(f"task_id: no task {task_id}")
    snap = {"kind": row.kind, "spec": row.spec, "name": row.name}
    ws = conn.execute(select(WorkspaceSettings).where(WorkspaceSettings.id == 1)).first()
    if ws is not None:
        snap["workspace"] = {
            k: getattr(ws, k) for k in ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max", "tau_max")
        }
    return snap


def _trial_values(conn, *, task_id, subject_id, session_id, source, params, task_snapshot, cohort_id, status) -> dict:
    if source not in TRIAL_SOURCES:
        raise ValueError(f"source: must be one of {', '.join(TRIAL_SOURCES)}")
    if status not in TRIAL_STATUSES:
        raise ValueError(f"status: must be one of {', '.join(TRIAL_STATUSES)}")
    snap = task_snapshot if task_snapshot is not None else _task_snapshot(conn, task_id)
    return dict(
        task_id=task_id,
        task_snapshot=snap,
        task_kind=str(snap.get("kind")),
        subject_id=subject_id,
        session_id=session_id,
        cohort_id=cohort_id,
        source=source,
        status=status,
        started_at=utcnow(),
        params=params or {},
        n_samples=0,
        channels=[list(ch) for ch in CHANNELS],
    )


class TrialWriter:
    """Incremental writer of one trial; usable as `Recorder(sink=writer)`.

    w = TrialWriter.open(db_url, task_id=3, subject_id=1, source="mouse")
    w.write_chunk(rows)            # (n, len(CHANNELS)) float64, committed at once
    w.finish("completed", m=1.0, q=0.0, dt_real=contract.T)
    """

    def __init__(self, engine: Engine, trial_id: int, encoding: str = DEFAULT_ENCODING):
        self.engine = engine
        self.trial_id = trial_id
        self.encoding = encoding
        self.n_samples = 0
        self.chunks = 0
        self.finished = False

    @classmethod
    def open(
        cls,
        database,
        *,
        task_id: int | None = None,
        source: str,
        subject_id: int | None = None,
        session_id: int | None = None,
        params: dict | None = None,
        task_snapshot: dict | None = None,
        cohort_id: int | None = None,
        encoding: str = DEFAULT_ENCODING,
        lease: tuple[str, object] | None = None,
    ) -> TrialWriter:
        """Insert the trial row (status "running"); `database` is a URL, an Engine or a Database;
        `lease` = (owner, until) of a live trial (backend/runner/store_link.py)."""
        engine = get_engine(database)
        with engine.begin() as conn:
            vals = _trial_values(
                conn,
                task_id=task_id,
                subject_id=subject_id,
                session_id=session_id,
                source=source,
                params=params,
                task_snapshot=task_snapshot,
                cohort_id=cohort_id,
                status=TrialStatus.RUNNING,
            )
            if lease is not None:
                vals.update(lease_owner=lease[0], lease_until=lease[1])
            trial_id = conn.execute(insert(Trial).values(**vals).returning(Trial.id)).scalar_one()
        return cls(engine, trial_id, encoding)

    def write_chunk(self, rows: np.ndarray) -> None:
        """Store one chunk and commit it (with the trial's new n_samples) in one transaction."""
        a = _check_rows(rows, len(CHANNELS))
        if len(a):
            self.write_encoded([(len(a), float(a[0, 0]), encode_chunk(a, self.encoding))])

    def write_encoded(self, chunks: list[tuple[int, float, bytes]]) -> None:
        """Store already encoded chunks [(samples, t of the first, blob)] in order, in one transaction with the
        trial's new n_samples (a writer catching up after the store was busy commits its backlog at once)."""
        if self.finished:
            raise RuntimeError(f"trial {self.trial_id}: already finished")
        if not chunks:
            return
        rows = [
            dict(trial_id=self.trial_id, chunk=self.chunks + k, n=n, t_first=t0, encoding=self.encoding, data=blob)
            for k, (n, t0, blob) in enumerate(chunks)
        ]
        n_new = self.n_samples + sum(c[0] for c in chunks)
        with self.engine.begin() as conn:
            conn.execute(insert(SampleChunk), rows)
            conn.execute(update(Trial).where(Trial.id == self.trial_id).values(n_samples=n_new))
        self.chunks += len(chunks)
        self.n_samples = n_new

    def resync(self) -> float | None:
        """Read back what the store holds of this trial (chunks, samples) after a write whose outcome is unknown
        (its commit may have landed before the connection broke); returns the newest stored chunk's t_first."""
        with self.engine.connect() as conn:
            row = conn.execute(
                select(
                    func.count(SampleChunk.id), func.coalesce(func.sum(SampleChunk.n), 0), func.max(SampleChunk.t_first)
                ).where(SampleChunk.trial_id == self.trial_id)
            ).one()
        self.chunks, self.n_samples = int(row[0]), int(row[1])
        return None if row[2] is None else float(row[2])

    __call__ = write_chunk

    def finish(
        self,
        status: str = "completed",
        m: float | None = None,
        q: float | None = None,
        dt_real: float | None = None,
        *,
        params: dict | None = None,
        quality: dict | None = None,
        end_reason: str | None = None,
    ) -> None:
        """End the trial and clear its lease; `end_reason` is added to its params (why it did not complete); `quality` = its input-quality record (flagged when the record has
        flags).  The status is set only while the store still says "running": a trial the store already ended
        (its lease expired and another station marked it interrupted) keeps that status — the store decides."""
        if status not in TRIAL_STATUSES or status == TrialStatus.RUNNING:
            raise ValueError("status: must be completed, interrupted or aborted")
        vals: dict[str, Any] = {
            k: v for k, v in dict(m=m, q=q, dt_real=dt_real).items() if v is not None
        }  # a late end adds
        vals.update(lease_owner=None, lease_until=None)  # figures, never erases them
        if params is not None:
            vals["params"] = params
        if quality is not None:
            vals.update(quality=quality, flagged=bool(quality.get("flags")))
        mine = (Trial.id == self.trial_id) & (Trial.status == TrialStatus.RUNNING)
        with self.engine.begin() as conn:
            if end_reason is not None:
                now = (
                    params
                    if params is not None
                    else conn.execute(select(Trial.params).where(Trial.id == self.trial_id)).scalar()
                )
                vals["params"] = {**(now or {}), "end_reason": end_reason}
            ended = conn.execute(update(Trial).where(mine).values(status=status, ended_at=utcnow(), **vals)).rowcount
            if not ended:
                conn.execute(update(Trial).where(Trial.id == self.trial_id).values(**vals))
        self.finished = True

    def __enter__(self) -> TrialWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self.finished:
            self.finish(TrialStatus.ABORTED if exc_type is not None else TrialStatus.COMPLETED)


@dataclass(frozen=True)
class EncodedSamples:
    """A whole trial's samples cut into chunks and encoded (`encode_samples`): what a worker process hands
    the writer instead of the raw array (a virtual cohort's workers encode, the parent only inserts)."""

    n: int
    chunks: tuple[tuple[int, float, bytes], ...]  # (samples, t of the first, blob) per chunk
    encoding: str
    chunk_samples: int


def encode_samples(samples, chunk_samples: int = CHUNK_SAMPLES, encoding: str = DEFAULT_ENCODING) -> EncodedSamples:
    """Cut (n, C) samples into chunks of `chunk_samples` and encode each (backend/db/sample_codec.py)."""
    a = _check_rows(samples, len(CHANNELS))
    parts = (a[i : i + chunk_samples] for i in range(0, len(a), chunk_samples))
    return EncodedSamples(
        len(a), tuple((len(p), float(p[0, 0]), encode_chunk(p, encoding)) for p in parts), encoding, chunk_samples
    )


def _chunk_rows(trial_id: int, enc: EncodedSamples) -> list[dict]:
    return [
        dict(trial_id=trial_id, chunk=k, n=n, t_first=t0, encoding=enc.encoding, data=blob)
        for k, (n, t0, blob) in enumerate(enc.chunks)
    ]


def write_trial(
    database,
    samples: np.ndarray,
    *,
    task_id: int | None = None,
    source: str = "virtual",
    status: str = "completed",
    subject_id: int | None = None,
    session_id: int | None = None,
    params: dict | None = None,
    task_snapshot: dict | None = None,
    cohort_id: int | None = None,
    m: float | None = None,
    q: float | None = None,
    dt_real: float | None = None,
    chunk_samples: int = CHUNK_SAMPLES,
    encoding: str = DEFAULT_ENCODING,
) -> int:
    """Store a whole trial (row + chunks) in one transaction; returns its id."""
    return write_trials(
        database,
        [
            dict(
                samples=samples,
                task_id=task_id,
                source=source,
                status=status,
                subject_id=subject_id,
                session_id=session_id,
                params=params,
                task_snapshot=task_snapshot,
                cohort_id=cohort_id,
                m=m,
                q=q,
                dt_real=dt_real,
            )
        ],
        chunk_samples,
        encoding,
    )[0]


def write_trials(
    database, trials: Iterable[dict], chunk_samples: int = CHUNK_SAMPLES, encoding: str = DEFAULT_ENCODING
) -> list[int]:
    """Store many whole trials (dicts of write_trial's keywords) in one transaction (a virtual cohort)."""
    snapshots: dict[int, dict] = {}
    with get_engine(database).begin() as conn:
        return [
            insert_trial(conn, chunk_samples=chunk_samples, encoding=encoding, snapshots=snapshots, **t) for t in trials
        ]


def insert_trial(
    conn,
    samples: np.ndarray,
    *,
    chunk_samples: int = CHUNK_SAMPLES,
    encoding: str = DEFAULT_ENCODING,
    snapshots: dict[int, dict] | None = None,
    **t,
) -> int:
    """Insert one whole trial (row + chunks) on an open connection, inside the caller's transaction (so an
    importer can create its subject in the same one); keywords as write_trial (plus `started_at`/`ended_at`:
    the recording times of an imported trial); returns the trial id.
    `samples` is an (n, C) array or an EncodedSamples made with the same chunk size and encoding."""
    if isinstance(samples, EncodedSamples):
        if (samples.encoding, samples.chunk_samples) != (encoding, chunk_samples):
            raise ValueError(
                f"samples: encoded as {samples.encoding!r} in chunks of {samples.chunk_samples}, "
                f"the writer stores {encoding!r} in chunks of {chunk_samples}"
            )
        enc: EncodedSamples = samples
    else:
        enc = encode_samples(samples, chunk_samples, encoding)
    m, q, dt_real = t.pop("m", None), t.pop("q", None), t.pop("dt_real", None)
    recorded = (t.pop("started_at", None), t.pop("ended_at", None))  # an import's original recording times
    tid = t.get("task_id")
    if t.get("task_snapshot") is None and tid is not None:
        snapshots = {} if snapshots is None else snapshots
        if tid not in snapshots:
            snapshots[tid] = _task_snapshot(conn, tid)
        t["task_snapshot"] = snapshots[tid]
    vals = _trial_values(
        conn,
        **{k: t.get(k) for k in ("task_id", "subject_id", "session_id", "params", "task_snapshot", "cohort_id")},
        source=t.get("source", "virtual"),
        status=t.get("status", "completed"),
    )
    vals.update(n_samples=enc.n, ended_at=utcnow(), m=m, q=q, dt_real=dt_real)
    if any(v is not None for v in recorded):
        vals.update(started_at=recorded[0] or vals["started_at"], ended_at=recorded[1])
    trial_id = conn.execute(insert(Trial).values(**vals).returning(Trial.id)).scalar_one()
    rows = _chunk_rows(trial_id, enc)
    if rows:
        conn.execute(insert(SampleChunk), rows)
    return trial_id
