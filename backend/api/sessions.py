"""/api/sessions: a subject running a protocol.  POST gives the subject's link /s/{token} (`link`) and its
absolute URL on this server (`url`); the token is the only key a subject holds.  A session of a
counterbalanced protocol gets its `block_order` here, for good (backend/runner/blocks.py).  POST
/api/sessions/{id}/revoke ends the link: the live session is closed (a running trial ends as interrupted),
the token is replaced by one nobody holds (the old link answers 404), the subject cookies of the session
are deleted and the status becomes "revoked".  GET /api/sessions/{id}/qr.svg is the URL as a QR code
(segno, rendered here: no CDN).  GET /api/s/{token}/session is the subject-side view of its own session (it
also gives the browser the subject cookie); the runner stage adds the other /api/s/{token}/... endpoints
with `backend.require_subject_session`."""

from __future__ import annotations

import io
import secrets
from urllib.parse import urlsplit

import segno
from fastapi import APIRouter, Depends, HTTPException, Request, Response
from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend import auth
from backend.api.deps import (
    get_db_session,
    get_session_manager,
    get_settings,
    require_operator,
    require_subject_session,
)
from backend.api.paging import Page
from backend.config import Settings
from backend.db.models import AuthToken, Protocol, SessionStatus, Subject, SubjectSession, utcnow
from backend.runner import blocks
from backend.runner.manager import SessionManager
from backend.schemas import SessionIn, SessionOut, SubjectSessionOut, field_error

router = APIRouter(tags=["sessions"])
operator = [Depends(require_operator)]


LOOPBACK_HOSTS = ("localhost", "::1", "[::1]")


def link_base(request: Request | None, settings: Settings | None) -> str | None:
    """Where subject links point: ACLAB_PUBLIC_URL (the lab's LAN name) when set, else this request's base."""
    if settings is not None and settings.public_url:
        return settings.public_url.rstrip("/")
    return None if request is None else str(request.base_url).rstrip("/")


def is_loopback(url: str | None) -> bool:
    """True when `url`'s host is this computer only (127.x.y.z, localhost, ::1): no other device can open it."""
    host = (urlsplit(url).hostname or "") if url else ""
    return host in LOOPBACK_HOSTS or host.startswith("127.")


def _names(s: Session, sessions: list[SubjectSession]) -> dict[int, dict]:
    """Each session's subject code and protocol name: two queries for a whole page, not two per row."""
    codes = dict(
        s.execute(
            select(Subject.id, Subject.code).where(Subject.id.in_(sorted({x.subject_id for x in sessions})))
        ).all()
    )
    protocols = sorted({x.protocol_id for x in sessions})
    names = dict(s.execute(select(Protocol.id, Protocol.name).where(Protocol.id.in_(protocols))).all())
    return {
        x.id: {"subject_code": codes.get(x.subject_id), "protocol_name": names.get(x.protocol_id)} for x in sessions
    }


def session_out(
    x: SubjectSession,
    request: Request | None = None,
    settings: Settings | None = None,
    s: Session | None = None,
    *,
    names: dict | None = None,
) -> SessionOut:
    """The session as the API shows it; `names` (subject code, protocol name) are looked up in `s` unless given."""
    revoked = x.status == SessionStatus.REVOKED
    link = None if revoked else f"/s/{x.token}"
    base = link_base(request, settings)
    url = None if link is None or base is None else base + link
    if names is None:
        names = _names(s, [x])[x.id] if s is not None else {}
    return SessionOut(
        id=x.id,
        subject_id=x.subject_id,
        protocol_id=x.protocol_id,
        **names,
        url_loopback=is_loopback(url) if url else None,
        token=None if revoked else x.token,
        link=link,
        url=url,
        status=x.status,
        position=x.position,
        created_at=x.created_at,
        link_expires_at=x.link_expires_at or (x.created_at + auth.DEFAULT_LINK_TTL),
        block_order=x.block_order,
    )


def _get(s: Session, session_id: int) -> SubjectSession:
    x = s.get(SubjectSession, session_id)
    if x is None:
        raise HTTPException(404, f"no session {session_id}")
    return x


