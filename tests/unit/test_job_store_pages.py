"""Pages of the jobs table (backend/job_store.py, GET /api/jobs and /api/simulate): on a SQLite file and on
PostgreSQL, `count` is the number of jobs `list` pages through — for `active` too, whose freshness test
(heartbeat within LEASE_S on the database's clock) now runs in SQL — and pages of 3 cover the whole list once,
in order (newest first, ties by id)."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import update
from sqlalchemy.orm import Session

from backend.db import Database
from backend.db.models import JobRow
from backend.job_store import LEASE_S, JobStore, db_now


def test_count_matches_what_the_pages_list_with_stale_and_finished_jobs(store_url):
    Database(store_url).startup()
    st = JobStore(store_url, "A", "owner-a")
    ids = [f"j{i:02d}" for i in range(11)]
    for i, jid in enumerate(ids):
        st.insert(jid, ("cohort", "training")[i % 2], {})
    stale, done = ids[:3], ids[3:5]
    with Session(st.engine) as s, s.begin():
        old = db_now(s) - timedelta(seconds=4 * LEASE_S)
        s.execute(update(JobRow).where(JobRow.id.in_(stale)).values(heartbeat_at=old))
        s.execute(update(JobRow).where(JobRow.id.in_(done)).values(status="done"))
    fresh = set(ids) - set(stale) - set(done)
    for kind, active in ((None, False), (None, True), ("cohort", True), ("training", False)):
        whole = [j["id"] for j in st.list(kind, active, limit=1000)]
        assert st.count(kind, active) == len(whole), (kind, active)
        assert [j["id"] for off in range(0, len(whole), 3) for j in st.list(kind, active, 3, off)] == whole
        kinds = {jid for i, jid in enumerate(ids) if kind is None or ("cohort", "training")[i % 2] == kind}
        assert set(whole) == (kinds & fresh if active else kinds), (kind, active)
    assert st.count(None, True) == len(fresh) == 6  # the stale and the finished ones are not active
