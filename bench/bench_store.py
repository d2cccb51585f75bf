"""Store benchmark (issue 3 §6): sustained sample write rate with a commit per chunk (goal ≥ 50× one
1 kHz trial), time to read a 60 s trial back (goal ≤ 50 ms), database bytes per trial-minute; and, side
by side in the same run, the chunk encodings the choice was made from.

    .venv/bin/python bench/bench_store.py
"""

from __future__ import annotations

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
from backend.db.sample_codec import DEFAULT_ENCODING, decode_chunk, encode_chunk  # noqa: E402
from backend.db.sample_writer import TrialWriter, write_trials  # noqa: E402
from backend.db.samples import CHUNK_SAMPLES, read_samples  # noqa: E402
from bench.header import header  # noqa: E402
from bench.store_synthetic import synthetic_trial  # noqa: E402

RATE = 1000.0  # samples/s of one trial
N_MIN = 60_000  # one trial-minute
ENCODINGS = ["f64", "f64-zlib1", "f64-shuffle-zlib1", "f64-shuffle-zstd1", "f64-shuffle-zstd3", "f32-shuffle-zstd3"]


def _median_ms(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def _db_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.glob("bench.db*"))


def encodings_table(a: np.ndarray, title: str) -> None:
    print(f"chunk encodings, {title} ({CHUNK_SAMPLES}-sample chunks, {a.shape[1]} channels; * = chosen)")
    print(f"  {'encoding':20s} {'MB/trial-min':>12s} {'encode ms':>10s} {'decode ms':>10s}  exact")
    chunks = [a[i : i + CHUNK_SAMPLES] for i in range(0, len(a), CHUNK_SAMPLES)]
    for enc in ENCODINGS:
        blobs = [encode_chunk(c, enc) for c in chunks]
        enc_ms = _median_ms(lambda: [encode_chunk(c, enc) for c in chunks], 3)
        dec_ms = _median_ms(lambda: [decode_chunk(b, len(c), a.shape[1], enc) for b, c in zip(blobs, chunks)], 3)
        back = np.concatenate([decode_chunk(b, len(c), a.shape[1], enc) for b, c in zip(blobs, chunks)])
        mark = (
            "bitwise"
            if np.array_equal(back, a)
            else f"max rel {np.max(np.abs(back - a) / np.maximum(np.abs(a), 1e-300)):.1e}"
        )
        star = " *" if enc == DEFAULT_ENCODING else ""
        print(f"  {enc + star:20s} {sum(map(len, blobs)) / 1e6:12.2f} {enc_ms:10.1f} {dec_ms:10.1f}  {mark}")


def simulated_trial() -> np.ndarray | None:
    """One virtual-subject trial through the real servo loop (device/virtual/cohort.py), if available."""
    try:
        from device.default_protocol import DEFAULT_PROTOCOL
        from device.virtual.cohort import simulate_trial
        from device.virtual.params import draw_subjects
    except ImportError as exc:
        print(f"(no simulated trial: {exc})")
        return None
    samples, _ = simulate_trial(draw_subjects(1, 7)[0], DEFAULT_PROTOCOL[0], 7, 0)
    return samples


def main() -> None:
    print(header())
    a = synthetic_trial(N_MIN, seed=1)
    encodings_table(a, "one synthetic 60 s trial (bench/store_synthetic.py)")
    sim = simulated_trial()
    if sim is not None:
        n = len(sim)
        reps = -(-N_MIN // n)
        encodings_table(
            np.concatenate([sim] * reps)[:N_MIN] if n < N_MIN else sim[:N_MIN],
            f"a virtual subject's path trial through the simulated Omni ({n / 1e3:.1f} s, repeated to one minute)",
        )
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        db = Database(f"sqlite:///{folder / 'bench.db'}")
        db.startup()
        with db.session() as s:
            task_id = s.scalar(select(Task.id).limit(1))
        base = _db_bytes(folder)

        # sustained incremental writes: a commit per 250-sample chunk, several trials back to back
        n_trials = 8
        t0 = time.perf_counter()
        ids = []
        for _ in range(n_trials):
            w = TrialWriter.open(db.url, task_id=task_id, source="virtual")
            for i in range(0, N_MIN, CHUNK_SAMPLES):
                w.write_chunk(a[i : i + CHUNK_SAMPLES])
            w.finish("completed", m=1.0, q=0.0, dt_real=1e-3)
            ids.append(w.trial_id)
        dt = time.perf_counter() - t0
        rate = n_trials * N_MIN / dt
        commits = n_trials * N_MIN / CHUNK_SAMPLES
        print(f"\nincremental write ({DEFAULT_ENCODING}, WAL, synchronous=NORMAL, one commit per chunk):")
        print(
            f"  {rate:,.0f} samples/s = {rate / RATE:.0f}x one 1 kHz trial (goal >= 50x); "
            f"{commits / dt:,.0f} commits/s; {1e3 * dt / commits:.2f} ms per chunk"
        )
        with db.engine.connect() as conn:  # checkpoint so the main file holds everything
            conn.exec_driver_sql("PRAGMA wal_checkpoint(TRUNCATE)")
        per_min = (_db_bytes(folder) - base) / n_trials
        print(
            f"  database bytes per trial-minute: {per_min / 1e6:.2f} MB "
            f"(raw float64 would be {N_MIN * a.shape[1] * 8 / 1e6:.2f} MB)"
        )

        # bulk write (virtual cohorts): whole trials in one transaction
        t0 = time.perf_counter()
        write_trials(db, [dict(samples=a, task_id=task_id, source="virtual") for _ in range(4)])
        dt = time.perf_counter() - t0
        print(
            f"bulk write (4 trials, one transaction): {4 * N_MIN / dt:,.0f} samples/s = "
            f"{4 * N_MIN / dt / RATE:.0f}x real time"
        )

        # read back a 60 s trial
        read_samples(db.url, ids[0])  # warm the engine
        ms = _median_ms(lambda: read_samples(db.url, ids[-1]), 15)
        assert np.array_equal(read_samples(db.url, ids[-1]), a)
        print(f"read one 60 s trial back ((60000, 33) float64): median {ms:.1f} ms (goal <= 50 ms)")


if __name__ == "__main__":
    main()
