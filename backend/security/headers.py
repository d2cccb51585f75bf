"""CSRF origin check and security headers (pure ASGI middleware).

OriginCheckMiddleware: a state-changing request (POST/PUT/PATCH/DELETE) or a websocket whose `Origin` (or,
without one, `Referer`) is not this server's own origin — scheme://Host — nor a trusted origin is refused
with 403 before any handler runs.  Browsers send Origin on every cross-origin POST (a form on another
port of localhost included, which SameSite cookies do not stop: same site, other origin); clients
without either header (curl, httpx, the CLI) are not browsers riding a cookie and pass.

SecurityHeadersMiddleware: X-Content-Type-Options: nosniff, Referrer-Policy: no-referrer, and anti-framing
(X-Frame-Options: SAMEORIGIN + CSP frame-ancestors 'self': the analysis page frames its reports) on every response — except the subject's task view
(/s/{token}/view/…), which the subject page frames from the loopback alias host (see backend/api/runner.py):
it may be framed by this server's own host names only.
"""

from __future__ import annotations

import json
import re
from urllib.parse import urlsplit

SAFE_METHODS = {"GET", "HEAD", "OPTIONS", "TRACE"}
VIEW_PATH = re.compile(r"^/s/[^/]+/view/")
LOOPBACK_ALIASES = ("127.0.0.1", "localhost")


def _header(scope, name: bytes) -> str | None:
    for k, v in scope.get("headers", ()):
        if k == name:
            return v.decode("latin-1")
    return None


def _origin_of(url: str) -> str | None:
    try:
        u = urlsplit(url)
    except ValueError:
        return None
    if not u.scheme or not u.netloc:
        return None
    return f"{u.scheme}://{u.netloc}".lower()


def own_origins(scope) -> set[str]:
    host = (_header(scope, b"host") or "").lower()
    scheme = scope.get("scheme", "http")
    scheme = {"ws": "http", "wss": "https"}.get(scheme, scheme)
    return {f"{scheme}://{host}"} if host else set()


class OriginCheckMiddleware:
    def __init__(self, app, trusted: tuple[str, ...] = ()):
        self.app = app
        self.trusted = {t.rstrip("/").lower() for t in trusted}

    def allowed(self, scope) -> tuple[bool, str]:
        origin = _header(scope, b"origin")
        if origin is None:
            ref = _header(scope, b"referer")
            if ref is None:
                return True, ""
            origin = _origin_of(ref) or "null"
        origin = origin.rstrip("/").lower()
        ok = origin in own_origins(scope) or origin in self.trusted
        return ok, origin

    async def __call__(self, scope, receive, send):
        kind = scope["type"]
        if kind == "http" and scope.get("method", "GET") not in SAFE_METHODS or kind == "websocket":
            ok, origin = self.allowed(scope)
            if not ok:
                if kind == "websocket":
                    await send({"type": "websocket.close", "code": 4403, "reason": "cross-origin"})
                    return
                body = json.dumps(
                    {"detail": f"cross-origin request refused (Origin {origin[:100]!r} is not this server)"},
                    ensure_ascii=True,
                ).encode()
                await send(
                    {
                        "type": "http.response.start",
                        "status": 403,
                        "headers": [
                            (b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()),
                        ],
                    }
                )
                await send({"type": "http.response.body", "body": body})
                return
        await self.app(scope, receive, send)


def frame_ancestors(scope, view_host: str | None = None) -> str:
    """The origins that may frame the subject's task view: this host under its loopback aliases and
    ACLAB_VIEW_HOST, same scheme and port."""
    host = (_header(scope, b"host") or "").lower()
    port = host.rsplit(":", 1)[1] if ":" in host and not host.endswith("]") else ""
    names = set(LOOPBACK_ALIASES) | {host.rsplit(":", 1)[0]} | ({view_host} if view_host else set())
    scheme = scope.get("scheme", "http")
    return " ".join(["'self'"] + sorted(f"{scheme}://{n}{':' + port if port else ''}" for n in names if n))


class SecurityHeadersMiddleware:
    def __init__(self, app, view_host: str | None = None):
        self.app, self.view_host = app, view_host

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        framed = bool(VIEW_PATH.match(scope.get("path", "")))
        extra = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"no-referrer")]
        if framed:
            extra.append(
                (b"content-security-policy", f"frame-ancestors {frame_ancestors(scope, self.view_host)}".encode())
            )
        else:
            extra += [(b"x-frame-options", b"SAMEORIGIN"), (b"content-security-policy", b"frame-ancestors 'self'")]

        async def send_with_headers(msg):
            if msg["type"] == "http.response.start":
                have = {k.lower() for k, _ in msg.get("headers", ())}
                msg = {**msg, "headers": list(msg.get("headers", ())) + [h for h in extra if h[0] not in have]}
            await send(msg)

        await self.app(scope, receive, send_with_headers)
