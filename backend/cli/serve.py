"""`aclab serve`: run the lab service under uvicorn."""
from __future__ import annotations

import argparse

import uvicorn

from backend.app import create_app


def run(args: argparse.Namespace) -> int:
    settings = args.settings
    host = args.host or settings.host
    port = args.port or settings.port
    print(f"aclab: serving on http://{host}:{port}/")
    uvicorn.run(create_app(settings), host=host, port=port, log_level="info")
    return 0
