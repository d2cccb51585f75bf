"""Request-body limit enforced before any parsing (pure ASGI middleware, so nothing is buffered).

A declared Content-Length above the limit is answered 413 at once; a streamed (chunked) body is counted as
it arrives and cut off with 413 once it passes the limit, so a 200 MB post never lives in the server's
memory.  The default limit is 1 MiB (ACLAB_MAX_BODY_BYTES); `larger` names path prefixes that need more
(the study upload POST /api/interchange/import: ACLAB_IMPORT_MAX_MB)."""

from __future__ import annotations

import json

from starlette.exceptions import HTTPException


class _TooLarge(HTTPException):
    """An HTTPException, so FastAPI's body reader passes it on (it turns other errors into 400)."""

    def __init__(self, limit: int):
        super().__init__(413, f"request body too large (limit {limit} bytes)", headers={"Connection": "close"})


def _413(limit: int) -> tuple[dict, dict]:
    body = json.dumps({"detail": f"request body too large (limit {limit} bytes)"}).encode()
    start = {
        "type": "http.response.start",
        "status": 413,
        "headers": [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
            (b"connection", b"close"),
        ],
    }
    return start, {"type": "http.response.body", "body": body}


class BodyLimitMiddleware:
    def __init__(self, app, default_limit: int = 1 << 20, larger: dict[str, int] | None = None):
        self.app = app
        self.default_limit = int(default_limit)
        self.larger = dict(larger or {})

    def limit_for(self, path: str) -> int:
        for prefix, lim in self.larger.items():
            if path.startswith(prefix):
                return lim
        return self.default_limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        limit = self.limit_for(scope.get("path", ""))
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = limit + 1
                if declared > limit:
                    start, body = _413(limit)
                    await send(start)
                    await send(body)
                    return
        seen = 0
        started = False

        async def counted_receive():
            nonlocal seen
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > limit:
                    raise _TooLarge(limit)
            return msg

        async def tracked_send(msg):
            nonlocal started
            if msg["type"] == "http.response.start":
                started = True
            await send(msg)

        try:
            await self.app(scope, counted_receive, tracked_send)
        except _TooLarge:
            if not started:
                start, body = _413(limit)
                await send(start)
                await send(body)