@router.post("/api/sessions", response_model=SessionOut, status_code=201, dependencies=operator)
def create_session(
    body: SessionIn, request: Request, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)
):
    if s.get(Subject, body.subject_id) is None:
        raise field_error(["body", "subject_id"], f"no subject {body.subject_id}")
    protocol = s.get(Protocol, body.protocol_id)
    if protocol is None:
        raise field_error(["body", "protocol_id"], f"no protocol {body.protocol_id}")
    if not protocol.items:
        raise field_error(["body", "protocol_id"], f"protocol {protocol.name!r} has no tasks: add tasks to it first")
    x = SubjectSession(
        subject_id=body.subject_id,
        protocol_id=body.protocol_id,
        token=secrets.token_urlsafe(24),
        status=SessionStatus.CREATED,
        position={"next_index": 0},
        link_expires_at=utcnow() + settings.link_ttl,
        block_order=blocks.assign_order(s, body.subject_id, protocol),
    )
    s.add(x)
    s.commit()
    return session_out(x, request, settings, s)


@router.get("/api/sessions", response_model=list[SessionOut], dependencies=operator)
def list_sessions(
    request: Request,
    subject_id: int | None = None,
    page: Page = Depends(Page.of),
    s: Session = Depends(get_db_session),
    *,
    settings: Settings = Depends(get_settings),
):
    q = select(SubjectSession).order_by(SubjectSession.id)
    if subject_id is not None:
        q = q.where(SubjectSession.subject_id == subject_id)
    rows = page.scalars(s, q)
    names = _names(s, rows)
    return [session_out(x, request, settings, names=names[x.id]) for x in rows]


@router.get("/api/sessions/{session_id}", response_model=SessionOut, dependencies=operator)
def get_session(
    session_id: int, request: Request, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)
):
    return session_out(_get(s, session_id), request, settings, s)


@router.post("/api/sessions/{session_id}/revoke", response_model=SessionOut, dependencies=operator)
def revoke_session(
    session_id: int,
    request: Request,
    s: Session = Depends(get_db_session),
    runner: SessionManager = Depends(get_session_manager),
    *,
    settings: Settings = Depends(get_settings),
):
    """End the session's link for good (409 if it is already revoked)."""
    x = _get(s, session_id)
    if x.status == SessionStatus.REVOKED:
        raise HTTPException(409, f"session {session_id} is already revoked")
    runner.drop(session_id)  # may write the checkpoint: reread the row after it
    s.expire_all()
    x = _get(s, session_id)
    x.token = "revoked-" + secrets.token_urlsafe(24)
    x.status = SessionStatus.REVOKED.value
    s.execute(delete(AuthToken).where(AuthToken.session_id == session_id).execution_options(synchronize_session=False))
    s.commit()
    return session_out(x, request, settings, s)


@router.get(
    "/api/sessions/{session_id}/qr.svg",
    dependencies=operator,
    response_class=Response,
    responses={200: {"content": {"image/svg+xml": {}}}},
)
def session_qr(
    session_id: int, request: Request, s: Session = Depends(get_db_session), settings: Settings = Depends(get_settings)
) -> Response:
    """The subject link's absolute URL (on ACLAB_PUBLIC_URL when set) as a QR code (SVG), for a phone or tablet."""
    out = session_out(_get(s, session_id), request, settings)
    if out.url is None:
        raise HTTPException(404, f"session {session_id} is revoked: it has no link")
    buf = io.BytesIO()
    segno.make(out.url, error="m").save(
        buf, kind="svg", scale=4, border=2, xmldecl=False, title=f"aclab session {session_id}"
    )
    return Response(buf.getvalue(), media_type="image/svg+xml", headers={"Cache-Control": "no-store"})


@router.get("/api/s/{token}/session", response_model=SubjectSessionOut)
def subject_view(
    request: Request,
    response: Response,
    x: SubjectSession = Depends(require_subject_session),
    s: Session = Depends(get_db_session),
    *,
    settings: Settings = Depends(get_settings),
):
    own = auth.subject_token_row(s, request)
    if not auth.is_operator(s, request) and (own is None or own.session_id != x.id):
        auth.grant_subject_cookie(s, response, x, secure=settings.https)  # this browser now serves the subject
    p = s.get(Protocol, x.protocol_id)
    assert p is not None  # a protocol with sessions cannot be deleted
    return SubjectSessionOut(
        session_id=x.id,
        status=x.status,
        position=x.position,
        protocol_name=p.name,
        n_tasks=len(p.items) * (2 if x.block_order else 1),
    )
