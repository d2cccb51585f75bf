"""The `aclab` command.  The sub-commands' parsers are in backend/cli/parsers.py; each names its
implementation as "module:function" (backend/cli/serve.py, db.py, simulate.py, calibrate.py, analyse.py).

Deliberately lazy import: `main` imports a command's module only when that command runs (importlib below),
so `aclab --help` and `aclab init-db` start without loading the web service, torch or matplotlib that the
other commands need (the service itself defers the analysis libraries: docs/architecture.md, "Start-up").
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from backend.cli.parsers import COMMANDS
from backend.config import SettingsError, get_settings


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aclab", description="Active Constraint Lab")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse the command line, read the settings from the environment once, run the command with them
    (`args.settings`); a bad environment variable is a start-up error naming it (exit code 2)."""
    args = build_parser().parse_args(argv)
    try:
        args.settings = get_settings()
    except SettingsError as exc:
        print(exc, file=sys.stderr)
        return 2
    module, _, name = args.func.partition(":")
    run = getattr(importlib.import_module(module), name)  # the lazy import (see the module docstring)
    try:
        return int(run(args) or 0)
    except Exception as exc:
        message = store_failure(exc, args.settings.database_url)
        if message is None:
            raise
        print(f"aclab {args.command}: {message}", file=sys.stderr)
        return 1


def store_failure(exc: Exception, database_url: str) -> str | None:
    """A one-line message for an error of the store (unreachable, refused, unreadable URL), the URL shown
    without its password; also any other error whose text would carry the password.  None: not such an error
    (it propagates with its traceback)."""
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError, DBAPIError, NoSuchModuleError

    from backend.db.engine import shown_url

    try:
        secret = make_url(database_url).password
    except Exception:
        secret = None
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if secret:
        text = text.replace(str(secret), "***")
    if isinstance(exc, ArgumentError | NoSuchModuleError):
        return f"DATABASE_URL ({shown_url(database_url)}) is not a database URL aclab can use: {text}"
    if isinstance(exc, DBAPIError):
        return f"the database at {shown_url(database_url)} cannot be used: {text}"
    if secret and str(secret) in "".join(traceback.format_exception(exc)):
        return f"{type(exc).__name__}: {text}"
    return None


if __name__ == "__main__":
    sys.exit(main())
