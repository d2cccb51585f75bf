"""Trial leases on the database's clock (backend/db/clock.py, store_link, bootstrap.mark_interrupted), on a
SQLite file and on PostgreSQL: a lease is "now + lease" of the store's clock whatever the station's clock
says; an expired lease is ended as interrupted with an end reason and its lease columns cleared; a renewal
says which trials the store still gives the station; a trial the store ended keeps its status when its
station finishes it late; the one-live-trial index refuses a second running trial of a session."""

from __future__ import annotations

import time
from datetime import timedelta

import pytest
from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError

from backend.db import Database
from backend.db.bootstrap import LEASE_EXPIRED, NO_LEASE, mark_interrupted
from backend.db.clock import db_now, read_now
from backend.db.models import Protocol, Subject, SubjectSession, Task, Trial, utcnow
from backend.db.sample_writer import TrialWriter
from backend.runner import store_link


@pytest.fixture()
def db(store_url):
    d = Database(store_url)
    d.startup()
    return d


def _session(db, status="running") -> int:
    with db.session() as s, s.begin():
        subj = Subject(code=f"L{time.monotonic_ns()}")
        s.add(subj)
        s.flush()
        proto = s.scalar(select(Protocol).limit(1))
        sess = SubjectSession(subject_id=subj.id, protocol_id=proto.id, token=f"t{time.monotonic_ns()}", status=status)
        s.add(sess)
        s.flush()
        return sess.id


def _task(db) -> int:
    with db.session() as s:
        return s.scalar(select(Task.id).limit(1))


def _open(db, session_id, owner, lease):
    return TrialWriter.open(
        db.engine, task_id=_task(db), source="mouse", session_id=session_id, lease=(owner, lease)
    ).trial_id


def _trial(db, tid) -> Trial:
    with db.session() as s:
        return s.get(Trial, tid)


def test_db_now_is_the_stores_clock_and_compares_with_stored_times(db):
    with db.engine.connect() as c:
        now = read_now(c)
        later = c.execute(select(db_now(30.0))).scalar_one()
    assert abs((later - now).total_seconds() - 30.0) < 1.0
    assert abs((now - utcnow()).total_seconds()) < 5.0  # this machine's clock and the store's agree here


def test_a_lease_is_judged_on_the_stores_clock_not_the_stations(db):
    """A station whose clock runs 40 s fast wrote its lease with its own clock before: here the lease is
    the store's now + 15 s, so the reaper (any station) leaves it alone until the store's clock passes it."""
    sid = _session(db)
    tid = _open(db, sid, "station-a", db_now(15.0))
    with db.session() as s, s.begin():
        assert mark_interrupted(s, alive_owner="station-b") == 0  # as the skewed station B would call it
    assert _trial(db, tid).status == "running"
    with db.session() as s, s.begin():  # the lease runs out (its station stopped renewing): now it ends
        s.execute(update(Trial).where(Trial.id == tid).values(lease_until=db_now(-1.0)))
    with db.session() as s, s.begin():
        assert mark_interrupted(s, alive_owner="station-b") == 1
    t = _trial(db, tid)
    assert t.status == "interrupted" and t.params["end_reason"] == LEASE_EXPIRED
    assert t.lease_owner is None and t.lease_until is None and t.ended_at is not None


def test_a_trial_without_a_lease_gets_its_own_end_reason_and_a_given_reason_is_kept(db):
    a, b = _session(db), _session(db)
    ta = TrialWriter.open(db.engine, task_id=_task(db), source="mouse", session_id=a).trial_id
    tb = _open(db, b, "gone", db_now(-5.0))
    with db.session() as s, s.begin():
        t = s.get(Trial, tb)
        t.params = {**t.params, "end_reason": "its servo process died"}
    with db.session() as s, s.begin():
        assert mark_interrupted(s) == 2
    assert _trial(db, ta).params["end_reason"] == NO_LEASE
    assert _trial(db, tb).params["end_reason"] == "its servo process died"


def test_renewal_names_the_trials_the_store_still_gives_the_station(db):
    s1, s2 = _session(db), _session(db)
    t1, t2 = _open(db, s1, "me", db_now(15.0)), _open(db, s2, "me", db_now(15.0))
    with db.session() as s, s.begin():  # another station ended t2 (its lease had expired there)
        s.execute(update(Trial).where(Trial.id == t2).values(status="interrupted", lease_owner=None))
    before = _trial(db, t1).lease_until
    time.sleep(0.05)
    assert store_link.renew_leases(db, [t1, t2], "me", 30.0) == {t1}
    assert _trial(db, t1).lease_until - before > timedelta(seconds=10)
    # the station finishes t2 late: its figures are kept, the store's status stands
    w = TrialWriter(db.engine, t2)
    w.finish("completed", m=1.0, quality={"flags": []})
    t = _trial(db, t2)
    assert t.status == "interrupted" and t.m == 1.0


def test_a_second_running_trial_of_a_session_is_refused_by_the_index(db):
    sid = _session(db)
    _open(db, sid, "a", db_now(15.0))
    with pytest.raises(IntegrityError):
        _open(db, sid, "b", db_now(15.0))


def test_the_store_decides_a_sessions_status_and_who_runs_its_trial(db):
    sid = _session(db)
    tid = _open(db, sid, "a", db_now(15.0))
    assert store_link.running_elsewhere(db, sid, "b") == {
        "trial_id": tid,
        "owner": "a",
        "lease_until": _trial(db, tid).lease_until,
    }
    assert store_link.running_elsewhere(db, sid, "a") is None
    assert store_link.end_session(db, sid, "aborted") is True
    assert store_link.end_session(db, sid, "aborted") is False  # already ended: nothing changes
    assert store_link.session_statuses(db, [sid]) == {sid: "aborted"}
    with db.session() as s:
        before = s.get(SubjectSession, sid).position
    assert before == {"next_index": 0}  # the checkpoint is untouched by an abort from another station
