"""Service hardening wired into the app by `install(app)`: request-body limit, CSRF origin check, security
headers (ASGI middleware), safe error rendering (422 / 413 / 503 never crash or echo huge input), and the
small in-memory rate limiters of sign-in and the pointer websocket."""

from __future__ import annotations

from fastapi import FastAPI


def install(app: FastAPI) -> None:
    """Add the middleware and exception handlers (outermost first: headers, origin check, body limit)."""
    from backend.security.body_limit import BodyLimitMiddleware
    from backend.security.errors import install_handlers
    from backend.security.headers import OriginCheckMiddleware, SecurityHeadersMiddleware

    install_handlers(app)
    s = app.state.settings
    app.add_middleware(
        BodyLimitMiddleware,
        default_limit=s.max_body_bytes,
        larger={p: int(s.import_max_mb * 1e6) for p in ("/api/interchange/import", "/api/interchange/recording")},
    )  # study and rig-recording uploads
    app.add_middleware(OriginCheckMiddleware, trusted=s.trusted)
    app.add_middleware(SecurityHeadersMiddleware, view_host=s.view_host)
