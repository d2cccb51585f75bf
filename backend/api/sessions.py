"""/api/sessions: a subject running a protocol.  POST gives the subject's link /s/{token}; the token is the
only key a subject holds.  GET /api/s/{token}/session is the subject-side view of its own session (it
also gives the browser the subject cookie); the runner stage adds the other /api/s/{token}/... endpoints
with `backend.require_subject_session`."""
from __future__ import annotations

import secrets

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import auth
from backend.api.deps import get_db_session, require_operator, require_subject_session
from backend.db.models import Protocol, Subject, SubjectSession
from backend.schemas import SessionIn, SessionOut, SubjectSessionOut, field_error

router = APIRouter(tags=["sessions"])
operator = [Depends(require_operator)]


def session_out(x: SubjectSession) -> SessionOut:
    return SessionOut(id=x.id, subject_id=x.subject_id, protocol_id=x.protocol_id, token=x.token,
                      link=f"/s/{x.token}", status=x.status, position=x.position, created_at=x.created_at)


@router.post("/api/sessions", response_model=SessionOut, status_code=201, dependencies=operator)
def create_session(body: SessionIn, s: Session = Depends(get_db_session)):
    if s.get(Subject, body.subject_id) is None:
        raise field_error(["body", "subject_id"], f"no subject {body.subject_id}")
    if s.get(Protocol, body.protocol_id) is None:
        raise field_error(["body", "protocol_id"], f"no protocol {body.protocol_id}")
    x = SubjectSession(subject_id=body.subject_id, protocol_id=body.protocol_id,
                       token=secrets.token_urlsafe(24), status="created", position={"next_index": 0})
    s.add(x)
    s.commit()
    return session_out(x)


@router.get("/api/sessions", response_model=list[SessionOut], dependencies=operator)
def list_sessions(subject_id: int | None = None, s: Session = Depends(get_db_session)):
    q = select(SubjectSession).order_by(SubjectSession.id)
    if subject_id is not None:
        q = q.where(SubjectSession.subject_id == subject_id)
    return [session_out(x) for x in s.scalars(q)]


@router.get("/api/sessions/{session_id}", response_model=SessionOut, dependencies=operator)
def get_session(session_id: int, s: Session = Depends(get_db_session)):
    x = s.get(SubjectSession, session_id)
    if x is None:
        raise HTTPException(404, f"no session {session_id}")
    return session_out(x)


@router.get("/api/s/{token}/session", response_model=SubjectSessionOut)
def subject_view(request: Request, response: Response,
                 x: SubjectSession = Depends(require_subject_session),
                 s: Session = Depends(get_db_session)):
    own = auth.subject_token_row(s, request)
    if not auth.is_operator(s, request) and (own is None or own.session_id != x.id):
        auth.grant_subject_cookie(s, response, x)        # this browser now serves this session's subject
    p = s.get(Protocol, x.protocol_id)
    return SubjectSessionOut(session_id=x.id, status=x.status, position=x.position, protocol_name=p.name,
                             n_tasks=len(p.items))
