"""What the trial runner reads from and writes to the store (backend/db): the session with its protocol,
the workspace, the checkpoint, and one TrialWriter per trial.

Leases (docs in backend/db/models.py Trial, docs/recording.md): `open_trial` inserts the trial row with this
server's lease; `renew_leases` extends it while the trial runs and says which trials the store still
gives this server; `reap_expired` ends trials whose lease ran out (their server is gone).  Every lease time
is the database's (backend/db/clock.py db_now), never this station's clock.  The unique partial index on
(session_id) of running trials refuses a second live trial of a session, on this server or another one
(→ LiveTrialConflict).  The session's status is the store's: `open_trial` refuses a trial in a session the
store says is no longer running (→ SessionEnded), `session_statuses` is what housekeeping compares the
live sessions with, `end_session` changes the status without touching the checkpoint (a station that is
not running the session never writes its stale one), `running_elsewhere` names another station's live
trial of a session.

Checkpoint (sessions.position, JSON), written at trial boundaries only:
    {"next_index": k, "completed": [trial ids], "interrupted": [trial ids], "rest_s": float}
`next_index` is the first protocol item without a completed trial; a restart resumes there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError

from backend.db.bootstrap import mark_interrupted
from backend.db.clock import db_now
from backend.db.models import (
    ENDED_SESSION_STATUSES,
    Protocol,
    SessionStatus,
    Subject,
    SubjectSession,
    Task,
    Trial,
    TrialSource,
    TrialStatus,
    WorkspaceSettings,
)
from backend.db.sample_writer import TrialWriter
from backend.runner import blocks
from backend.runner.adaptive_link import trial_params
from device.contract import TaskKind
from device.tasks import TaskSpec
from device.workspace import DEFAULT_WORKSPACE, Workspace


@dataclass
class ProtocolItem:
    task_id: int
    name: str
    spec: TaskSpec  # the task row's settings, read through device/tasks' rules (Task.task_spec)
    adaptive: dict | None = None  # the attached live recognition (backend/runner/adaptive_link.py), if any
    position: int = 0  # its position in the protocol
    block: str | None = None  # "fixed" | "adaptive" in a counterbalanced session (backend/runner/blocks.py)

    @property
    def kind(self) -> TaskKind:
        return self.spec.kind


@dataclass
class SessionRecord:
    id: int
    token: str
    status: str
    subject_id: int
    subject_code: str
    protocol_id: int
    protocol_name: str
    items: list[ProtocolItem]  # the session's run: the protocol's items, or both blocks of them
    checkpoint: dict = field(default_factory=dict)
    last_trial: dict | None = None  # the session's newest trial (what the console shows last)
    block_order: str | None = None  # models.block_orders ORDERS; None: the protocol's items once


def load_session(db, session_id: int) -> SessionRecord | None:
    with db.session() as s:
        sess = s.get(SubjectSession, session_id)
        if sess is None:
            return None
        subj = s.get(Subject, sess.subject_id)
        proto = s.get(Protocol, sess.protocol_id)
        tasks = {t.id: t for t in s.scalars(select(Task).where(Task.id.in_(proto.task_ids)))}
        items = [
            ProtocolItem(it.task_id, tasks[it.task_id].name, tasks[it.task_id].task_spec, it.adaptive, position=i)
            for i, it in enumerate(proto.items)
        ]
        last = s.scalar(select(Trial).where(Trial.session_id == sess.id).order_by(Trial.id.desc()).limit(1))
        return SessionRecord(
            sess.id,
            sess.token,
            sess.status,
            sess.subject_id,
            subj.code if subj else "?",
            proto.id,
            proto.name,
            blocks.sequence(items, sess.block_order),
            dict(sess.position or {}),
            _trial_summary(last) if last is not None else None,
            sess.block_order,
        )


def refresh_adaptive(db, rec: SessionRecord) -> None:
    """Re-read the items' adaptive settings (the operator may attach or clear one while the session is live);
    the items of a fixed block stay without one."""
    with db.session() as s:
        proto = s.get(Protocol, rec.protocol_id)
        settings = [it.adaptive for it in proto.items] if proto is not None else []
    for item in rec.items:
        if item.position < len(settings):
            item.adaptive = None if item.block == "fixed" else settings[item.position]


def _trial_summary(t: Trial) -> dict:
    figures = {k: v for k, v in (("m", t.m), ("q", t.q), ("dt_real", t.dt_real)) if v is not None}
    loop = (t.quality or {}).get("loop") or {}
    figures.update({k: float(v) for k, v in loop.items() if isinstance(v, (int, float))})
    return {
        "id": t.id,
        "status": t.status,
        "n_samples": t.n_samples,
        "figures": figures,
        "write_error": None,
        "reason": (t.params or {}).get("end_reason"),
        "quality": t.quality,
    }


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


class LiveTrialConflict(RuntimeError):
    """The session already has a live trial (this server's or another's)."""


class SessionEnded(RuntimeError):
    """The store says the session is no longer running (aborted, revoked or completed, maybe elsewhere)."""

    def __init__(self, session_id: int, status: str):
        self.status = status
        super().__init__(f"session {session_id} is {status} in the store (maybe at another station): no new trial")


ENDED_STATUSES = ENDED_SESSION_STATUSES  # backend/db/models.py SessionStatus


def session_statuses(db, session_ids: list[int]) -> dict[int, str]:
    """The store's status of each session (a session deleted meanwhile is missing)."""
    if not session_ids:
        return {}
    with db.session() as s:
        rows = s.execute(select(SubjectSession.id, SubjectSession.status).where(SubjectSession.id.in_(session_ids)))
        return {i: st for i, st in rows}


