"""The store's own clock: `db_now(offset_s)` is a SQL expression for "now + offset_s" evaluated by the
database, so every station that writes or judges a lease reads the same clock (docs/recording.md "One
clock").  A station whose own clock runs 40 s fast no longer sees another station's lease as expired.

PostgreSQL: `statement_timestamp()` (the server's time at the statement's start, timestamptz).
SQLite: `strftime('%Y-%m-%d %H:%M:%f', 'now', …)` padded to microseconds — the very text SQLAlchemy stores
for a DateTime on SQLite, so comparisons with stored values are comparisons of equal-format UTC strings.  A
SQLite file is only ever shared by processes of one machine, so its clock is that machine's.
Hand-written: SQLAlchemy's `func.now()` renders CURRENT_TIMESTAMP on SQLite, which has whole seconds and a
different text format than the stored values.
"""

from __future__ import annotations

import math

from sqlalchemy.ext.compiler import compiles
from sqlalchemy.sql.expression import FunctionElement

from backend.db.models import UTCDateTime


class db_now(FunctionElement):  # noqa: N801 - reads like the SQL function it stands for
    """`now() + offset_s` on the database's clock (a timezone-aware UTC datetime)."""

    type = UTCDateTime()
    inherit_cache = False
    name = "db_now"

    def __init__(self, offset_s: float = 0.0):
        if not math.isfinite(offset_s):
            raise ValueError(f"offset_s: must be finite, got {offset_s!r}")
        self.offset_s = float(offset_s)
        super().__init__()


def _seconds(v: float) -> str:
    return f"{v:+.6f}"  # a float formatted by us, never user text: safe to render as a literal


@compiles(db_now, "postgresql")
def _pg(element: db_now, compiler, **kw) -> str:
    if element.offset_s == 0.0:
        return "statement_timestamp()"
    return f"(statement_timestamp() + interval '{_seconds(element.offset_s)} seconds')"


@compiles(db_now, "sqlite")
def _sqlite(element: db_now, compiler, **kw) -> str:
    return f"(strftime('%Y-%m-%d %H:%M:%f', 'now', '{_seconds(element.offset_s)} seconds') || '000')"


@compiles(db_now)
def _other(element: db_now, compiler, **kw) -> str:
    if element.offset_s == 0.0:
        return "CURRENT_TIMESTAMP"
    return f"(CURRENT_TIMESTAMP + interval '{_seconds(element.offset_s)} seconds')"


def read_now(conn) -> object:
    """The database's current time (one round trip), e.g. to tell how long a lease has left."""
    from sqlalchemy import select

    return conn.execute(select(db_now())).scalar_one()
