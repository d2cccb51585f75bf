"""backend/runner/blocks.py `assign_order` under concurrency, on SQLite and PostgreSQL: a second session created
while the first one's transaction is still open waits for it and counts it, so the two get different orders
(without the protocol-row lock both would count the same subjects and get the same order)."""

from __future__ import annotations

import threading
import time

from backend.db import Database
from backend.db.models import Protocol, Subject, SubjectSession
from backend.runner.blocks import assign_order
from models.adaptive_study import ORDERS


def _setup(db: Database) -> tuple[int, list[int]]:
    with db.session() as s, s.begin():
        p = Protocol(name="blocks-race", counterbalance=True)
        subjects = [Subject(code=f"R{i}") for i in range(2)]
        s.add_all([p, *subjects])
        s.flush()
        return p.id, [x.id for x in subjects]


def _create(db: Database, pid: int, sid: int, hold_s: float, taken: threading.Event | None, out: dict) -> None:
    with db.session() as s, s.begin():
        order = assign_order(s, sid, s.get(Protocol, pid))
        s.add(SubjectSession(subject_id=sid, protocol_id=pid, token=f"t{sid}", block_order=order))
        s.flush()
        out[sid] = (order, time.perf_counter())
        if taken is not None:
            taken.set()
        time.sleep(hold_s)  # the transaction stays open: a racing creation must wait for its commit


def test_a_racing_creation_waits_for_the_open_one_and_gets_the_other_order(store_url):
    db = Database(store_url)
    db.startup()
    pid, (a, b) = _setup(db)
    out: dict = {}
    taken = threading.Event()
    first = threading.Thread(target=_create, args=(db, pid, a, 0.6, taken, out))
    first.start()
    assert taken.wait(10)
    t0 = time.perf_counter()
    _create(db, pid, b, 0.0, None, out)
    first.join(10)
    assert out[a][0] == ORDERS[(0 + pid) % 2]
    assert out[b][0] == ORDERS[(1 + pid) % 2]  # it counted the first subject
    assert out[b][1] - t0 >= 0.3  # and it waited for the first transaction to end
