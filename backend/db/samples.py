"""The sample store: a trial's 1 kHz rows as chunked columnar blobs (docs/method.md §5, docs/contracts.md).

Each chunk (~250 samples = 250 ms) is one row of table `samples`, in CHANNELS order.  Writing:
backend/db/sample_writer.py (TrialWriter, write_trial(s), insert_trial); the chunk encoding:
backend/db/sample_codec.py.  Here the reading side: `read_trial` returns (N, C) float64 + metadata,
`read_samples` / `iter_sample_chunks` the rows, `iter_csv` / `trial_npz` the downloads.
"""

from __future__ import annotations

import io
import json
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session as OrmSession

from backend.db.engine import get_engine
from backend.db.models import (
    Protocol,
    SampleChunk,
    Subject,
    SubjectSession,
    Trial,
)
from backend.db.sample_codec import decode_chunk, decode_into
from device import contract

CHANNELS: list[tuple[str, str]] = list(contract.CHANNELS)
CHANNEL_NAMES = [n for n, _ in CHANNELS]
CHUNK_SAMPLES = contract.CHUNK_SAMPLES
CSV_BLOCK_SAMPLES = 10_000  # samples per piece of a streamed CSV download (~5 MB of text)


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


def _chunk_rows_of(database, trial_id: int) -> Sequence[Any]:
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


def download_metadata(database, trial_id: int) -> dict:
    """What a downloaded trial says about itself: trial, subject, task, session or cohort, status, source,
    times, samples and the units (SI; each channel's unit is in the header / `units`)."""
    meta = trial_metadata(database, trial_id)
    snap = meta["task_snapshot"] or {}
    protocol = None
    with OrmSession(get_engine(database)) as s:
        if meta["session_id"] is not None:
            protocol = s.scalar(
                select(Protocol.name)
                .join(SubjectSession, SubjectSession.protocol_id == Protocol.id)
                .where(SubjectSession.id == meta["session_id"])
            )
    iso = lambda d: d.isoformat(timespec="seconds") + "Z" if d is not None else None  # noqa: E731  (UTC)
    return {
        "trial": meta["trial_id"],
        "subject": meta["subject_code"],
        "task": snap.get("name"),
        "task_id": meta["task_id"],
        "task_kind": meta["task_kind"],
        "session": meta["session_id"],
        "protocol": protocol,
        "cohort": meta["cohort_id"],
        "status": meta["status"],
        "end_reason": (meta["params"] or {}).get("end_reason"),
        "source": meta["source"],
        "started_at": iso(meta["started_at"]),
        "ended_at": iso(meta["ended_at"]),
        "n_samples": meta["n_samples"],
        "sample_rate_hz": contract.FS,
        "units": "SI (m, s, N, N·m, rad); each column's unit is given with its name",
    }


def iter_csv(database, trial_id: int) -> Iterator[bytes]:
    """CSV text (UTF-8 bytes, what the response sends): "# key: value" lines of download_metadata, then the
    header "name [unit]" and one row per sample (csv_rows: float64 exact).  (numpy's loadtxt and pandas'
    read_csv(comment="#") skip the # lines.)"""
    meta = trial_metadata(database, trial_id)
    lines = [f"# {k}: {'' if v is None else v}\n" for k, v in download_metadata(database, trial_id).items()]
    yield ("".join(lines) + csv_header(meta["channels"]) + "\n").encode()  # one piece: one thread hop
    block: list[np.ndarray] = []  # ~10 s of rows per piece: few, large pieces for the streaming response
    for chunk in iter_sample_chunks(database, trial_id):
        block.append(chunk)
        if len(block) * CHUNK_SAMPLES >= CSV_BLOCK_SAMPLES:
            yield csv_rows(np.concatenate(block))
            block = []
    if block:
        yield csv_rows(np.concatenate(block))


def csv_rows(rows: np.ndarray) -> bytes:
    """(N, C) float64 as CSV lines (ASCII bytes), each value the shortest text that reads back to the same float64 (what
    repr gives; NaN as "nan").  orjson formats the numbers in C (Ryu) — ~8x numpy.savetxt's "%.17g" — and
    the JSON array's brackets become the line breaks; JSON has no NaN, so orjson's null is NaN here."""
    import orjson  # only a download needs it

    if len(rows) == 0:
        return b""
    if np.isinf(rows).any():  # JSON has no infinity either: such a chunk takes numpy's (slower) way
        buf = io.BytesIO()
        np.savetxt(buf, rows, fmt="%.17g", delimiter=",")
        return buf.getvalue()
    text = orjson.dumps(np.ascontiguousarray(rows, dtype=np.float64), option=orjson.OPT_SERIALIZE_NUMPY)
    text = text[2:-2].replace(b"],[", b"\n")
    if np.isnan(rows).any():
        text = text.replace(b"null", b"nan")
    return text + b"\n"


def trial_npz(database, trial_id: int) -> bytes:
    """An .npz with `samples` (N, C), `channels` and `units` (strings), `trial_id`, and `metadata`: the JSON
    text of download_metadata (subject, task, session, trial, units …; np.load needs no pickle for it)."""
    samples, meta = read_trial(database, trial_id)
    buf = io.BytesIO()
    np.savez(
        buf,
        samples=samples,
        channels=np.array([n for n, _ in meta["channels"]]),
        units=np.array([u for _, u in meta["channels"]]),
        trial_id=np.array(trial_id),
        metadata=np.array(json.dumps(download_metadata(database, trial_id))),
    )
    return buf.getvalue()