def end_session(db, session_id: int, status: str) -> bool:
    """Set a session's status to `status` ("aborted" / "completed") unless the store already ended it;
    the checkpoint is left as the station running the session wrote it.  True if changed now."""
    q = update(SubjectSession).where(SubjectSession.id == session_id, SubjectSession.status.not_in(ENDED_STATUSES))
    with db.session() as s, s.begin():
        return bool(s.execute(q.values(status=status)).rowcount)


def running_elsewhere(db, session_id: int, own_owner: str) -> dict | None:
    """The session's running trial whose live lease another station holds: {trial_id, owner, lease_until}."""
    q = select(Trial.id, Trial.lease_owner, Trial.lease_until).where(
        Trial.session_id == session_id,
        Trial.status == TrialStatus.RUNNING,
        Trial.lease_owner != own_owner,
        Trial.lease_until >= db_now(),
    )
    with db.session() as s:
        row = s.execute(q).first()
    return None if row is None else {"trial_id": row[0], "owner": row[1], "lease_until": row[2]}


def open_trial(
    db, rec: SessionRecord, item: ProtocolItem, start_end: int | None, *, lease_owner: str, lease_s: float
) -> TrialWriter:
    """Insert the trial row with this server's lease; a session's running trial whose lease expired is
    ended as interrupted first; a live one refuses the new trial (LiveTrialConflict)."""
    params: dict[str, Any] = {"protocol_index": item.position, "start_end": start_end, "input": "mouse"}
    if rec.block_order is not None:
        params.update(block=item.block, block_order=rec.block_order)
    if item.adaptive:
        params["adaptive"] = trial_params(item.adaptive)
    with db.session() as s, s.begin():
        status = s.scalar(select(SubjectSession.status).where(SubjectSession.id == rec.id))
        if status != SessionStatus.RUNNING:
            raise SessionEnded(rec.id, status or "deleted")
        mark_interrupted(s, rec.id)
    try:
        w = TrialWriter.open(
            db.engine,
            task_id=item.task_id,
            source=TrialSource.MOUSE,
            subject_id=rec.subject_id,
            session_id=rec.id,
            params=params,
            lease=(lease_owner, db_now(lease_s)),
        )
    except IntegrityError as exc:
        with db.session() as s:
            other = s.scalar(select(Trial).where(Trial.session_id == rec.id, Trial.status == TrialStatus.RUNNING))
        until = other.lease_until.isoformat(timespec="seconds") if other and other.lease_until else "?"
        raise LiveTrialConflict(
            f"session {rec.id} already has a live trial ({other.id if other else '?'}, "
            f"lease until {until}); at most one trial per session runs at a time"
        ) from exc
    return w


def renew_leases(db, trial_ids: list[int], owner: str, lease_s: float) -> set[int]:
    """Extend the leases of this server's running trials to the database's now + lease_s; returns the ids
    the store still gives this server (a trial missing from it was ended or taken: stop running it)."""
    if not trial_ids:
        return set()
    q = update(Trial).where(Trial.id.in_(trial_ids), Trial.status == TrialStatus.RUNNING, Trial.lease_owner == owner)
    with db.session() as s, s.begin():
        s.execute(q.values(lease_until=db_now(lease_s)).execution_options(synchronize_session=False))
        held = select(Trial.id).where(
            Trial.id.in_(trial_ids), Trial.status == TrialStatus.RUNNING, Trial.lease_owner == owner
        )
        return set(s.scalars(held))


def end_note(db, trial_id: int, reason: str) -> None:
    """Record why an unfinished trial ended (trial params "end_reason")."""
    with db.session() as s, s.begin():
        t = s.get(Trial, trial_id)
        if t is not None:
            t.params = {**(t.params or {}), "end_reason": reason}


def add_server_record(
    db,
    trial_id: int,
    reconnects: int = 0,
    frames: dict | None = None,
    *,
    outages: list[dict] | None = None,
    stale_frames: int = 0,
) -> None:
    """What the server, not the servo process, knows of the trial's input, added to its quality record:
    how often the page reconnected, the pointer frames by guard outcome ("frames": accepted, too_large,
    rate_limited, malformed, too_deep; backend/security/ws_guard.py), and the page's connection: each loss
    (trial time and length, s) and the state frames the page was too slow to take ("connection")."""
    from backend.runner.input_health import flags_of

    with db.session() as s, s.begin():
        t = s.get(Trial, trial_id)
        if t is not None:
            q = {
                **(t.quality or {}),
                "reconnects": int(reconnects),
                "connection": {"outages": outages or [], "state_frames_dropped": int(stale_frames)},
            }
            if frames is not None:
                q["frames"] = {str(k): int(v) for k, v in frames.items()}
            q["flags"] = flags_of(q)
            t.quality, t.flagged = q, bool(q["flags"])


def trial_quality(db, trial_id: int) -> dict | None:
    with db.session() as s:
        return s.scalar(select(Trial.quality).where(Trial.id == trial_id))


def reap_expired(db, own_owner: str | None = None) -> int:
    """End running trials whose lease expired (their server died) as interrupted — never this server's own
    (`own_owner`), which it is still running even if a renewal came late."""
    with db.session() as s, s.begin():
        return mark_interrupted(s, alive_owner=own_owner)
