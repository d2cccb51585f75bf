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
    return int(run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
