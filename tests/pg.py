"""A real PostgreSQL server for the tests, started by the tests themselves: Debian's `postgresql` package
(initdb / pg_ctl under /usr/lib/postgresql/*/bin; `make test` installs it when missing), a temporary data
folder, a free loopback port, trust authentication on 127.0.0.1 only, fsync off (a throw-away cluster).

PostgreSQL refuses to run as root: as root, initdb and the server run as the `postgres` system user (the
package creates it) and the folder is handed to that user.
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import subprocess
import sys
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path

from tests.support import OPERATOR_PASSWORD, ROOT, free_port


def pg_bin() -> Path | None:
    """The newest installed PostgreSQL's bin folder, or None."""
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"), key=lambda p: int(Path(p).parent.parent.name))
    return Path(found[-1]).parent if found else None


def _as_postgres():
    """preexec_fn dropping root to the postgres user (None when not root)."""
    if os.geteuid() != 0:
        return None
    pw = pwd.getpwnam("postgres")

    def drop() -> None:
        os.setgid(pw.pw_gid)
        os.setuid(pw.pw_uid)

    return drop


class PgServer:
    def __init__(self, port: int, admin_url: str):
        self.port, self.admin_url = port, admin_url

    def url(self, name: str) -> str:
        return f"postgresql+psycopg://aclab@127.0.0.1:{self.port}/{name}"

    def new_database(self, prefix: str = "t") -> str:
        """A fresh, empty database on the server; returns its SQLAlchemy URL."""
        import psycopg

        name = f"{prefix}_{uuid.uuid4().hex[:12]}"
        with psycopg.connect(self.admin_url, autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)


@contextmanager
def postgres_server():
    """Start a throw-away PostgreSQL cluster; yield a PgServer; stop and delete it afterwards."""
    bindir = pg_bin()
    if bindir is None:
        raise RuntimeError("PostgreSQL is not installed: run `make postgres` (Debian's postgresql package)")
    folder = Path(tempfile.mkdtemp(prefix="aclab-pg-"))
    data, log = folder / "data", folder / "server.log"
    pre = _as_postgres()
    if pre is not None:
        pw = pwd.getpwnam("postgres")
        os.chown(folder, pw.pw_uid, pw.pw_gid)
    port = free_port()
    run = dict(preexec_fn=pre, capture_output=True, text=True, timeout=120)
    r = subprocess.run(
        [
            str(bindir / "initdb"),
            "-D",
            str(data),
            "-U",
            "aclab",
            "--auth=trust",
            "-E",
            "UTF8",
            "--no-sync",
            "--locale=C.UTF-8",
        ],
        **run,
    )
    if r.returncode != 0:
        shutil.rmtree(folder, ignore_errors=True)
        raise RuntimeError(f"initdb failed: {r.stderr[-2000:]}")
    opts = f"-p {port} -k {folder} -c listen_addresses=127.0.0.1 -c fsync=off -c max_connections=200"
    r = subprocess.run(
        [str(bindir / "pg_ctl"), "-D", str(data), "-l", str(log), "-o", opts, "-w", "-t", "60", "start"], **run
    )
    if r.returncode != 0:
        text = log.read_text() if log.exists() else ""
        shutil.rmtree(folder, ignore_errors=True)
        raise RuntimeError(f"pg_ctl start failed: {r.stderr[-2000:]} {text[-2000:]}")
    try:
        yield PgServer(port, f"postgresql://aclab@127.0.0.1:{port}/postgres")
    finally:
        subprocess.run([str(bindir / "pg_ctl"), "-D", str(data), "-m", "immediate", "-w", "stop"], **run)
        shutil.rmtree(folder, ignore_errors=True)


def init_lab_database(url: str, data_dir: Path, extra_env: dict | None = None) -> None:
    """`aclab init-db` on `url` with the test operator password, once, before several stations start on it
    together (tests/api/test_postgres.py, test_stations.py)."""
    env = {**os.environ, "ACLAB_DATA_DIR": str(data_dir), "ACLAB_OPERATOR_PASSWORD": OPERATOR_PASSWORD}
    env.update({"DATABASE_URL": url, **(extra_env or {})})
    subprocess.run([sys.executable, "-m", "backend.cli", "init-db"], cwd=ROOT, check=True, capture_output=True, env=env)
