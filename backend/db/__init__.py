"""The aclab store: SQLAlchemy models, engines, Alembic migrations and the chunked sample store.
Free of the web layer: the FastAPI dependency for a session is backend/api/deps.py `get_db_session`."""

from __future__ import annotations

from backend.db.engine import Database, Store, get_engine, make_engine

__all__ = ["Database", "Store", "get_engine", "make_engine"]
