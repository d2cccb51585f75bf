"""One page of a list endpoint (issue 31): every `GET` that lists rows pages the same way.

`limit` rows (PAGE by default, at most MAX_PAGE; backend/limits.py) from `offset` (0 by default), in a stable
order by id so that consecutive pages neither overlap nor skip; the number of all matches (filters applied)
in the `X-Total-Count` header and, while rows remain, the next page's address in an RFC 8288 `Link` header
(`rel="next"`: the same query with `offset` moved on).  A route takes `page: Page = Depends(Page.of)` and
returns `page.scalars(s, q)` / `page.rows(s, q)` for a store query (LIMIT/OFFSET and COUNT run in SQL) or
`page.items(seq)` for a list that lives in memory (live sessions, jobs of a station without a store).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from fastapi import Query, Request, Response
from sqlalchemy import Select, func, select
from sqlalchemy.orm import Session

from backend.limits import MAX_PAGE, PAGE


@dataclass(frozen=True)
class Page:
    limit: int
    offset: int
    request: Request
    response: Response

    @classmethod
    def of(
        cls,
        request: Request,
        response: Response,
        limit: int = Query(PAGE, ge=1, le=MAX_PAGE, description="rows per page"),
        offset: int = Query(0, ge=0, le=2**62, description="rows to skip (the next page's is in the Link header)"),
    ) -> Page:
        """The page a request asks for (a FastAPI dependency: a bad limit or offset is a 422 naming it)."""
        return cls(limit, offset, request, response)

    def mark(self, rows: list, total: int) -> list:
        """Set X-Total-Count and, while rows remain after these, Link rel="next"; returns `rows`."""
        self.response.headers["X-Total-Count"] = str(total)
        if self.offset + len(rows) < total:
            nxt = self.request.url.include_query_params(offset=self.offset + len(rows), limit=self.limit)
            self.response.headers["Link"] = f'<{nxt.path}?{nxt.query}>; rel="next"'
        return rows

    def _run(self, s: Session, q: Select, scalars: bool) -> list:
        total = int(s.scalar(select(func.count()).select_from(q.order_by(None).subquery())) or 0)
        res = s.execute(q.limit(self.limit).offset(self.offset))
        return self.mark(list(res.scalars() if scalars else res.all()), total)

    def scalars(self, s: Session, q: Select) -> list:
        """This page of a one-entity query `q` (ordered by a unique key) and the count of all its rows, in SQL."""
        return self._run(s, q, scalars=True)

    def rows(self, s: Session, q: Select) -> list:
        """As `scalars`, for a query of several columns (row tuples)."""
        return self._run(s, q, scalars=False)

    def items(self, seq: Sequence[Any]) -> list:
        """This page of a list held in memory (already in its stable order)."""
        return self.mark(list(seq[self.offset : self.offset + self.limit]), len(seq))
