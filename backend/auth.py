"""Operator and subject authentication.

Passwords: hashlib.scrypt (n=2^14, r=8, p=1), 16-byte random salt, stored "scrypt$n$r$p$salt$hash" (hex).
Sign-in: a random token in an http-only cookie; the database keeps only its sha256 (table auth_tokens),
so logout and expiry are server-side.  Two cookies, so an operator can open a subject link in the same
browser: `aclab_operator` (role operator) and `aclab_subject` (role subject, bound to one session).
Dependencies: `require_operator` (401 without sign-in, 403 for a subject) and `require_subject_session`
(the session of the {token} path parameter, 404 if unknown).
"""
from __future__ import annotations

import hashlib
import hmac
import secrets
from datetime import UTC, datetime, timedelta

from fastapi import Depends, HTTPException, Request, Response
from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.db import get_db_session
from backend.db.models import AuthToken, Operator, SubjectSession, utcnow

OPERATOR_COOKIE = "aclab_operator"
SUBJECT_COOKIE = "aclab_subject"
OPERATOR_TTL = timedelta(hours=12)
SUBJECT_TTL = timedelta(days=7)
_N, _R, _P = 2 ** 14, 8, 1


def hash_password(password: str) -> str:
    if not password:
        raise ValueError("password: must not be empty")
    salt = secrets.token_bytes(16)
    digest = hashlib.scrypt(password.encode(), salt=salt, n=_N, r=_R, p=_P, dklen=32)
    return f"scrypt${_N}${_R}${_P}${salt.hex()}${digest.hex()}"


def verify_password(password: str, stored: str) -> bool:
    try:
        scheme, n, r, p, salt, digest = stored.split("$")
        if scheme != "scrypt":
            return False
        got = hashlib.scrypt(password.encode(), salt=bytes.fromhex(salt), n=int(n), r=int(r), p=int(p),
                             dklen=len(digest) // 2)
    except (ValueError, TypeError):
        return False
    return hmac.compare_digest(got.hex(), digest)


def _token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def _aware(dt: datetime) -> datetime:
    return dt if dt.tzinfo else dt.replace(tzinfo=UTC)


def _lookup(s: Session, token: str | None, role: str) -> AuthToken | None:
    if not token:
        return None
    row = s.scalar(select(AuthToken).where(AuthToken.token_hash == _token_hash(token), AuthToken.role == role))
    if row is None or _aware(row.expires_at) < utcnow():
        return None
    return row


def check_operator_password(s: Session, password: str) -> Operator | None:
    for op in s.scalars(select(Operator)):
        if verify_password(password, op.password_hash):
            return op
    return None


def _issue(s: Session, response: Response, role: str, cookie: str, ttl: timedelta,
           session_id: int | None = None) -> str:
    token = secrets.token_urlsafe(32)
    s.execute(delete(AuthToken).where(AuthToken.expires_at < utcnow())        # forget expired sign-ins
              .execution_options(synchronize_session=False))
    s.add(AuthToken(token_hash=_token_hash(token), role=role, session_id=session_id,
                    expires_at=utcnow() + ttl))
    s.commit()
    response.set_cookie(cookie, token, max_age=int(ttl.total_seconds()), httponly=True, samesite="lax",
                        path="/")
    return token


def sign_in_operator(s: Session, response: Response) -> None:
    _issue(s, response, "operator", OPERATOR_COOKIE, OPERATOR_TTL)


def grant_subject_cookie(s: Session, response: Response, session: SubjectSession) -> None:
    """Give this browser the subject role for `session` (for the runner's /s/{token} page)."""
    _issue(s, response, "subject", SUBJECT_COOKIE, SUBJECT_TTL, session_id=session.id)


def sign_out(s: Session, request: Request, response: Response) -> None:
    for cookie in (OPERATOR_COOKIE, SUBJECT_COOKIE):
        token = request.cookies.get(cookie)
        if token:
            s.execute(delete(AuthToken).where(AuthToken.token_hash == _token_hash(token))
                      .execution_options(synchronize_session=False))
        response.delete_cookie(cookie, path="/")
    s.commit()


def is_operator(s: Session, request: Request) -> bool:
    return _lookup(s, request.cookies.get(OPERATOR_COOKIE), "operator") is not None


def subject_token_row(s: Session, request: Request) -> AuthToken | None:
    return _lookup(s, request.cookies.get(SUBJECT_COOKIE), "subject")


def require_operator(request: Request, s: Session = Depends(get_db_session)) -> None:
    if is_operator(s, request):
        return
    if subject_token_row(s, request) is not None:
        raise HTTPException(403, "operator sign-in required (this browser holds a subject session)")
    raise HTTPException(401, "operator sign-in required", headers={"WWW-Authenticate": "Cookie"})


def require_subject_session(token: str, s: Session = Depends(get_db_session)) -> SubjectSession:
    """The session a subject link /s/{token} names (404 if unknown).  The link's token is the capability:
    it reaches that one session and nothing else; a browser that opens another link switches to that
    session (a shared lab computer serves one subject after another), and no subject-side endpoint takes
    a session id, so a subject cannot address a session whose token it was not given."""
    sess = s.scalar(select(SubjectSession).where(SubjectSession.token == token))
    if sess is None:
        raise HTTPException(404, "unknown session link")
    return sess
