"""Operator and subject authentication.

Passwords: backend/passwords.py (scrypt; `hash_password`, `verify_password` re-exported here).
Sign-in: a random token in an http-only cookie; the database keeps only its sha256 (table auth_tokens),
so logout and expiry are server-side.  Two cookies, so an operator can open a subject link in the same
browser: `aclab_operator` (role operator) and `aclab_subject` (role subject, bound to one session).
The FastAPI dependencies built on these (`require_operator`, `require_subject_session`) are in
backend/api/deps.py.
"""
from __future__ import annotations

import hashlib
import secrets
from datetime import UTC, datetime, timedelta

from fastapi import Request, Response
from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from backend.db.models import AuthToken, Operator, SubjectSession, utcnow
from backend.passwords import hash_password, verify_password

OPERATOR_COOKIE = "aclab_operator"
SUBJECT_COOKIE = "aclab_subject"
OPERATOR_TTL = timedelta(hours=12)
SUBJECT_TTL = timedelta(days=7)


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


__all__ = ["OPERATOR_COOKIE", "SUBJECT_COOKIE", "hash_password", "verify_password", "check_operator_password",
           "sign_in_operator", "grant_subject_cookie", "sign_out", "is_operator", "subject_token_row"]
