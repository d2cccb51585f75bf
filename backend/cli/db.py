"""`aclab init-db` and `aclab create-operator`.

init-db: upgrade the database (DATABASE_URL or <ACLAB_DATA_DIR>/aclab.db) to the newest migration, load
the default workspace and protocol once, create the operator from ACLAB_OPERATOR_PASSWORD if none exists.
With --dev-operator (the Makefile's `run` on 127.0.0.1) and still no operator, it creates one with the
default dev password and prints how to sign in.
create-operator: set (or reset) an operator's password, typed twice or read from stdin.
"""

from __future__ import annotations

import argparse
import getpass
import sys

from backend.cli.parsers import DEV_PASSWORD
from backend.db import Database
from backend.db.bootstrap import ensure_operator, has_operator, set_operator_password
from backend.db.engine import shown_url
from backend.passwords import password_problem


def _database(settings):
    return Database(settings.database_url)


def init_db(args: argparse.Namespace) -> int:
    db = _database(args.settings)
    try:
        report = db.startup(args.settings.password)
    except ValueError as exc:
        print(f"aclab: {exc}", file=sys.stderr)
        return 2
    print(
        f"aclab: database ready at {shown_url(db.url)}"
        + (" (default workspace and protocol loaded)" if report["defaults_loaded"] else "")
    )
    if report["operator_created"]:
        print("aclab: operator created from ACLAB_OPERATOR_PASSWORD")
    with db.session() as s, s.begin():
        if not has_operator(s):
            if args.dev_operator:
                ensure_operator(s, DEV_PASSWORD)
                print(
                    f"aclab: sign in with the development password {DEV_PASSWORD!r} "
                    "(change it with `aclab create-operator`)"
                )
            else:
                print("aclab: no operator yet: run `aclab create-operator` or set ACLAB_OPERATOR_PASSWORD")
    return 0


def create_operator(args: argparse.Namespace) -> int:
    if args.password_stdin:
        password = sys.stdin.readline().rstrip("\r\n")
    else:
        password = getpass.getpass("operator password: ")
        if getpass.getpass("repeat: ") != password:
            print("aclab: password: the two entries differ", file=sys.stderr)
            return 2
    problem = password_problem(password)
    if problem:
        print(f"aclab: password: {problem}", file=sys.stderr)
        return 2
    db = _database(args.settings)
    db.upgrade()
    with db.session() as s, s.begin():
        created = set_operator_password(s, password, args.name)
    print(
        f"aclab: operator {args.name!r} "
        f"{'created' if created else 'password changed (every existing sign-in is signed out)'}"
    )
    return 0
