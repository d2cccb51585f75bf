"""A page of sessions costs a fixed number of queries, not two per row (GET /api/sessions looked up each
session's subject code and protocol name one by one: ~2000 queries for a page of 1000)."""

from __future__ import annotations

from sqlalchemy import event, select
from sqlalchemy.orm import Session

from backend.api.sessions import _names, session_out
from backend.db import Database
from backend.db.models import Protocol, Subject, SubjectSession
from tests.list_rows import add_rows


def test_a_page_of_sessions_looks_up_its_names_in_two_queries_and_they_are_each_rows_own(tmp_path):
    url = f"sqlite:///{tmp_path / 'a.db'}"
    db = Database(url)
    db.startup()
    add_rows(url, 60)
    statements = []
    event.listen(db.engine, "before_cursor_execute", lambda *a: statements.append(a[2]))
    with Session(db.engine) as s:
        rows = list(s.scalars(select(SubjectSession).order_by(SubjectSession.id)))
        assert len(rows) >= 60 and len({x.subject_id for x in rows}) > 1
        statements.clear()
        names = _names(s, rows)
        assert len(statements) == 2, statements
        out = [session_out(x, names=names[x.id]) for x in rows]
        assert len(statements) == 2  # nothing more per row
        # the same names as a lookup of each row alone
        for x, o in zip(rows, out, strict=True):
            assert o.subject_code == s.scalar(select(Subject.code).where(Subject.id == x.subject_id))
            assert o.protocol_name == s.scalar(select(Protocol.name).where(Protocol.id == x.protocol_id))
