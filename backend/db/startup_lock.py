"""One store start-up at a time (docs/contracts.md "Store start-up"): two servers, or a server and an `aclab`
command, starting together on one empty store would otherwise both run the migrations and both load the
defaults (measured: three of four simultaneous start-ups on an empty SQLite file failed with "table
alembic_version already exists").

PostgreSQL: a session-level advisory lock, held on a connection of its own while the start-up runs. SQLite
file: an exclusive `flock` on `<database file>.startup.lock` beside it (the database file's own locks are
SQLite's and stay untouched). An in-memory database is private to its process: nothing to share.

`serving(engine)`: while `aclab serve` runs on a SQLite file it holds a *shared* flock on
`<database file>.server.lock` (any number of servers at once); `no_server(path)` takes it exclusively without
waiting, so `aclab restore` refuses while any server holds the store (ServerHoldsStore) and no server can
start while a restore runs.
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
                conn.execute(text("RESET lock_timeout"))  # the pooled connection's own 10 s again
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


class ServerHoldsStore(RuntimeError):
    """A server runs on the store (it holds `<database file>.server.lock`)."""


def _server_lock_path(db_file: Path) -> Path:
    return db_file.with_name(db_file.name + ".server.lock")


@contextmanager
def _server_lock(db_file: Path, exclusive: bool, refusal: str) -> Iterator[None]:
    db_file.parent.mkdir(parents=True, exist_ok=True)
    with open(_server_lock_path(db_file), "a") as f:
        try:
            fcntl.flock(f, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ServerHoldsStore(refusal) from None
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@contextmanager
def serving(engine: Engine) -> Iterator[None]:
    """Hold the store's server lock (shared) for the duration of the block (SQLite files only)."""
    url = engine.url
    if url.get_backend_name() != "sqlite" or not url.database or url.database == ":memory:":
        yield
        return
    path = Path(url.database)
    with _server_lock(path, False, f"{path} is being restored: start the server once the restore is done"):
        yield


@contextmanager
def no_server(db_file: Path) -> Iterator[None]:
    """Hold the server lock exclusively (no server may run meanwhile); ServerHoldsStore if one runs now."""
    db_file = Path(db_file)
    with _server_lock(db_file, True, f"a server is running on {db_file}: stop it before restoring"):
        yield
