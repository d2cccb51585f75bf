"""Issue 24, the same answer on every backend: NUL in text was kept by SQLite and a 500 on PostgreSQL; a
lock held too long answered 500 ("database is locked") where docs/security.md promises 503 + Retry-After.
A real server on a real PostgreSQL (tests/pg.py) here; the SQLite server's side is in test_bounds.py."""

from __future__ import annotations

import time

import psycopg
import pytest
from sqlalchemy import func, select

from backend.db import Database
from backend.db.models import Subject
from backend.db.text_guard import NulInText
from tests.support import live_server, operator_client

RUNS_TRIALS = False
pytestmark = pytest.mark.slow


def test_the_store_refuses_nul_on_every_backend(store_url):
    """The net under the API's 422: whatever reaches the store with a NUL is refused before it runs."""
    db = Database(store_url)
    db.startup()
    with db.session() as s:
        before = s.scalar(select(func.count(Subject.id)))
        s.add(Subject(code="S-nul", notes="a\x00b"))
        with pytest.raises(NulInText):
            s.commit()
        s.rollback()
        assert s.scalar(select(func.count(Subject.id))) == before  # nothing kept; the session goes on
        with pytest.raises(NulInText):
            s.scalar(select(Subject.id).where(Subject.code == "S\x00"))  # a lookup too (PostgreSQL: a 500)


@pytest.fixture(scope="module")
def pg_server(pg, tmp_path_factory):
    url = pg.new_database("statuses")
    with live_server(tmp_path_factory.mktemp("pg-st"), extra_env={"DATABASE_URL": url}, wait_servo=False) as p:
        p.admin_url = url.replace("postgresql+psycopg://", "postgresql://")  # type: ignore[attr-defined]
        with operator_client(p.base_url) as op:
            p.op = op  # type: ignore[attr-defined]
            yield p


def test_nul_is_422_on_postgresql_too(pg_server):
    op = pg_server.op
    r = op.post("/api/subjects", json={"code": "S-nul", "notes": "before\x00after"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "notes"], r.text
    r = op.post("/api/subjects", json={"code": "S\x00nul"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "code"]
    assert op.get("/api/s/abc%00def/session").status_code == 422  # the lookup used to be a 500
    assert all("nul" not in s["code"] for s in op.get("/api/subjects").json())


def test_a_held_lock_is_503_with_retry_after_on_postgresql(pg_server):
    """Another connection holds the subjects table against writers longer than the lock timeout (10 s,
    as SQLite's busy timeout): the waiting write is a 503 + Retry-After, and goes through once it is free."""
    op = pg_server.op
    with psycopg.connect(pg_server.admin_url) as con:
        con.execute("LOCK TABLE subjects IN EXCLUSIVE MODE")  # inside the connection's open transaction
        t0 = time.monotonic()
        r = op.post("/api/subjects", json={"code": "S-locked"})
        waited = time.monotonic() - t0
        con.rollback()
    assert r.status_code == 503, r.text
    assert r.headers["retry-after"] == "1" and "busy" in r.json()["detail"]
    assert waited >= 9.0
    assert op.post("/api/subjects", json={"code": "S-locked"}).status_code == 201
