"""The store refuses a NUL character in text on every backend (issue 24).

SQLite stores a NUL in a TEXT value and PostgreSQL refuses it with a driver error (a 500 through the API), so
the same request would be kept on one backend and fail on the other.  Request bodies are refused first with
a 422 naming the field (backend/schemas/common.py `Body`); this hook on every engine is the net under
everything else that reaches the store — a path or query value used in a lookup, an imported file, a job —
and raises `NulInText` (HTTP 422, backend/security/errors.py) before the statement runs.  JSON columns are
serialised with the NUL escaped ("\\u0000"), which both backends keep as text.
"""

from __future__ import annotations

from collections.abc import Iterable


class NulInText(ValueError):
    """A text value bound to a statement holds a NUL character."""

    def __init__(self, table: str | None = None):
        self.table = table
        super().__init__("text must not contain a NUL character (\\u0000)" + (f" ({table})" if table else ""))


def _values(parameters) -> Iterable:
    if isinstance(parameters, dict):
        return parameters.values()
    if isinstance(parameters, (list, tuple)):
        return parameters
    return ()


def _has_nul(parameters, executemany: bool) -> bool:
    rows = parameters if executemany else (parameters,)
    for row in rows or ():
        for v in _values(row):
            if isinstance(v, str) and "\x00" in v:
                return True
    return False


def refuse_nul(conn, cursor, statement, parameters, *, context, executemany) -> None:
    """`before_cursor_execute` hook (backend/db/engine.py installs it on every engine with `named=True`: SQLAlchemy
    passes the six arguments by name, so the last two can be keyword-only)."""
    if _has_nul(parameters, executemany):
        table = None
        if context is not None and getattr(context, "compiled", None) is not None:
            table = getattr(getattr(context.compiled, "statement", None), "table", None)
        raise NulInText(getattr(table, "name", None))
