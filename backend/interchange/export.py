"""`aclab export`: a study folder of trial files (docs/interchange.md).

    <folder>/manifest.json      format, version, selection, protocol, and every file with its sha256
    <folder>/tasks.json         the tasks ([{id, kind, name, spec}], SI units)
    <folder>/subjects.json      the subjects ([{code, age_band, handedness}]: codes, never names or notes)
    <folder>/trials/trial-<id>.parquet   one trial file each (backend/interchange/trial_file.py)

Trials still running are left out.  `study_zip` packs the same files into a zip (the API's download).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.engine import get_engine
from backend.db.models import Protocol, Subject, SubjectSession, Task, Trial
from backend.db.samples import read_samples
from backend.interchange.manifest import STUDY_FORMAT
from backend.interchange.trial_file import FORMAT_VERSION, InterchangeError, trial_bytes


def _protocol(s: Session, protocol: int | str) -> Protocol:
    p = (
        s.get(Protocol, int(protocol))
        if isinstance(protocol, int) or str(protocol).isdigit()
        else s.scalar(select(Protocol).where(Protocol.name == protocol))
    )
    if p is None:
        raise InterchangeError("export", f"no protocol {protocol!r}", "protocol")
    return p


def select_trials(
    database, *, protocol: int | str | None = None, cohort: int | None = None, trial_ids: list[int] | None = None
) -> tuple[list[Trial], Protocol | None]:
    """The finished trials of a protocol's tasks, of a cohort, or by id (exactly one selection)."""
    if sum(v is not None for v in (protocol, cohort, trial_ids)) != 1:
        raise InterchangeError("export", "give exactly one of protocol, cohort, trial ids", "selection")
    with Session(get_engine(database)) as s:
        q = select(Trial).where(Trial.status != "running").order_by(Trial.id)
        proto = None
        if protocol is not None:
            proto = _protocol(s, protocol)
            q = q.where(Trial.task_id.in_(proto.task_ids))
        elif cohort is not None:
            q = q.where(Trial.cohort_id == int(cohort))
        else:
            q = q.where(Trial.id.in_([int(i) for i in trial_ids or []]))
        trials = list(s.scalars(q).all())
        if trial_ids is not None:
            missing = sorted(set(int(i) for i in trial_ids) - {t.id for t in trials})
            if missing:
                raise InterchangeError("export", f"no finished trial {missing[0]}", "trial_ids")
        if not trials:
            raise InterchangeError("export", "the selection has no finished trial", "selection")
        if proto is not None:
            s.expunge(proto)
        return trials, proto


def _trial_meta(s: Session, t: Trial, codes: dict[int, str], proto: Protocol | None) -> dict:
    p = proto
    if p is None and t.session_id is not None:
        sess = s.get(SubjectSession, t.session_id)
        p = s.get(Protocol, sess.protocol_id) if sess is not None else None
    protocol = None
    if p is not None:
        ids = p.task_ids
        protocol = {"name": p.name, "position": ids.index(t.task_id) if t.task_id in ids else None}
    return {
        "channels": t.channels,
        "task": t.task_snapshot,
        "subject_code": codes.get(t.subject_id),
        "protocol": protocol,
        "trial": {
            "id": t.id,
            "source": t.source,
            "status": t.status,
            "m": t.m,
            "q": t.q,
            "dt_real": t.dt_real,
            "params": t.params,
            "started_at": t.started_at,
            "ended_at": t.ended_at,
        },
    }


def iter_study(database, **selection):
    """Yield (relative path, bytes) of every file of the study, the manifest last."""
    trials, proto = select_trials(database, **selection)
    files = []
    with Session(get_engine(database)) as s:
        subj_ids = {t.subject_id for t in trials if t.subject_id is not None}
        subjects = s.scalars(select(Subject).where(Subject.id.in_(subj_ids)).order_by(Subject.code)).all()
        codes = {x.id: x.code for x in subjects}
        task_ids = proto.task_ids if proto is not None else sorted({t.task_id for t in trials if t.task_id})
        tasks = s.scalars(select(Task).where(Task.id.in_(task_ids))).all()
        by_id = {t.id: t for t in tasks}
        docs = {
            "tasks.json": [
                {"id": i, "kind": by_id[i].kind, "name": by_id[i].name, "spec": by_id[i].spec}
                for i in task_ids
                if i in by_id
            ],
            "subjects.json": [{"code": x.code, "age_band": x.age_band, "handedness": x.handedness} for x in subjects],
        }
        for path, doc in docs.items():
            data = json.dumps(doc, indent=1).encode()
            files.append(_entry(path, data))
            yield path, data
        for t in trials:
            path = f"trials/trial-{t.id:06d}.parquet"
            data = trial_bytes(read_samples(database, t.id), _trial_meta(s, t, codes, proto))
            files.append(_entry(path, data, trial_id=t.id, samples=t.n_samples, subject_code=codes.get(t.subject_id)))
            yield path, data
    manifest = {
        "format": STUDY_FORMAT,
        "format_version": FORMAT_VERSION,
        "created_at": datetime.now(UTC).isoformat(),
        "selection": {k: v for k, v in selection.items() if v is not None},
        "protocol": proto.name if proto is not None else None,
        "n_trials": len(trials),
        "files": files,
    }
    yield "manifest.json", json.dumps(manifest, indent=1).encode()


def _entry(path: str, data: bytes, **extra) -> dict:
    return {"path": path, "sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data), **extra}


def export_study(database, folder: Path, **selection) -> dict:
    """Write the study folder; returns the manifest.  The folder must be new or empty."""
    folder = Path(folder)
    if folder.exists() and any(folder.iterdir()):
        raise InterchangeError(str(folder), "folder exists and is not empty", "out")
    (folder / "trials").mkdir(parents=True, exist_ok=True)
    for path, data in iter_study(database, **selection):
        (folder / path).write_bytes(data)
    return json.loads((folder / "manifest.json").read_text())


def study_zip(database, **selection) -> bytes:
    """The study as a zip archive (stored uncompressed: the trial files are zstd-compressed already)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        for path, data in iter_study(database, **selection):
            z.writestr(path, data)
    return buf.getvalue()
