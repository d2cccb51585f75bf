"""`aclab backup PATH` and `aclab restore PATH`: the whole store in one SQLite file.

backup uses SQLite's online backup API (sqlite3.Connection.backup): a consistent snapshot of the database
as of one moment, taken while the server runs and trials are being written (readers and the writer
carry on; pages changed during the copy make SQLite restart it, so what is copied is one committed state),
then checked with PRAGMA integrity_check.  restore checks the file the same way and copies it over the
configured database with the same API — stop the server first (it refuses while one is writing).
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
from pathlib import Path

from sqlalchemy.engine import make_url

from backend.config import get_settings


def _database_file(settings=None) -> Path:
    u = make_url((settings or get_settings()).database_url)
    if u.get_backend_name() != "sqlite" or not u.database or u.database == ":memory:":
        raise SystemExit("aclab: backup/restore handle a SQLite file database only")
    return Path(u.database)


def integrity(path: Path) -> str:
    con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return con.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        con.close()


def backup(src: Path, dest: Path) -> None:
    """Online backup of `src` into a new file `dest` (a half-written dest never replaces a good one)."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + ".partial")
    tmp.unlink(missing_ok=True)
    source = sqlite3.connect(src, timeout=30)
    target = sqlite3.connect(tmp)
    try:
        source.backup(target, pages=1024, sleep=0.005)  # in steps: the writer is never held for long
        target.execute("PRAGMA journal_mode=DELETE")  # a self-contained single file
    finally:
        target.close()
        source.close()
    check = integrity(tmp)
    if check != "ok":
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"backup failed its integrity check: {check}")
    tmp.replace(dest)


def restore(backup_file: Path, dest: Path) -> None:
    backup_file = Path(backup_file)
    if not backup_file.is_file():
        raise FileNotFoundError(f"{backup_file}: no such file")
    check = integrity(backup_file)
    if check != "ok":
        raise RuntimeError(f"{backup_file} fails PRAGMA integrity_check: {check}")
    source = sqlite3.connect(f"file:{backup_file}?mode=ro", uri=True)
    dest.parent.mkdir(parents=True, exist_ok=True)
    target = sqlite3.connect(dest, timeout=1)
    try:
        target.execute("BEGIN IMMEDIATE")  # fails at once if a server is writing
        target.rollback()
        source.backup(target)
    except sqlite3.OperationalError as exc:
        raise RuntimeError(f"{dest} is in use (stop the server first): {exc}") from None
    finally:
        target.close()
        source.close()


def backup_cmd(args: argparse.Namespace) -> int:
    src = _database_file(getattr(args, "settings", None))
    if not src.is_file():
        print(f"aclab: no database at {src}", file=sys.stderr)
        return 2
    try:
        backup(src, Path(args.path))
    except (RuntimeError, OSError, sqlite3.Error) as exc:
        print(f"aclab: backup: {exc}", file=sys.stderr)
        return 1
    print(f"aclab: backed up {src} to {args.path} (integrity ok)")
    return 0


def restore_cmd(args: argparse.Namespace) -> int:
    dest = _database_file(getattr(args, "settings", None))
    try:
        restore(Path(args.path), dest)
    except (RuntimeError, OSError, sqlite3.Error) as exc:
        print(f"aclab: restore: {exc}", file=sys.stderr)
        return 2
    print(f"aclab: restored {dest} from {args.path}")
    return 0
