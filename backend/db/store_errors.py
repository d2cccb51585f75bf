"""What a failed store operation means for the caller: wait and retry, or give up (docs/recording.md).

`kind_of(exc)` sorts an exception raised by a store call into
  "full"  the disk under the store is full (SQLite SQLITE_FULL, PostgreSQL 53100 disk_full, ENOSPC);
  "busy"  the store is there but did not answer in time (SQLite "database is locked", a starved pool,
          PostgreSQL lock/serialisation timeouts);
  "gone"  the connection to the store broke (PostgreSQL restarting, network);
  None    anything else (a bug or bad data: retrying will not help).
"full", "busy" and "gone" are worth retrying; `StoreRefused` carries one of them with a message for the
operator, and the API answers it with 507 (full) or 503 + Retry-After (busy, gone).
"""

from __future__ import annotations

import errno

from sqlalchemy.exc import DBAPIError
from sqlalchemy.exc import TimeoutError as PoolTimeout

RETRYABLE = ("full", "busy", "gone")
_SQLITE_FULL = ("database or disk is full", "disk is full")
_SQLITE_BUSY = ("database is locked", "database table is locked", "database is busy")
_PG_BUSY = {"55P03", "57014", "40001", "40P01"}  # lock_not_available, query_canceled (timeouts), serialisation
_PG_GONE = {"57P01", "57P02", "57P03", "08000", "08003", "08006", "08001", "08004"}


def _sqlstate(orig) -> str | None:
    return getattr(orig, "sqlstate", None) or getattr(getattr(orig, "diag", None), "sqlstate", None)


def kind_of(exc: BaseException) -> str | None:
    """ "full" | "busy" | "gone" | None (not worth retrying); see the module docstring."""
    if isinstance(exc, StoreRefused):
        return exc.kind
    if isinstance(exc, PoolTimeout):
        return "busy"
    if isinstance(exc, OSError):
        return "full" if exc.errno in (errno.ENOSPC, errno.EDQUOT) else None
    if not isinstance(exc, DBAPIError):
        return None
    orig = exc.orig
    text = str(orig).lower()
    state = _sqlstate(orig)
    if state == "53100" or any(s in text for s in _SQLITE_FULL) or "no space left on device" in text:
        return "full"
    if state in _PG_BUSY or any(s in text for s in _SQLITE_BUSY):
        return "busy"
    if exc.connection_invalidated or state in _PG_GONE or (state or "").startswith("08"):
        return "gone"
    return None


MESSAGES = {
    "full": "the store's disk is full: nothing new can be saved until space is freed",
    "busy": "the store is busy (another write holds it); retry shortly",
    "gone": "the store cannot be reached; retry shortly",
}


class StoreRefused(RuntimeError):
    """A store write that could not be made now (kind "full" | "busy" | "gone"); what was asked is kept
    and retried where the message says so."""

    def __init__(self, kind: str, message: str | None = None):
        self.kind = kind
        super().__init__(message or MESSAGES.get(kind, "the store refused the write"))

    @property
    def status(self) -> int:
        return 507 if self.kind == "full" else 503
