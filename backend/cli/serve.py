"""`aclab serve`: run the lab service under uvicorn."""

from __future__ import annotations

import argparse
import sys

import uvicorn
from sqlalchemy import select

from backend.app import create_app
from backend.cli.parsers import DEV_PASSWORD
from backend.db import Database
from backend.db.models import Operator
from backend.passwords import verify_password

LOOPBACK = {"127.0.0.1", "localhost", "::1"}
WS_MAX_BYTES = 1 << 20  # uvicorn closes a websocket whose message is larger (1009) before it is buffered


def run(args: argparse.Namespace) -> int:
    settings = args.settings
    host = args.host or settings.host
    port = args.port or settings.port
    problem = refusal(settings.database_url, host, settings.password)
    if problem:
        print(f"aclab: {problem}", file=sys.stderr)
        return 2
    print(f"aclab: serving on http://{host}:{port}/")
    uvicorn.run(
        create_app(settings),
        host=host,
        port=port,
        log_level="info",
        ws_max_size=WS_MAX_BYTES,
        **proxy_options(settings),
    )
    return 0


def proxy_options(settings) -> dict:
    """uvicorn's proxy-header handling: off unless ACLAB_TRUSTED_PROXIES names the proxies (uvicorn's own
    default believes X-Forwarded-For from 127.0.0.1, so any local process could pose as another client and
    skip the sign-in back-off)."""
    if not settings.proxies:
        return {"proxy_headers": False}
    return {"proxy_headers": True, "forwarded_allow_ips": list(settings.proxies)}


def refusal(database_url: str, host: str, password: str | None) -> str | None:
    """Why the service must not start: a bad ACLAB_OPERATOR_PASSWORD, or the development password still set
    while listening off loopback."""
    db = Database(database_url)
    try:
        db.startup(password)
    except ValueError as exc:
        return str(exc)
    if host in LOOPBACK:
        return None
    with db.session() as s:
        if any(verify_password(DEV_PASSWORD, h) for h in s.scalars(select(Operator.password_hash))):
            return (
                f"refusing to serve on {host}: the operator still has the development password; "
                "set a real one with `aclab create-operator` (or serve on 127.0.0.1)"
            )
    return None
