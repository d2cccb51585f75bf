"""Store start-ups at the same moment (backend/db/startup_lock.py), on SQLite and PostgreSQL: four processes
start one empty store together (each waits for a common instant after its imports); every one succeeds and
the store holds one operator, one default protocol and one migration head — without the lock three of four
failed on SQLite with "table alembic_version already exists"."""

from __future__ import annotations

import subprocess
import sys
import time

from sqlalchemy import func, select

from backend.db import Database
from backend.db.migrate import current_revision, head_revision
from backend.db.models import Operator, Protocol
from device.contract import DEFAULT_PROTOCOL_NAME
from tests.support import ROOT

CHILD = """
import sys, time
from backend.db import Database
db = Database(sys.argv[1])
time.sleep(max(0.0, float(sys.argv[2]) - time.time()))
print(db.startup(operator_password="racing-password-123"))
"""


def test_simultaneous_start_ups_of_an_empty_store_all_succeed_once(store_url):
    at = time.time() + 6.0  # after every child's imports
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, store_url, repr(at)],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )  # fmt: skip
        for _ in range(4)
    ]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0, 0], [err[-600:] for _, err in outs]
    created = [("'operator_created': True" in out) for out, _ in outs]
    assert sum(created) == 1  # exactly one of them created the operator
    db = Database(store_url)
    with db.session() as s:
        assert s.scalar(select(func.count()).select_from(Operator)) == 1
        assert s.scalar(select(func.count()).select_from(Protocol).where(Protocol.name == DEFAULT_PROTOCOL_NAME)) == 1
    assert current_revision(db.engine) == head_revision()
