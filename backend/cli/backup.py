"""`aclab backup PATH` and `aclab restore PATH`: the whole store in one SQLite file.

backup is one statement, `VACUUM INTO` (docs/recording.md "Backups"): SQLite copies the database as of one
committed state inside a single read transaction, so trials recording meanwhile neither wait for it (WAL:
the writer carries on) nor restart it — the stepwise online backup API restarted on every chunk a live trial
committed and finished only when recording stopped (150.9 s for a 370 MB store).  The copy is compacted,
in rollback-journal mode (one self-contained file) and checked with PRAGMA integrity_check before it
replaces `PATH`.  restore checks a backup the same way and copies it over the configured database; it
refuses while any `aclab serve` holds the store (backend/db/startup_lock.py `serving`) or a writer is in it.
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
from pathlib import Path

from sqlalchemy.engine import make_url

from backend.config import get_settings
from backend.db.startup_lock import no_server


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
    """Copy `src` into a new file `dest` in one pass (a half-written dest never replaces a good one)."""
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(dest.name + ".partial")
    tmp.unlink(missing_ok=True)
    source = sqlite3.connect(src, timeout=30)
    try:
        source.execute("VACUUM INTO ?", (str(tmp),))
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    finally:
        source.close()
    target = sqlite3.connect(tmp)
    try:
        target.execute("PRAGMA journal_mode=DELETE")  # a self-contained single file (VACUUM INTO's default too)
    finally:
        target.close()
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
    dest.parent.mkdir(parents=True, exist_ok=True)
    with no_server(dest):
        source = sqlite3.connect(f"file:{backup_file}?mode=ro", uri=True)
        target = sqlite3.connect(dest, timeout=1)
        try:
            target.execute("BEGIN IMMEDIATE")  # fails at once if another process is writing
            target.rollback()
            source.backup(target)
        except sqlite3.OperationalError as exc:
            raise RuntimeError(f"{dest} is in use (stop every process using it first): {exc}") from None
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
