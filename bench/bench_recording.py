"""Recording under store faults, and backups of a live store (issue 24 §1 and §4; docs/recording.md).

1. The write path with SQLite's write lock held by another process for LOCK_S: the real ChunkWriter and
   TrialWriter (the servo child's pair, backend/runner/chunk_writer.py) fed 250-sample chunks at the 1 kHz
   cadence for RECORD_S; printed: samples recorded, stored, lost, the longest store wait.
2. Backups of a ≥ 300 MB store (bench/store_synthetic.py fill_store) while another process records a trial
   (a TrialWriter committing a 250-sample chunk every 250 ms, as a live trial does), side by side:
   the stepwise online backup the project used before (pages=1024, sleep 5 ms; given up to OLD_CAP_S while
   the trial records, then the trial stops), the online backup in one step, and `aclab backup` (VACUUM INTO
   + integrity check, backend/cli/backup.py); printed: seconds, restarts, chunks the trial committed meanwhile.

    .venv/bin/python bench/bench_recording.py > bench/results/recording.txt
"""

from __future__ import annotations

import argparse
import os
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sqlalchemy import select  # noqa: E402

from backend.cli.backup import backup, integrity  # noqa: E402
from backend.db import Database  # noqa: E402
from backend.db.models import Task  # noqa: E402
from backend.db.sample_writer import TrialWriter  # noqa: E402
from backend.runner.chunk_writer import ChunkWriter  # noqa: E402
from backend.runner.spill import SpillFile, spill_dir, store_name  # noqa: E402
from bench.header import header  # noqa: E402
from bench.store_synthetic import fill_store, synthetic_trial  # noqa: E402

CHUNK = 250
LOCK_S, RECORD_S = 15.0, 20.0
STORE_MB = 320.0
OLD_CAP_S = 90.0

WRITER = """
import signal, sys, time
from backend.db.engine import get_engine
from backend.db.sample_writer import TrialWriter
from bench.store_synthetic import synthetic_trial
stop = []
signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
w = TrialWriter.open(get_engine(sys.argv[1]), task_id=int(sys.argv[2]), source="mouse")
x = synthetic_trial(250 * 4, seed=3)
print("started", flush=True)
k = 0
while not stop:
    t0 = time.monotonic()
    w.write_chunk(x[(k % 4) * 250 : (k % 4 + 1) * 250])
    k += 1
    time.sleep(max(0.0, 0.25 - (time.monotonic() - t0)))
print(k, flush=True)
"""


def _task(url: str) -> int:
    with Database(url).session() as s:
        return s.scalar(select(Task.id).where(Task.kind == "path").order_by(Task.id))


def lock_section(folder: Path) -> list[str]:
    url = f"sqlite:///{folder / 'lock.db'}"
    Database(url).startup()
    store = TrialWriter.open(url, task_id=_task(url), source="mouse")
    spill = SpillFile(
        spill_dir(url, folder) / f"trial-{store.trial_id}.spill", store.trial_id, store.encoding, store_name(url)
    )
    writer = ChunkWriter(store, spill)
    x = synthetic_trial(int(RECORD_S * 1000), seed=1)
    code = f"import sqlite3,time\nc=sqlite3.connect({str(folder / 'lock.db')!r},isolation_level=None)\nc.execute('BEGIN IMMEDIATE');print('held',flush=True);time.sleep({LOCK_S});c.execute('ROLLBACK')"
    holder = None
    t0 = time.monotonic()
    for k in range(0, len(x), CHUNK):  # the 1 kHz cadence: a chunk every 250 ms
        if holder is None and time.monotonic() - t0 > 2.0:
            holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
            holder.stdout.readline()
        writer.put(x[k : k + CHUNK])
        time.sleep(max(0.0, t0 + (k + CHUNK) / 1000 - time.monotonic()))
    holder.wait()
    writer.close(drain_s=30)
    spill.close(keep=True)
    st = writer.status()
    return [
        f"write path, SQLite write lock held {LOCK_S:.0f} s by another process during {RECORD_S:.0f} s of 1 kHz recording:",
        f"  recorded {len(x):,} samples, stored {store.n_samples:,}, lost {st['lost_samples']}, "
        f"longest store wait {st['longest_wait_s']:.1f} s, retries {st['retries']}, spilled {st['spilled_samples']}",
    ]


