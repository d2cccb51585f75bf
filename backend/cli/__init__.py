"""The `aclab` command.  Each sub-command lives in its own module of this package and is listed in
COMMAND_MODULES; a module exposes `register(subparsers)` which adds its parser with `func` set."""
from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES = ["backend.cli.serve", "backend.cli.db", "backend.cli.simulate", "backend.cli.calibrate",
                   "backend.cli.analyse"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aclab", description="Active Constraint Lab")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
