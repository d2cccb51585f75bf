"""Ctrl-C and `kill` for the long CLI commands (`aclab simulate`, `aclab sweep`), never in the middle of a
store write.

Python raises KeyboardInterrupt between any two bytecodes, so a signal could land inside SQLAlchemy's
commit or rollback of a cohort's batch of trials and leave a connection holding SQLite's write lock: the
cohort could then not be marked interrupted and stayed "running" (seen once, at CI's load). With
`interrupt_on_signals()` installed, SIGINT and SIGTERM raise KeyboardInterrupt at once outside a
`shielded()` block and at its end inside one, so every write finishes or rolls back whole first."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

_depth = 0  # shielded() blocks open (signal handlers run in the main thread only)
_pending: int | None = None  # a signal that came during one


def _handler(signum: int, _frame) -> None:
    global _pending
    if _depth:
        _pending = signum
        return
    raise KeyboardInterrupt(f"signal {signum}")


def interrupt_on_signals() -> None:
    """SIGINT and SIGTERM end the command as KeyboardInterrupt, deferred past any shielded() block."""
    signal.signal(signal.SIGINT, _handler)
    signal.signal(signal.SIGTERM, _handler)


@contextmanager
def shielded() -> Iterator[None]:
    """A block a signal does not interrupt: it is raised when the outermost block ends (a no-op where
    interrupt_on_signals() was not installed: jobs and workers keep their own handling)."""
    global _depth, _pending
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if not _depth and _pending is not None:
            signum, _pending = _pending, None
            raise KeyboardInterrupt(f"signal {signum}")
