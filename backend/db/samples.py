"""The sample store: a trial's 1 kHz rows as chunked columnar blobs (docs/method.md §5, docs/contracts.md).

Each chunk (~250 samples = 250 ms) is one row of table `samples`, committed as it arrives, so a crash
loses at most the chunk not yet handed over; the trial's n_samples is updated in the same transaction.
Encoding (column `encoding`, so other encodings stay readable), chosen with bench/bench_store.py:
  "f64-shuffle-zstd3" (default): the chunk transposed to channel-major float64, its bytes shuffled (byte k
  of every value together, HDF5/Blosc's shuffle filter) and compressed by zstandard level 3.  Lossless
  (bitwise round-trip); ≈ 4.9 MB per trial-minute on a simulated-Omni trial (6.4 on the synthetic bench
  trial) against 15.8 MB raw; zstd decodes ~5x faster than zlib at the same size.  "f32-shuffle-zstd3"
  (times kept float64) halves the size again at float32 precision (rel. 6e-8) — available to callers
  (`encoding=`) but not the default: the analysis should see exactly what the servo loop computed.
  Also readable: "f64", "f64-shuffle", "f64-zlib1", "f64-shuffle-zlib1", "f32…" variants.
  Hand-written (numba): only the byte shuffle/unshuffle loops — numpy's strided byte transpose is ~30x
  slower and no library of the stack offers the filter (Blosc would).
`TrialWriter` is the device Recorder's sink (open → write_chunk → finish); it works from a server thread
or a worker process (pass the database URL: each process gets its own engine).  `write_trial` stores a
whole trial in one transaction (virtual cohorts).  `read_trial` returns (N, C) float64 + metadata.
"""

from __future__ import annotations

import io
import threading
import zlib
from collections.abc import Iterable, Iterator

import numba
import numpy as np
import zstandard
from sqlalchemy import Engine, insert, select, update
from sqlalchemy.orm import Session as OrmSession

from backend.db.engine import get_engine
from backend.db.models import (
    TRIAL_SOURCES,
    TRIAL_STATUSES,
    SampleChunk,
    Subject,
    Task,
    Trial,
    WorkspaceSettings,
    utcnow,
)
from device import contract

CHANNELS: list[tuple[str, str]] = list(contract.CHANNELS)
CHANNEL_NAMES = [n for n, _ in CHANNELS]
CHUNK_SAMPLES = contract.CHUNK_SAMPLES
DEFAULT_ENCODING = "f64-shuffle-zstd3"
N_TIME = 2  # t_sim, t_cpu: always float64


# ---------------------------------------------------------------- encoding
_LOCAL = threading.local()  # zstd (de)compressor objects are not thread-safe: one set per thread


def _codec(encoding: str) -> tuple[str, bool, str | None]:
    """ "f64-shuffle-zstd3" → ("f64", True, "zstd3"): precision, byte shuffle, compressor."""
    parts = encoding.split("-")
    prec, shuffle = parts[0], "shuffle" in parts[1:]
    comp = next((p for p in parts[1:] if p != "shuffle"), None)
    if prec not in ("f64", "f32") or comp not in (None, "zlib1", "zstd1", "zstd3") or len(parts) > 3:
        raise ValueError(f"encoding: unknown sample encoding {encoding!r}")
    return prec, shuffle, comp


def _compress(raw: bytes, comp: str | None) -> bytes:
    if comp is None:
        return raw
    if comp == "zlib1":
        return zlib.compress(raw, 1)
    cache = _LOCAL.__dict__.setdefault("c", {})
    if comp not in cache:
        cache[comp] = zstandard.ZstdCompressor(level=int(comp[4:]))
    return cache[comp].compress(raw)


def _decompress(blob: bytes, comp: str | None) -> bytes:
    if comp is None:
        return blob
    if comp == "zlib1":
        return zlib.decompress(blob)
    if not hasattr(_LOCAL, "d"):
        _LOCAL.d = zstandard.ZstdDecompressor()
    return _LOCAL.d.decompress(blob)


# The byte size is a literal so that numba unrolls the inner loop (0.5 ms per 60 s trial instead of 40).
@numba.njit(cache=True, nogil=True)
def _shuffle8(src, dst):
    n = src.size // 8
    for j in range(n):
        for k in range(8):
            dst[k * n + j] = src[j * 8 + k]


@numba.njit(cache=True, nogil=True)
def _unshuffle8(src, dst):
    n = src.size // 8
    for j in range(n):
        for k in range(8):
            dst[j * 8 + k] = src[k * n + j]


