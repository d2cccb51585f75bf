"""A trial's downloads (issue 31: "trial CSV within 3x of NPZ"): one 14 s trial (the issue's example) in a
real SQLite store, the whole CSV text (`iter_csv`: metadata lines, header, rows by `csv_rows`) against the
NPZ (`trial_npz`), both read from the store each time; and, side by side in the same run, the CSV the way it
was made before (numpy.savetxt "%.17g" per chunk).  Median of --reps runs each.

    .venv/bin/python bench/bench_download.py [--seconds 14] [--reps 9]
"""

from __future__ import annotations

import argparse
import io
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
from backend.db.sample_writer import write_trial  # noqa: E402
from backend.db.samples import download_metadata, iter_csv, iter_sample_chunks, trial_npz  # noqa: E402
from bench.header import header  # noqa: E402
from bench.store_synthetic import synthetic_trial  # noqa: E402
from tests.support import live_server, operator_client  # noqa: E402

GOAL_RATIO = 3.0


def _median_s(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def csv_before(db: Database, trial_id: int) -> str:
    """The CSV as iter_csv made it before csv_rows: numpy.savetxt "%.17g" per chunk."""
    parts = [f"# {k}: {v}\n" for k, v in download_metadata(db, trial_id).items()]
    for chunk in iter_sample_chunks(db, trial_id):
        buf = io.StringIO()
        np.savetxt(buf, chunk, fmt="%.17g", delimiter=",")
        parts.append(buf.getvalue())
    return "".join(parts)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=14.0, help="trial length (s, at 1 kHz)")
    ap.add_argument("--reps", type=int, default=9)
    args = ap.parse_args()
    print(header(), flush=True)
    n = int(round(1000 * args.seconds))
    a = synthetic_trial(n, seed=1)
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp), wait_servo=False) as server:
        db = Database(f"sqlite:///{Path(tmp) / 'aclab.db'}")  # the server's own store
        with db.session() as s:
            task_id = s.scalars(select(Task.id)).first()
        trial = write_trial(db, a, task_id=task_id, source="mouse")
        text = b"".join(iter_csv(db, trial)).decode("utf-8")
        body = text.split("\n", sum(1 for ln in text.splitlines() if ln.startswith("# ")) + 1)[-1]  # past the header
        exact = np.array_equal(np.loadtxt(io.StringIO(body), delimiter=","), a)
        npz_s = _median_s(lambda: trial_npz(db, trial), args.reps)
        csv_s = _median_s(lambda: b"".join(iter_csv(db, trial)), args.reps)
        old_s = _median_s(lambda: csv_before(db, trial), args.reps)
        npz_mb = len(trial_npz(db, trial)) / 1e6
        with operator_client(server.base_url) as op:
            got = op.get(f"/api/trials/{trial}/samples.csv")
            assert got.status_code == 200 and got.text == text, got.status_code
            http_npz = _median_s(lambda: op.get(f"/api/trials/{trial}/samples.npz").raise_for_status(), args.reps)
            http_csv = _median_s(lambda: op.get(f"/api/trials/{trial}/samples.csv").raise_for_status(), args.reps)
    load = os.getloadavg()[0]
    print(
        f"trial: {n:,} samples x {a.shape[1]} channels ({args.seconds:g} s at 1 kHz, synthetic, seed 1); "
        f"median of {args.reps} runs, each read from the store"
    )
    print(f"  NPZ:             {1e3 * npz_s:8.1f} ms ({npz_mb:.1f} MB)")
    print(f"  CSV (csv_rows):  {1e3 * csv_s:8.1f} ms ({len(text) / 1e6:.1f} MB); read back bit for bit: {exact}")
    print(f"  CSV (savetxt):   {1e3 * old_s:8.1f} ms (before)")
    print(f"  in the store's functions: CSV / NPZ {csv_s / npz_s:.2f}x now, {old_s / npz_s:.2f}x before")
    print(
        f"  over HTTP (a real aclab serve, one signed-in client): NPZ {1e3 * http_npz:.1f} ms, CSV {1e3 * http_csv:.1f} ms"
    )
    print(f"CSV / NPZ over HTTP: {http_csv / http_npz:.2f}x (goal <= {GOAL_RATIO:g}x); load {load:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
