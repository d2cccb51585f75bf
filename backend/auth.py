"""Operator and subject authentication.

Passwords: backend/passwords.py (scrypt, at least MIN_PASSWORD characters; re-exported here).
Operator sign-in: a random token in an http-only, SameSite=Strict cookie (Secure when ACLAB_HTTPS=1); the
database keeps only its sha256 (table auth_tokens), so logout, expiry and revocation are server-side; a
password change revokes every operator sign-in (backend/db/bootstrap.py).
Subject: the `aclab_subject` cookie holds the session's link token itself (the link is the capability),
so opening a link writes nothing to the database; a link expires (`sessions.link_expires_at`, default
ACLAB_SUBJECT_LINK_DAYS, set at creation) and revoking it (a new token) also ends every browser that held the old one.
Device cookie (`aclab_device`, sent to /api/auth only): a browser that signed in once carries a random
token (sha256 kept, role "device", DEVICE_TTL); its sign-in attempts are throttled by that token instead of
by the client address, so other clients' wrong passwords from the same address (a shared NAT, a proxy)
never lock it out (backend/api/auth.py; docs/security.md "Sign-in").  It proves nothing else.
The FastAPI dependencies built on these (`require_operator`, `require_subject_session`) are in
backend/api/deps.py.
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

from fastapi import Request, Response
from sqlalchemy import delete, select
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

from backend.db.models import AuthToken, Operator, SubjectSession, utcnow
from backend.passwords import hash_password, verify_password

OPERATOR_COOKIE = "aclab_operator"
SUBJECT_COOKIE = "aclab_subject"
DEVICE_COOKIE = "aclab_device"
OPERATOR_TTL = timedelta(hours=12)
DEVICE_TTL = timedelta(days=90)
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


DEFAULT_LINK_TTL = timedelta(days=30)  # for links made before sessions.link_expires_at existed


def sign_in_operator(s: Session, response: Response, secure: bool = False) -> None:
    """`secure`: settings.https (ACLAB_HTTPS) — the cookie then travels over https only."""
    token = secrets.token_urlsafe(32)
    s.execute(
        delete(AuthToken)
        .where(AuthToken.expires_at < utcnow())  # forget expired sign-ins
        .execution_options(synchronize_session=False)
    )
    _issue(s, response, token, "operator", OPERATOR_COOKIE, OPERATOR_TTL, "/", secure)


def _issue(s: Session, response: Response, token: str, role: str, cookie: str, ttl, path: str, secure: bool) -> None:
    """Store the token's hash with its role and expiry, and set it as an HttpOnly, SameSite=Strict cookie."""
    s.add(AuthToken(token_hash=_token_hash(token), role=role, expires_at=utcnow() + ttl))
    s.commit()
    response.set_cookie(
        cookie, token, max_age=int(ttl.total_seconds()), httponly=True, samesite="strict", secure=secure, path=path
    )


def known_device(s: Session, request: Request) -> str | None:
    """The hash of this browser's valid device token (it signed in before), or None."""
    row = _lookup(s, request.cookies.get(DEVICE_COOKIE), "device")
    return row.token_hash if row is not None else None


def remember_device(s: Session, request: Request, response: Response, secure: bool = False) -> None:
    """After a right password: give this browser a device token unless it holds a valid one already."""
    if known_device(s, request) is not None:
        return
    token = secrets.token_urlsafe(32)
    _issue(s, response, token, "device", DEVICE_COOKIE, DEVICE_TTL, "/api/auth", secure)


def link_expired(session: SubjectSession) -> bool:
    expires = session.link_expires_at or (session.created_at + DEFAULT_LINK_TTL)
    return _aware(expires) < utcnow()


def grant_subject_cookie(s: Session, response: Response, session: SubjectSession, secure: bool = False) -> None:
    """Give this browser the subject role for `session` (for the runner's /s/{token} page): the cookie is
    the link token itself, so nothing is written.  SameSite=Lax: the link is opened from elsewhere."""
    response.set_cookie(
        SUBJECT_COOKIE,
        session.token,
        max_age=int(SUBJECT_TTL.total_seconds()),
        httponly=True,
        samesite="lax",
        secure=secure,
        path="/",
    )


@dataclass(frozen=True)
class SubjectGrant:
    """What the subject cookie proves: this browser holds the link of session `session_id`."""

    session_id: int


def sign_out(s: Session, request: Request, response: Response) -> None:
    for cookie in (OPERATOR_COOKIE, SUBJECT_COOKIE):
        token = request.cookies.get(cookie)
        if token:
            s.execute(
                delete(AuthToken)
                .where(AuthToken.token_hash == _token_hash(token))
                .execution_options(synchronize_session=False)
            )
        response.delete_cookie(cookie, path="/")
    s.commit()


def is_operator(s: Session, request: HTTPConnection) -> bool:  # a request or a websocket
    return _lookup(s, request.cookies.get(OPERATOR_COOKIE), "operator") is not None


def subject_token_row(s: Session, request: HTTPConnection) -> SubjectGrant | None:
    token = request.cookies.get(SUBJECT_COOKIE)
    if not token:
        return None
    sess = s.scalar(select(SubjectSession).where(SubjectSession.token == token))
    if sess is None or link_expired(sess):
        return None
    return SubjectGrant(sess.id)


__all__ = [
    "OPERATOR_COOKIE",
    "DEVICE_COOKIE",
    "known_device",
    "remember_device",
    "SUBJECT_COOKIE",
    "hash_password",
    "verify_password",
    "check_operator_password",
    "sign_in_operator",
    "grant_subject_cookie",
    "sign_out",
    "is_operator",
    "subject_token_row",
    "link_expired",
    "SubjectGrant",
]
