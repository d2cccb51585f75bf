"""`aclab export`: a study folder of trial files (docs/interchange.md).

    <folder>/manifest.json      format, version, selection, protocol, and every file with its sha256, role
                                and (trial files) task, kind, status, source, recording times, dtype
    <folder>/manifest.schema.json  the manifest's JSON Schema (backend/interchange/manifest.py)
    <folder>/tasks.json         the tasks ([{id, kind, name, spec}], SI units)
    <folder>/subjects.json      the subjects ([{code, age_band, handedness}]: codes, never names or notes)
    <folder>/trials/trial-<id>.parquet   one trial file each (backend/interchange/trial_file.py)
    <folder>/bids/…             the same trials in a BIDS-Motion-style layout (backend/interchange/bids.py)

Trials still running are left out.  `study_zip` packs the same files into a zip (the API's download).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import io
import json
import zipfile
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.engine import get_engine
from backend.db.models import Protocol, Subject, SubjectSession, Task, Trial, TrialStatus
from backend.db.samples import read_samples
from backend.interchange import bids
from backend.interchange.manifest import MANIFEST_VERSION, STUDY_FORMAT, manifest_schema
from backend.interchange.trial_file import InterchangeError, trial_bytes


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
        q = select(Trial).where(Trial.status != TrialStatus.RUNNING).order_by(Trial.id)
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
        "subject_code": codes.get(t.subject_id) if t.subject_id is not None else None,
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


def _iso(t: datetime | None) -> str | None:
    return t.isoformat() if t is not None else None


def _trial_entry(t: Trial, code: str | None, task: Task | None) -> dict:
    """What the manifest tells of a trial file without opening it."""
    return {
        "role": "trial",
        "trial_id": t.id,
        "samples": t.n_samples,
        "subject_code": code,
        "task": {
            "id": t.task_id,
            "name": task.name if task else (t.task_snapshot or {}).get("name"),
            "kind": t.task_kind,
        },
        "kind": t.task_kind,
        "status": t.status,
        "source": t.source,
        "started_at": _iso(t.started_at),
        "ended_at": _iso(t.ended_at),
        "dtype": "float64",
    }


class _Bids:
    """The BIDS-Motion-style files of the study's trials (one run per trial, numbered per subject and task)."""

    def __init__(self):
        self.labels: dict[str, str] = {}
        self.runs: dict[tuple[str, str], int] = {}

    def trial_files(self, t: Trial, code: str | None, samples) -> list[tuple[str, bytes]]:
        sub = bids.label(code, self.labels)
        label = f"{t.task_kind}{t.task_id or 0}"
        task = {"kind": t.task_kind, "name": (t.task_snapshot or {}).get("name"), "label": label}
        run = self.runs[(sub, label)] = self.runs.get((sub, label), 0) + 1
        stem = "bids/" + bids.stem(sub, label, run)
        trial = {"id": t.id, "source": t.source, "status": t.status, "m": t.m, "q": t.q,
                 "started_at": _iso(t.started_at), "ended_at": _iso(t.ended_at)}  # fmt: skip
        return [
            (f"{stem}_motion.tsv", bids.motion_tsv(samples)),
            (f"{stem}_channels.tsv", bids.channels_tsv()),
            (f"{stem}_channels.json", bids.channels_json()),
            (f"{stem}_motion.json", bids.motion_json(task, trial, len(samples))),
        ]


def _version() -> str:
    try:
        return importlib.metadata.version("aclab")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def iter_study(database, **selection):
    """Yield (relative path, bytes) of every file of the study, the manifest last."""
    trials, proto = select_trials(database, **selection)
    files = []
    out = _Bids()

    def emit(path: str, data: bytes, role: str, **extra):
        files.append(_entry(path, data, role=role, **extra))
        return path, data

    with Session(get_engine(database)) as s:
        subj_ids = {t.subject_id for t in trials if t.subject_id is not None}
        subjects = s.scalars(select(Subject).where(Subject.id.in_(subj_ids)).order_by(Subject.code)).all()
        codes = {x.id: x.code for x in subjects}
        task_ids = proto.task_ids if proto is not None else sorted({t.task_id for t in trials if t.task_id})
        tasks = s.scalars(select(Task).where(Task.id.in_(task_ids))).all()
        by_id = {t.id: t for t in tasks}
        people = [{"code": x.code, "age_band": x.age_band, "handedness": x.handedness} for x in subjects]
        docs = {
            "tasks.json": [
                {"id": i, "kind": by_id[i].kind, "name": by_id[i].name, "spec": by_id[i].spec}
                for i in task_ids
                if i in by_id
            ],
            "subjects.json": people,
        }
        for path, doc in docs.items():
            yield emit(path, json.dumps(doc, indent=1).encode(), path.removesuffix(".json"))
        yield emit("manifest.schema.json", json.dumps(manifest_schema(), indent=1).encode(), "schema")
        for t in trials:
            samples = read_samples(database, t.id)
            code = codes.get(t.subject_id)
            data = trial_bytes(samples, _trial_meta(s, t, codes, proto))
            yield emit(f"trials/trial-{t.id:06d}.parquet", data, **_trial_entry(t, code, by_id.get(t.task_id)))
            for path, data in out.trial_files(t, code, samples):
                yield emit(path, data, "bids")
        name = f"aclab study ({', '.join(f'{k} {v}' for k, v in selection.items() if v is not None)})"
        extra = {**bids.participants(people, out.labels), **bids.dataset_files(name, _version())}
        for path, data in extra.items():
            yield emit(f"bids/{path}", data, "bids")
    manifest = {
        "format": STUDY_FORMAT,
        "format_version": MANIFEST_VERSION,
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
        (folder / path).parent.mkdir(parents=True, exist_ok=True)
        (folder / path).write_bytes(data)
    return json.loads((folder / "manifest.json").read_text())


def write_study_zip(out, **selection) -> None:
    """The study as a zip archive into the file object `out`: Parquet stored as it is (zstd-compressed
    already), the text files (BIDS TSVs, JSON) deflated."""
    database = selection.pop("database")
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as z:
        for path, data in iter_study(database, **selection):
            method = zipfile.ZIP_STORED if path.endswith(".parquet") else zipfile.ZIP_DEFLATED
            z.writestr(zipfile.ZipInfo(path, date_time=(1980, 1, 1, 0, 0, 0)), data, compress_type=method)


def study_zip(database, **selection) -> bytes:
    """The study as zip bytes (tests, small studies; the API streams write_study_zip from a spooled file)."""
    buf = io.BytesIO()
    write_study_zip(buf, database=database, **selection)
    return buf.getvalue()