def _writer(url: str, task: int) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", WRITER, url, str(task)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "started"
    return p


def _stop(p: subprocess.Popen) -> int:
    p.terminate()
    return int(p.stdout.readline().strip() or 0)


def _old_stepwise(src: Path, dest: Path, writer: subprocess.Popen) -> tuple[float, int, bool]:
    """The former `aclab backup`: (seconds, restarts, finished while the trial recorded)."""
    restarts, last = [0], [None]

    def progress(status, remaining, total):
        if last[0] is not None and remaining > last[0]:
            restarts[0] += 1
        last[0] = remaining

    done = threading.Event()
    t0 = time.monotonic()

    def run():
        s, t = sqlite3.connect(src, timeout=30), sqlite3.connect(dest)
        s.backup(t, pages=1024, sleep=0.005, progress=progress)
        t.close()
        s.close()
        done.set()

    th = threading.Thread(target=run)
    th.start()
    finished_live = done.wait(OLD_CAP_S)
    if not finished_live:
        _stop(writer)
    th.join()
    return time.monotonic() - t0, restarts[0], finished_live


def backup_section(folder: Path) -> list[str]:
    url = f"sqlite:///{folder / 'big.db'}"
    Database(url).startup()
    t0 = time.monotonic()
    n = fill_store(url, STORE_MB)
    build = time.monotonic() - t0
    src = folder / "big.db"
    mb = src.stat().st_size / 1e6
    task = _task(url)
    out = [
        f"backups of a {mb:.0f} MB store ({n} synthetic 60 s trials, built in {build:.1f} s) while another process "
        "records a trial (a chunk every 250 ms):",
        "  method                          seconds  restarts  trial chunks meanwhile  done while recording",
    ]
    w = _writer(url, task)
    secs, restarts, live = _old_stepwise(src, folder / "old.db", w)
    chunks = "(stopped)" if not live else "-"
    if live:
        chunks = str(_stop(w))
    out.append(
        f"  stepwise online backup (before)  {secs:7.1f}  {restarts:8d}  {chunks:>22}  {'yes' if live else 'no'}"
    )
    (folder / "old.db").unlink(missing_ok=True)
    w = _writer(url, task)
    t0 = time.monotonic()
    s, t = sqlite3.connect(src, timeout=30), sqlite3.connect(folder / "one.db")
    s.backup(t, pages=-1)
    t.close()
    s.close()
    secs = time.monotonic() - t0
    out.append(f"  online backup, one step          {secs:7.1f}  {0:8d}  {_stop(w):>22}  yes")
    (folder / "one.db").unlink(missing_ok=True)
    w = _writer(url, task)
    t0 = time.monotonic()
    backup(src, folder / "copy.db")
    secs = time.monotonic() - t0
    k = _stop(w)
    t1 = time.monotonic()
    ok = integrity(folder / "copy.db")
    check = time.monotonic() - t1
    out.append(f"  aclab backup (VACUUM INTO)       {secs:7.1f}  {0:8d}  {k:>22}  yes")
    out.append(
        f"  (aclab backup's time includes its integrity check of the copy: {check:.1f} s when run again; "
        f"integrity {ok}; copy {(folder / 'copy.db').stat().st_size / 1e6:.0f} MB)"
    )
    return out


def main(argv=None) -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    print(header())
    with tempfile.TemporaryDirectory(prefix="aclab-bench-rec-") as d:
        for line in lock_section(Path(d)) + [""] + backup_section(Path(d)):
            print(line, flush=True)
    print(f"load average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