def _pack(cols: np.ndarray, shuffle: bool) -> bytes:
    raw = np.ascontiguousarray(cols).view(np.uint8).ravel()
    if not shuffle:
        return raw.tobytes()
    if cols.itemsize != 8:  # float32 variant: numpy's strided transpose is fast enough there
        return np.ascontiguousarray(raw.reshape(-1, cols.itemsize).T).tobytes()
    out = np.empty_like(raw)
    _shuffle8(raw, out)
    return out.tobytes()


def _unpack(raw: np.ndarray, dtype: str, shuffle: bool) -> np.ndarray:
    size = np.dtype(dtype).itemsize
    if not shuffle:
        return raw.view(dtype)
    if size != 8:
        return np.ascontiguousarray(raw.reshape(size, -1).T).view(dtype).ravel()
    out = np.empty(raw.size, dtype=np.uint8)
    _unshuffle8(raw, out)
    return out.view(dtype)


def encode_chunk(arr: np.ndarray, encoding: str = DEFAULT_ENCODING) -> bytes:
    """(n, C) float64 → blob: channel-major; "f32" keeps the two time channels float64."""
    prec, shuffle, comp = _codec(encoding)
    cols = np.ascontiguousarray(np.asarray(arr, dtype="<f8").T)
    if prec == "f64":
        raw = _pack(cols, shuffle)
    else:
        raw = _pack(np.ascontiguousarray(cols[:N_TIME]), shuffle) + _pack(cols[N_TIME:].astype("<f4"), shuffle)
    return _compress(raw, comp)


def decode_into(out: np.ndarray, blob: bytes, encoding: str) -> None:
    """Decode a chunk into `out`, a channel-major (C, n) float64 slice."""
    prec, shuffle, comp = _codec(encoding)
    raw = np.frombuffer(_decompress(blob, comp), dtype=np.uint8)
    c, n = out.shape
    if prec == "f64":
        out[:] = _unpack(raw, "<f8", shuffle).reshape(c, n)
    else:
        k = N_TIME * n * 8
        out[:N_TIME] = _unpack(raw[:k], "<f8", shuffle).reshape(N_TIME, n)
        out[N_TIME:] = _unpack(raw[k:], "<f4", shuffle).reshape(c - N_TIME, n)


def decode_chunk(blob: bytes, n: int, c: int, encoding: str) -> np.ndarray:
    """blob → (n, c) float64 (a transposed view of a channel-major buffer)."""
    out = np.empty((c, n))
    decode_into(out, blob, encoding)
    return out.T


def _check_rows(arr: np.ndarray, c: int) -> np.ndarray:
    a = np.asarray(arr, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != c:
        raise ValueError(f"samples: expected an array of shape (n, {c}), got {a.shape}")
    return a


# ---------------------------------------------------------------- writing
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
                status="running",
            )
            if lease is not None:
                vals.update(lease_owner=lease[0], lease_until=lease[1])
            trial_id = conn.execute(insert(Trial).values(**vals).returning(Trial.id)).scalar_one()
        return cls(engine, trial_id, encoding)

    def write_chunk(self, rows: np.ndarray) -> None:
        """Store one chunk and commit it (with the trial's new n_samples) in one transaction."""
        if self.finished:
            raise RuntimeError(f"trial {self.trial_id}: already finished")
        a = _check_rows(rows, len(CHANNELS))
        if len(a) == 0:
            return
        with self.engine.begin() as conn:
            conn.execute(
                insert(SampleChunk).values(
                    trial_id=self.trial_id,
                    chunk=self.chunks,
                    n=len(a),
                    t_first=float(a[0, 0]),
                    encoding=self.encoding,
                    data=encode_chunk(a, self.encoding),
                )
            )
            conn.execute(update(Trial).where(Trial.id == self.trial_id).values(n_samples=self.n_samples + len(a)))
        self.chunks += 1
        self.n_samples += len(a)

    __call__ = write_chunk

    def finish(
        self,
        status: str = "completed",
        m: float | None = None,
        q: float | None = None,
        dt_real: float | None = None,
        params: dict | None = None,
        quality: dict | None = None,
    ) -> None:
        """End the trial; `quality` = its input-quality record (flagged when the record has flags)."""
        if status not in TRIAL_STATUSES or status == "running":
            raise ValueError("status: must be completed, interrupted or aborted")
        vals = dict(status=status, ended_at=utcnow(), m=m, q=q, dt_real=dt_real)
        if params is not None:
            vals["params"] = params
        if quality is not None:
            vals.update(quality=quality, flagged=bool(quality.get("flags")))
        with self.engine.begin() as conn:
            conn.execute(update(Trial).where(Trial.id == self.trial_id).values(**vals))
        self.finished = True

    def __enter__(self) -> TrialWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self.finished:
            self.finish("aborted" if exc_type is not None else "completed")


