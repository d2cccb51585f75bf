"""One store start-up at a time (docs/contracts.md "Store start-up"): two servers, or a server and an `aclab`
command, starting together on one empty store would otherwise both run the migrations and both load the
defaults (measured: three of four simultaneous start-ups on an empty SQLite file failed with "table
alembic_version already exists").

PostgreSQL: a session-level advisory lock, held on a connection of its own while the start-up runs. SQLite
file: an exclusive `flock` on `<database file>.startup.lock` beside it (the database file's own locks are
SQLite's and stay untouched). An in-memory database is private to its process: nothing to share.
"""

from __future__ import annotations

import fcntl
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sqlalchemy import Engine, text

ADVISORY_KEY = 0x61636C6162  # "aclab": the key of the advisory lock (one per database)


@contextmanager
def startup_lock(engine: Engine) -> Iterator[None]:
    """Hold the store's start-up lock for the duration of the block (waits for a start-up under way)."""
    url = engine.url
    backend = url.get_backend_name()
    if backend == "postgresql":
        with engine.connect() as conn:
            conn.execute(text("SET lock_timeout = 0"))  # wait as long as the other start-up takes (engine.py)
            conn.execute(text("SELECT pg_advisory_lock(:k)"), {"k": ADVISORY_KEY})
            try:
                yield
            finally:
                conn.execute(text("SELECT pg_advisory_unlock(:k)"), {"k": ADVISORY_KEY})
    elif backend == "sqlite" and url.database and url.database != ":memory:":
        path = Path(url.database)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path.with_name(path.name + ".startup.lock"), "a") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f, fcntl.LOCK_UN)
    else:
        yield
