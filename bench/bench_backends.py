"""SQLite vs PostgreSQL, side by side in one run (issue 18 §4): the sustained sample write rate with one
commit per 250-sample chunk (as the servo loop's writer commits) and the time to read a 60 s trial back.
PostgreSQL is a throw-away local server started here (tests/pg.py: Debian's initdb/pg_ctl, loopback port,
fsync off — so its write figure is an upper bound for a durable server; SQLite runs WAL, synchronous=NORMAL).

    .venv/bin/python bench/bench_backends.py [--trials 4]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from sqlalchemy import select  # noqa: E402

from backend.db import Database  # noqa: E402
from backend.db.models import Task  # noqa: E402
from backend.db.sample_writer import TrialWriter  # noqa: E402
from backend.db.samples import CHUNK_SAMPLES, read_samples  # noqa: E402
from bench.header import header  # noqa: E402
from bench.store_synthetic import synthetic_trial  # noqa: E402
from tests.pg import postgres_server  # noqa: E402

N_MIN = 60_000


def measure(url: str, a: np.ndarray, n_trials: int) -> tuple[float, float]:
    db = Database(url)
    db.startup()
    with db.session() as s:
        task_id = s.scalar(select(Task.id).limit(1))
    t0 = time.perf_counter()
    ids = []
    for _ in range(n_trials):
        w = TrialWriter.open(url, task_id=task_id, source="virtual")
        for i in range(0, N_MIN, CHUNK_SAMPLES):
            w.write_chunk(a[i : i + CHUNK_SAMPLES])
        w.finish("completed")
        ids.append(w.trial_id)
    rate = n_trials * N_MIN / (time.perf_counter() - t0)
    read_samples(url, ids[0])
    times = []
    for _ in range(15):
        t0 = time.perf_counter()
        out = read_samples(url, ids[-1])
        times.append(time.perf_counter() - t0)
    assert np.array_equal(out, a)
    return rate, 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=4, help="60 s trials written per backend (default 4)")
    args = ap.parse_args()
    a = synthetic_trial(N_MIN, seed=1)
    print(header())
    print(
        f"load before: {os.getloadavg()[0]:.1f} (1 min), {os.cpu_count()} CPUs; {args.trials} trials x 60 s, "
        f"commit per {CHUNK_SAMPLES}-sample chunk"
    )
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        rows.append(
            ("SQLite (WAL, synchronous=NORMAL)", *measure(f"sqlite:///{Path(tmp) / 'bench.db'}", a, args.trials))
        )
    with postgres_server() as pg:
        rows.append(("PostgreSQL 15 (local, fsync off)", *measure(pg.new_database("bench"), a, args.trials)))
    print(f"  {'backend':34s} {'write samples/s':>16s} {'x 1 kHz':>8s} {'read 60 s ms':>13s}")
    for name, rate, ms in rows:
        print(f"  {name:34s} {rate:16,.0f} {rate / 1000:8.0f} {ms:13.1f}")
    print(
        f"PostgreSQL / SQLite: write {rows[1][1] / rows[0][1]:.2f}x, read time {rows[1][2] / rows[0][2]:.2f}x; "
        f"load after: {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    main()
