"""What the trial runner reads from and writes to the store (backend/db): the session with its protocol,
the workspace, the checkpoint, and one TrialWriter per trial.

Checkpoint (sessions.position, JSON), written at trial boundaries only:
    {"next_index": k, "completed": [trial ids], "interrupted": [trial ids], "rest_s": float}
`next_index` is the first protocol item without a completed trial; a restart resumes there.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from sqlalchemy import select

from backend.db.models import Protocol, Subject, SubjectSession, Task, WorkspaceSettings
from backend.db.samples import TrialWriter
from device.workspace import DEFAULT_WORKSPACE, Workspace


@dataclass
class ProtocolItem:
    task_id: int
    kind: str            # "path" | "target"
    name: str
    spec: dict


@dataclass
class SessionRecord:
    id: int
    token: str
    status: str
    subject_id: int
    subject_code: str
    protocol_id: int
    protocol_name: str
    items: list[ProtocolItem]
    checkpoint: dict = field(default_factory=dict)


def load_session(db, session_id: int) -> SessionRecord | None:
    with db.session() as s:
        sess = s.get(SubjectSession, session_id)
        if sess is None:
            return None
        subj = s.get(Subject, sess.subject_id)
        proto = s.get(Protocol, sess.protocol_id)
        tasks = {t.id: t for t in s.scalars(select(Task).where(Task.id.in_(proto.task_ids)))}
        items = [ProtocolItem(tid, tasks[tid].kind, tasks[tid].name, dict(tasks[tid].spec)) for tid in proto.task_ids]
        return SessionRecord(sess.id, sess.token, sess.status, sess.subject_id, subj.code if subj else "?",
                             proto.id, proto.name, items, dict(sess.position or {}))


def session_id_for_token(db, token: str) -> int | None:
    with db.session() as s:
        return s.scalar(select(SubjectSession.id).where(SubjectSession.token == token))


def load_workspace(db) -> Workspace:
    with db.session() as s:
        row = s.get(WorkspaceSettings, 1)
        if row is None:
            return DEFAULT_WORKSPACE
        return Workspace(row.x_min, row.x_max, row.y_min, row.y_max, row.z_min, row.z_max, tuple(row.tau_max))


def save_checkpoint(db, session_id: int, checkpoint: dict, status: str | None = None) -> None:
    with db.session() as s, s.begin():
        sess = s.get(SubjectSession, session_id)
        sess.position = dict(checkpoint)
        if status is not None:
            sess.status = status


def database_url(db) -> str:
    """The store's URL, for a servo process that opens its own engine."""
    return db.engine.url.render_as_string(hide_password=False)


def open_trial(db, rec: SessionRecord, item: ProtocolItem, start_end: int | None) -> TrialWriter:
    params = {"protocol_index": rec.items.index(item), "start_end": start_end, "input": "mouse"}
    return TrialWriter.open(db.engine, task_id=item.task_id, source="mouse", subject_id=rec.subject_id,
                            session_id=rec.id, params=params)
