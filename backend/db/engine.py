"""Engines and sessions.  SQLite gets WAL journaling, synchronous=NORMAL, foreign keys and a busy timeout
in its connect hook (the only SQLite-specific SQL in aclab); PostgreSQL a lock timeout of the same length
(a statement waiting longer for a lock fails, and the API answers 503 + Retry-After instead of hanging).
Every engine refuses text holding a NUL character before a statement runs (backend/db/text_guard.py).

`get_engine(url)` caches one engine per URL *per process*, so a spawned worker process that writes a trial
opens its own engine simply by passing the URL.
"""

from __future__ import annotations

import os
import re
import threading
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

from backend.db.bootstrap import ensure_defaults, ensure_operator, mark_interrupted
from backend.db.migrate import upgrade_to_head
from backend.db.startup_lock import startup_lock
from backend.db.text_guard import refuse_nul

_ENGINES: dict[tuple[int, str], Engine] = {}
_LOCK = threading.Lock()

LOCK_WAIT_MS = 10_000  # longest wait for a lock: SQLite's busy timeout, PostgreSQL's lock_timeout


def _sqlite_pragmas(dbapi_conn, _record) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute(f"PRAGMA busy_timeout={LOCK_WAIT_MS}")
    cur.close()


POOL_SIZE = 20  # requests holding a session at once (the gate) = pooled connections
POOL_OVERFLOW = 10  # beyond the gate: runner threads and websockets that open sessions directly
POOL_TIMEOUT_S = 3.0  # never the 30 s default: a starved pool answers 503 (backend/security/errors.py)


def shown_url(url: str) -> str:
    """`url` fit to print or log: the password replaced by *** (never print a DATABASE_URL as given)."""
    try:
        return make_url(str(url)).render_as_string(hide_password=True)
    except Exception:  # not a URL SQLAlchemy can parse: hide whatever sits between "user:" and "@"
        return re.sub(r"(//[^:/@]*:)[^@/]*@", r"\1***@", str(url))


def make_engine(url: str) -> Engine:
    """A new engine for `url`; creates the folder of a SQLite file if needed.  File databases get a queue
    pool of POOL_SIZE + POOL_OVERFLOW connections with a short timeout."""
    u = make_url(url)
    kwargs: dict = {}
    if u.get_backend_name() == "sqlite" and u.database and u.database != ":memory:":
        kwargs.update(pool_size=POOL_SIZE, max_overflow=POOL_OVERFLOW, pool_timeout=POOL_TIMEOUT_S)
    if u.get_backend_name() == "sqlite":
        if u.database and u.database != ":memory:":
            Path(u.database).parent.mkdir(parents=True, exist_ok=True)
        kwargs["connect_args"] = {"check_same_thread": False, "timeout": LOCK_WAIT_MS / 1000}
    elif u.get_backend_name() == "postgresql":
        kwargs["connect_args"] = {"options": f"-c lock_timeout={LOCK_WAIT_MS}"}
    engine = create_engine(url, **kwargs)
    if u.get_backend_name() == "sqlite":
        event.listen(engine, "connect", _sqlite_pragmas)
    event.listen(engine, "before_cursor_execute", refuse_nul, named=True)  # arguments by name
    return engine


def get_engine(url_or_engine: str | Engine | Database | Store) -> Engine:
    """The cached engine of this process for a URL (or the engine itself / a Database's or a Store's engine)."""
    if isinstance(url_or_engine, Engine):
        return url_or_engine
    if isinstance(url_or_engine, Database | Store):
        return url_or_engine.engine
    key = (os.getpid(), str(url_or_engine))
    with _LOCK:
        eng = _ENGINES.get(key)
        if eng is None:
            eng = _ENGINES[key] = make_engine(str(url_or_engine))
        return eng


@dataclass(frozen=True)
class Store:
    """The handle of the store that the analysis chain passes from stage to stage: its URL — all that
    crosses to a job's or a worker's process (it pickles as the URL) — and the engine of this process,
    created on first use and cached per process (get_engine), so no stage opens the store again."""

    url: str

    @classmethod
    def of(cls, where: str | Store | Database) -> Store:
        """The store of a URL or of the service's Database (the CLI's and the API's side of the seam)."""
        return where if isinstance(where, Store) else cls(where.url if isinstance(where, Database) else str(where))

    @property
    def engine(self) -> Engine:
        return get_engine(self.url)

    def session(self) -> Session:
        return Session(self.engine)

    def __repr__(self) -> str:  # never the password of a DATABASE_URL in a log or a job's error
        return f"Store({shown_url(self.url)!r})"


class Database:
    """An engine plus its session factory; `startup()` prepares the store for the service."""

    def __init__(self, url: str):
        self.url = str(url)
        self.engine = get_engine(self.url)
        self.sessionmaker = sessionmaker(self.engine, expire_on_commit=False)
        self.gate_size = POOL_SIZE
        self._gate = None

    def gate(self):
        """The asyncio semaphore bounding the requests that hold a session (created in the running loop)."""
        import asyncio

        if self._gate is None:
            self._gate = asyncio.Semaphore(self.gate_size)
        return self._gate

    def session(self) -> Session:
        return self.sessionmaker()

    @property
    def store(self) -> Store:
        """The handle the analysis chain takes (backend/analysis)."""
        return Store(self.url)

    def upgrade(self) -> None:
        """Migrate to head, one process at a time per store (backend/db/startup_lock.py)."""
        with startup_lock(self.engine):
            upgrade_to_head(self.engine)

    def startup(self, operator_password: str | None = None) -> dict:
        """Migrate to head, load the defaults once, create the operator from a password if none exists,
        and mark trials left "running" by a previous process as "interrupted" — one start-up at a time per
        store (backend/db/startup_lock.py), so processes starting together on an empty store do not race."""
        with startup_lock(self.engine):
            upgrade_to_head(self.engine)
            with self.session() as s, s.begin():
                loaded = ensure_defaults(s)
                created = ensure_operator(s, operator_password) if operator_password else False
                interrupted = mark_interrupted(s)
        return {"defaults_loaded": loaded, "operator_created": created, "interrupted": interrupted}
