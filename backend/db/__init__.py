"""The aclab store: SQLAlchemy models, engines, Alembic migrations and the chunked sample store."""
from __future__ import annotations

from collections.abc import Iterator

from fastapi import Request
from sqlalchemy.orm import Session

from backend.db.engine import Database, get_engine, make_engine

__all__ = ["Database", "get_engine", "make_engine", "get_db_session"]


def get_db_session(request: Request) -> Iterator[Session]:
    """FastAPI dependency: an ORM session on the app's database (app.state.db)."""
    with request.app.state.db.session() as s:
        yield s