def _chunk_rows(trial_id: int, a: np.ndarray, chunk_samples: int, encoding: str) -> list[dict]:
    return [
        dict(
            trial_id=trial_id,
            chunk=k,
            n=len(part),
            t_first=float(part[0, 0]),
            encoding=encoding,
            data=encode_chunk(part, encoding),
        )
        for k, part in enumerate(a[i : i + chunk_samples] for i in range(0, len(a), chunk_samples))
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
    importer can create its subject in the same one); keywords as write_trial; returns the trial id."""
    a = _check_rows(samples, len(CHANNELS))
    m, q, dt_real = t.pop("m", None), t.pop("q", None), t.pop("dt_real", None)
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
    vals.update(n_samples=len(a), ended_at=utcnow(), m=m, q=q, dt_real=dt_real)
    trial_id = conn.execute(insert(Trial).values(**vals).returning(Trial.id)).scalar_one()
    rows = _chunk_rows(trial_id, a, chunk_samples, encoding)
    if rows:
        conn.execute(insert(SampleChunk), rows)
    return trial_id


# ---------------------------------------------------------------- reading
def read_samples(database, trial_id: int) -> np.ndarray:
    """All committed samples of a trial, (N, C) float64 in CHANNELS order (a transposed view of one
    channel-major buffer: each channel column is contiguous)."""
    rows = _chunk_rows_of(database, trial_id)
    out = np.empty((len(CHANNELS), sum(r[0] for r in rows)))
    s = 0
    for n, enc, data in rows:
        decode_into(out[:, s : s + n], data, enc)
        s += n
    return out.T


def _chunk_rows_of(database, trial_id: int) -> list:
    with get_engine(database).connect() as conn:
        return conn.execute(
            select(SampleChunk.n, SampleChunk.encoding, SampleChunk.data)
            .where(SampleChunk.trial_id == trial_id)
            .order_by(SampleChunk.chunk)
        ).all()


def iter_sample_chunks(database, trial_id: int) -> Iterator[np.ndarray]:
    c = len(CHANNELS)
    for n, enc, data in _chunk_rows_of(database, trial_id):
        yield decode_chunk(data, n, c, enc)


def trial_metadata(database, trial_id: int) -> dict:
    """The contract's metadata dict: trial id, task kind/spec, subject code, source, status, m, q, ..."""
    with OrmSession(get_engine(database)) as s:
        row = s.execute(
            select(Trial, Subject.code).outerjoin(Subject, Subject.id == Trial.subject_id).where(Trial.id == trial_id)
        ).first()
    if row is None:
        raise KeyError(f"trial_id: no trial {trial_id}")
    t, code = row
    return {
        "trial_id": t.id,
        "task_id": t.task_id,
        "task_kind": t.task_snapshot.get("kind"),
        "task_spec": t.task_snapshot.get("spec"),
        "task_snapshot": t.task_snapshot,
        "subject_id": t.subject_id,
        "subject_code": code,
        "session_id": t.session_id,
        "cohort_id": t.cohort_id,
        "source": t.source,
        "status": t.status,
        "started_at": t.started_at,
        "ended_at": t.ended_at,
        "m": t.m,
        "q": t.q,
        "dt_real": t.dt_real,
        "params": t.params,
        "n_samples": t.n_samples,
        "channels": [tuple(ch) for ch in t.channels],
    }


def read_trial(database, trial_id: int) -> tuple[np.ndarray, dict]:
    """(samples (N, C), metadata) of one trial."""
    meta = trial_metadata(database, trial_id)
    return read_samples(database, trial_id), meta


def csv_header(channels: list[tuple[str, str]] | None = None) -> str:
    return ",".join(f"{n} [{u}]" for n, u in (channels or CHANNELS))


def iter_csv(database, trial_id: int) -> Iterator[str]:
    """CSV text, header "name [unit]", one row per sample; %.17g keeps float64 exact."""
    meta = trial_metadata(database, trial_id)
    yield csv_header(meta["channels"]) + "\n"
    for chunk in iter_sample_chunks(database, trial_id):
        buf = io.StringIO()
        np.savetxt(buf, chunk, fmt="%.17g", delimiter=",")
        yield buf.getvalue()


def trial_npz(database, trial_id: int) -> bytes:
    """An .npz with `samples` (N, C), `channels` and `units` (strings)."""
    samples, meta = read_trial(database, trial_id)
    buf = io.BytesIO()
    np.savez(
        buf,
        samples=samples,
        channels=np.array([n for n, _ in meta["channels"]]),
        units=np.array([u for _, u in meta["channels"]]),
        trial_id=np.array(trial_id),
    )
    return buf.getvalue()
