"""`aclab serve`: run the lab service under uvicorn."""
from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="start the lab service (FastAPI under uvicorn)")
    p.add_argument("--host", default=None, help="listen address (default ACLAB_HOST or 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default ACLAB_PORT or 8000)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import uvicorn

    from backend.app import create_app
    from backend.config import get_settings

    settings = get_settings()
    host = args.host or settings.host
    port = args.port or settings.port
    print(f"aclab: serving on http://{host}:{port}/")
    uvicorn.run(create_app(settings), host=host, port=port, log_level="info")
    return 0
