"""What keeping the lab's jobs in the store costs (backend/job_store.py, issue 29 §2), on SQLite and on a local
PostgreSQL 15 (tests/pg.py), side by side: a job's insert, a progress write, a heartbeat tick (renewal and
the cancel-request read every station with jobs does each second), a listing of 200 of 300 jobs, and the
cancel round trip between two stations on one store — station B asks, station A (a JobManager with a real
job process) reads the request at its next heartbeat and ends the job's process group — timed at B.

    .venv/bin/python bench/bench_job_store.py [--n 100] [--cancels 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import uuid
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from backend.db.engine import Database  # noqa: E402
from backend.job_store import JobStore  # noqa: E402
from backend.jobs import JobManager  # noqa: E402
from bench.header import header  # noqa: E402
from tests.hardening import jobfns  # noqa: E402
from tests.pg import postgres_server  # noqa: E402


def _ms(f, n: int) -> float:
    times = []
    for i in range(n):
        t0 = time.perf_counter()
        f(i)
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def measure(url: str, n: int, cancels: int) -> dict:
    Database(url).startup()
    a = JobStore(url, "bench-A", uuid.uuid4().hex[:12])
    ids = [uuid.uuid4().hex[:12] for _ in range(3 * n)]
    out = {
        "insert": _ms(lambda i: a.insert(ids[i], "bench", {"subjects": 12}), 3 * n),
        "write": _ms(lambda i: a.write(ids[i], progress=i / n, message=f"{i}/{n} trials"), n),
        "tick": _ms(lambda i: a.tick(), n),
        "list": _ms(lambda i: a.list(limit=200), max(5, n // 5)),
    }
    station_a = JobManager(store=JobStore(url, "bench-A", uuid.uuid4().hex[:12]))
    station_b = JobManager(store=JobStore(url, "bench-B", uuid.uuid4().hex[:12]))
    rounds = []
    try:
        for _ in range(cancels):
            job = station_a.submit("bench", jobfns.sleeper, seconds=120)
            deadline = time.monotonic() + 120
            while station_a.get(job.id).status != "running" and time.monotonic() < deadline:
                time.sleep(0.02)
            t0 = time.perf_counter()
            outcome, row = station_b.cancel_anywhere(job.id)
            rounds.append(time.perf_counter() - t0)
            assert outcome == "cancelled" and row["status"] == "cancelled", (outcome, row)
    finally:
        station_a.shutdown()
        station_b.shutdown()
    out["cancel"] = 1e3 * statistics.median(rounds)
    out["cancel_max"] = 1e3 * max(rounds)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--cancels", type=int, default=5)
    args = ap.parse_args()
    print(header())
    print(f"{args.n} writes/ticks, {3 * args.n} jobs listed 200 at a time, {args.cancels} cancel round trips")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        results["SQLite"] = measure(f"sqlite:///{Path(tmp) / 'jobs.db'}", args.n, args.cancels)
    with postgres_server() as pg:
        results["PostgreSQL 15 (local, fsync off)"] = measure(pg.new_database("jobs"), args.n, args.cancels)
    for name, r in results.items():
        print(
            f"  {name}: insert {r['insert']:.2f} ms, progress write {r['write']:.2f} ms, heartbeat tick "
            f"{r['tick']:.2f} ms, list 200 {r['list']:.2f} ms; cancel from another station: median "
            f"{r['cancel']:.0f} ms, max {r['cancel_max']:.0f} ms (median of {args.cancels})"
        )
    print(f"load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
