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
    from backend.security import openapi

    openapi.install(app)
    s = app.state.settings
    app.add_middleware(BodyLimitMiddleware, default_limit=limit_of(s, "max_body_bytes", 1 << 20))
    app.add_middleware(OriginCheckMiddleware, trusted=tuple(getattr(s, "trusted_origins", ()) or ()))
    app.add_middleware(SecurityHeadersMiddleware)


def limit_of(settings, name: str, default):
    return getattr(settings, name, None) or default
