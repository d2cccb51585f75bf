"""What a new or restarted database needs: the default workspace and protocol (loaded once), the first
operator (from a password), and trials a dead process left "running" marked "interrupted" — only those
whose lease expired (or that never had one): a live trial of another server on the same database, whose
lease that server keeps renewing, is left alone (so `aclab init-db` while a server runs is harmless)."""

from __future__ import annotations

from typing import cast

from sqlalchemy import CursorResult, delete, or_, select, update
from sqlalchemy.orm import Session

from backend.db.clock import db_now
from backend.db.models import AuthToken, Operator, Protocol, ProtocolTask, Task, Trial, TrialStatus, WorkspaceSettings
from backend.passwords import hash_password
from device.contract import DEFAULT_PROTOCOL_NAME, TaskKind
from device.default_protocol import DEFAULT_PROTOCOL
from device.tasks import spec_kind, spec_to_dict
from device.workspace import DEFAULT_WORKSPACE


def ensure_defaults(s: Session) -> bool:
    """Create the workspace row and load the default protocol (20 tasks) once; True if loaded now."""
    ws = s.get(WorkspaceSettings, 1)
    if ws is None:
        d = DEFAULT_WORKSPACE.to_dict()
        ws = WorkspaceSettings(id=1, defaults_loaded=False, **d)
        s.add(ws)
        s.flush()
    if ws.defaults_loaded:
        return False
    if s.scalar(select(Protocol).where(Protocol.name == DEFAULT_PROTOCOL_NAME)) is None:
        proto = Protocol(name=DEFAULT_PROTOCOL_NAME)
        counters = {k: 0 for k in TaskKind}
        for pos, spec in enumerate(DEFAULT_PROTOCOL):
            kind = spec_kind(spec)
            counters[kind] += 1
            label = "Path-following" if kind is TaskKind.PATH else "Target-reaching"
            task = Task(kind=kind.value, name=f"{label} {counters[kind]:02d}", spec=spec_to_dict(spec))
            s.add(task)
            s.flush()
            proto.items.append(ProtocolTask(position=pos, task_id=task.id))
        s.add(proto)
    ws.defaults_loaded = True
    return True


def ensure_operator(s: Session, password: str, name: str = "operator") -> bool:
    """Create the operator with `password` if no operator exists yet; True if created."""
    if s.scalar(select(Operator.id).limit(1)) is not None:
        return False
    try:
        digest = hash_password(password)
    except ValueError as exc:
        raise ValueError(f"ACLAB_OPERATOR_PASSWORD / operator {exc}") from None
    s.add(Operator(name=name, password_hash=digest))
    return True


def set_operator_password(s: Session, password: str, name: str = "operator") -> bool:
    """Create operator `name` or replace its password; True if created."""
    op = s.scalar(select(Operator).where(Operator.name == name))
    if op is None:
        s.add(Operator(name=name, password_hash=hash_password(password)))
        return True
    op.password_hash = hash_password(password)
    revoke_operator_sign_ins(s)  # a changed password ends every existing sign-in
    return False


def revoke_operator_sign_ins(s: Session) -> int:
    """End every operator sign-in (after a password change); returns how many."""
    q = delete(AuthToken).where(AuthToken.role == "operator").execution_options(synchronize_session=False)
    return cast(CursorResult, s.execute(q)).rowcount or 0  # a DML statement's result is a CursorResult


def has_operator(s: Session) -> bool:
    return s.scalar(select(Operator.id).limit(1)) is not None


LEASE_EXPIRED = "its station stopped while it ran (the trial's lease expired)"
NO_LEASE = "its server stopped before the trial ended"


def mark_interrupted(s: Session, session_id: int | None = None, alive_owner: str | None = None) -> int:
    """Trials still "running" without a live lease belong to a process that is gone: mark them
    "interrupted" with an end reason and their lease columns cleared (of one session, or all); return count.
    "Live" is judged on the database's clock (backend/db/clock.py), never this process's, so a station whose
    clock runs fast cannot end another's trial.  `alive_owner`: the calling server's own lease owner — its
    trials are alive while it runs them (a late renewal under load must not end them; a dead servo process
    of its own is ended by the session monitor)."""
    expired = [Trial.status == TrialStatus.RUNNING, or_(Trial.lease_until.is_(None), Trial.lease_until < db_now())]
    if session_id is not None:
        expired.append(Trial.session_id == session_id)
    if alive_owner is not None:
        expired.append(or_(Trial.lease_owner.is_(None), Trial.lease_owner != alive_owner))
    n = 0
    for tid, params, owner in s.execute(select(Trial.id, Trial.params, Trial.lease_owner).where(*expired)).all():
        params = dict(params or {})
        params.setdefault("end_reason", LEASE_EXPIRED if owner else NO_LEASE)
        q = update(Trial).where(Trial.id == tid, *expired)  # re-checked: a renewal meanwhile keeps it alive
        vals = dict(
            status=TrialStatus.INTERRUPTED, ended_at=db_now(), lease_owner=None, lease_until=None, params=params
        )
        res = cast(CursorResult, s.execute(q.values(**vals).execution_options(synchronize_session=False)))
        n += res.rowcount or 0  # a DML statement's result is a CursorResult
    return n
