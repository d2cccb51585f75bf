"""How long the store's long writes hold SQLite's write lock (issue 24: "long writes never hold the write lock
for more than a fraction of a second").  A probe process takes the write lock (BEGIN IMMEDIATE; COMMIT) every
5 ms on its own connection and records how long each take waited: the longest wait is the longest single
hold by anyone else.  Each phase runs one of the store's long writes on a real SQLite file, with the probe.

    .venv/bin/python bench/bench_write_lock.py [--subjects 2]

Phases: a virtual cohort written as before (one transaction per subject) and as now (a transaction per
TX_BYTES of encoded samples, backend/cohorts.py), side by side; the datasets built from it
(segments per trial, then the dataset rows), a 500-task protocol (the largest a body may hold), deleting
the datasets with their models, deleting the cohort's trials (chunks cascade).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sqlalchemy import delete, select  # noqa: E402

from backend.db import Database  # noqa: E402
from backend.db.engine import Store  # noqa: E402
from backend.db.models import Dataset, FittedModel, Protocol, ProtocolTask, Task, Trial  # noqa: E402
from bench.header import header  # noqa: E402
from bench.scratch import scratch_folder  # noqa: E402

PROBE = r"""
import json, sqlite3, sys, time
con = sqlite3.connect(sys.argv[1], timeout=600, isolation_level=None)
waits = []
print("ready", flush=True)
for line in sys.stdin:
    if line.strip() == "stop":
        break
    if line.strip() != "go":
        continue
    waits.clear()
    while True:
        t0 = time.perf_counter()
        con.execute("BEGIN IMMEDIATE")
        con.execute("COMMIT")
        waits.append(time.perf_counter() - t0)
        import select
        r, _, _ = select.select([sys.stdin], [], [], 0.005)
        if r:
            break
    print(json.dumps({"n": len(waits), "max": max(waits), "p99": sorted(waits)[int(0.99 * (len(waits) - 1))]}),
          flush=True)
"""


class Probe:
    """The probe process: `measure(fn)` runs fn while it takes the write lock every 5 ms."""

    def __init__(self, db_file: Path):
        self.p = subprocess.Popen(
            [sys.executable, "-c", PROBE, str(db_file)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
        )
        assert self.p.stdout.readline().strip() == "ready"

    def measure(self, fn) -> tuple[dict, float]:
        self.p.stdin.write("go\n")
        self.p.stdin.flush()
        time.sleep(0.05)
        t0 = time.perf_counter()
        fn()
        took = time.perf_counter() - t0
        time.sleep(0.05)
        self.p.stdin.write("end\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline()), took

    def close(self):
        self.p.stdin.write("stop\n")
        self.p.stdin.flush()
        self.p.wait(10)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=2)
    args = ap.parse_args()
    print(header())
    from backend import cohorts
    from backend.analysis.datasets import build_datasets
    from backend.analysis.training import train
    from backend.cohorts import run_cohort

    folder = scratch_folder(None, "aclab-lock-")
    url = f"sqlite:///{folder / 'lock.db'}"
    db = Database(url)
    db.startup()
    probe = Probe(folder / "lock.db")
    noop = lambda *a, **k: None  # noqa: E731
    rows = []
    out: dict = {}

    def cohort():
        out["cohort"] = run_cohort(url, n_subjects=args.subjects, seed=1, workers=1)

    def cohort_per_subject():  # as before issue 24: one transaction per subject, whatever its size
        saved, cohorts.TX_BYTES = cohorts.TX_BYTES, float("inf")
        try:
            run_cohort(url, n_subjects=args.subjects, seed=2, workers=1)
        finally:
            cohorts.TX_BYTES = saved

    def datasets():
        out["ds"] = build_datasets(noop, Store(url), {"source": "virtual"}, seed=0)
        for d in out["ds"]["datasets"]:
            train(noop, Store(url), d["id"], classifiers=["baseline", "contact_time"])

    def protocol():
        with db.session() as s, s.begin():
            ids = list(s.scalars(select(Task.id)))
            p = Protocol(name="500 tasks")
            p.items = [ProtocolTask(position=i, task_id=ids[i % len(ids)]) for i in range(500)]
            s.add(p)

    def drop_datasets():
        with db.session() as s, s.begin():
            s.execute(delete(FittedModel))
            s.execute(delete(Dataset))

    def drop_trials():
        with db.session() as s:
            ids = list(s.scalars(select(Trial.id)))
        for tid in ids:  # as DELETE /api/trials/{id}: one transaction per trial
            with db.session() as s, s.begin():
                s.delete(s.get(Trial, tid))

    for name, fn in [
        (f"cohort, {args.subjects} subj. x 20 tasks, 1 tx per subject (before)", cohort_per_subject),
        (f"cohort, {args.subjects} subj. x 20 tasks, tx <= {cohorts.TX_BYTES >> 20} MiB", cohort),
        ("datasets + 2 classifiers trained", datasets),
        ("protocol of 500 tasks", protocol),
        ("delete datasets and models", drop_datasets),
        ("delete the cohort's trials, one by one", drop_trials),
    ]:
        stats, took = probe.measure(fn)
        rows.append((name, took, stats))
    probe.close()
    print(f"longest wait of a writer for SQLite's write lock while each long write ran (probe every 5 ms; {folder})")
    print(f"  {'phase':52s} {'took s':>8s} {'probes':>7s} {'max wait ms':>12s} {'p99 ms':>8s}")
    for name, took, st in rows:
        print(f"  {name:52s} {took:8.2f} {st['n']:7d} {1e3 * st['max']:12.1f} {1e3 * st['p99']:8.1f}")


if __name__ == "__main__":
    main()
