"""FastAPI dependencies: every service a route needs, reached through `Depends(...)` and never through
`request.app.state` in a router.

The app factory (backend/app.py) puts the services on `app.state`: `settings` (backend.config.Settings),
`db` (backend.db.Database), `jobs` (backend.jobs.JobManager); the trial runner's session manager
(`runner`) and the live demo (`demo`) are created on first use.  Dependencies take an `HTTPConnection`, so
they serve HTTP routes and websockets alike.  Sign-in checks (`require_operator`,
`require_subject_session`) build on backend/auth.py, which knows cookies and tokens but no dependency.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import AsyncIterator

from fastapi import Depends, HTTPException
from fastapi.requests import HTTPConnection
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend import auth
from backend.config import Settings
from backend.db import Database
from backend.db.models import SubjectSession
from backend.jobs import JobManager
from backend.runner.demo import LiveDemo
from backend.runner.manager import SessionManager
from backend.security.ratelimit import LoginThrottle

_CREATE = threading.Lock()  # one session manager / demo per app, even under concurrent first requests


# ---------------------------------------------------------------- services on app.state
def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.settings


def get_db(conn: HTTPConnection) -> Database:
    return conn.app.state.db


async def get_db_session(conn: HTTPConnection) -> AsyncIterator[Session]:
    """An ORM session on the app's database, closed after the response.

    Async on purpose (issue 14): the session is opened and closed on the event loop, never in a worker
    thread, and at most `Database.gate_size` requests hold one at a time (the connection pool is larger),
    so worker threads and pooled connections can never wait for each other.  A request that finds no free
    slot within `settings.db_wait_s` is answered 503 + Retry-After instead of freezing."""
    db: Database = conn.app.state.db
    gate = db.gate()
    wait = getattr(getattr(conn.app.state, "settings", None), "db_wait_s", 10.0)
    try:
        await asyncio.wait_for(gate.acquire(), wait)
    except TimeoutError:
        raise HTTPException(
            503, "the server is busy (no database connection free); retry shortly", headers={"Retry-After": "1"}
        ) from None
    try:
        s = db.session()
        try:
            yield s
        finally:
            s.close()
    finally:
        gate.release()


def get_jobs(conn: HTTPConnection) -> JobManager:
    return conn.app.state.jobs


def session_manager_of(app) -> SessionManager:
    """The trial runner's session manager of `app` (created on first use, on the app's database)."""
    mgr = getattr(app.state, "runner", None)
    if mgr is None:
        with _CREATE:
            mgr = getattr(app.state, "runner", None)
            if mgr is None:
                mgr = app.state.runner = SessionManager(app.state.db, settings=app.state.settings)
    return mgr


def get_session_manager(conn: HTTPConnection) -> SessionManager:
    return session_manager_of(conn.app)


def demo_of(app) -> LiveDemo:
    """The live demo of `app` (created on first use; it starts no process until asked)."""
    demo = getattr(app.state, "demo", None)
    if demo is None:
        with _CREATE:
            demo = getattr(app.state, "demo", None)
            if demo is None:
                demo = app.state.demo = LiveDemo()
    return demo


def get_demo(conn: HTTPConnection) -> LiveDemo:
    return demo_of(conn.app)


# ---------------------------------------------------------------- sign-in
def get_login_throttle(conn: HTTPConnection) -> LoginThrottle:
    """The app's sign-in back-off (backend/security/ratelimit.py), created on first use."""
    t = getattr(conn.app.state, "login_throttle", None)
    if t is None:
        with _CREATE:
            t = getattr(conn.app.state, "login_throttle", None)
            if t is None:
                free = getattr(conn.app.state.settings, "login_failures", 5)
                t = conn.app.state.login_throttle = LoginThrottle(free=free)
    return t


def require_operator(conn: HTTPConnection, s: Session = Depends(get_db_session)) -> None:
    """401 without an operator sign-in, 403 for a browser that holds only a subject session."""
    if auth.is_operator(s, conn):
        return
    if auth.subject_token_row(s, conn) is not None:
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
    if auth.link_expired(sess):
        raise HTTPException(404, "this session link has expired; ask the operator for a new one")
    return sess
