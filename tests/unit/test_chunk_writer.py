"""The live write path on a real SQLite file (backend/runner/chunk_writer.py, spill.py, spill_replay.py):
a store whose write lock another connection holds makes the writer wait, queue, spill beyond its memory
bound and replay in order — every sample lands, bit for bit; a writer that stops while the store still
refuses leaves a spill file that a later replay puts in the store once the trial row is ended (a file its writer
still holds is left alone; twice adds nothing); samples the store
refuses for good are counted with the reason, never dropped silently."""

from __future__ import annotations

import sqlite3
import threading
import time

import numpy as np
from sqlalchemy import create_engine, event, select, text

from backend.db import Database
from backend.db.models import Task, Trial
from backend.db.sample_writer import TrialWriter
from backend.db.samples import CHANNELS, read_trial
from backend.runner.chunk_writer import ChunkWriter
from backend.runner.input_health import flags_of
from backend.runner.spill import SpillFile, read_spill, store_name
from backend.runner.spill_replay import replay_dir
from bench.store_synthetic import synthetic_trial

CHUNK = 250


def _store(tmp_path):
    """A started SQLite store, a running trial in it, and an engine with a 0.2 s busy timeout (the server's
    is 10 s: the same code path, in a test of seconds)."""
    url = f"sqlite:///{tmp_path / 'store.db'}"
    Database(url).startup()
    engine = create_engine(url)

    @event.listens_for(engine, "connect")
    def _pragmas(conn, _rec):
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute("PRAGMA busy_timeout=200")
        conn.execute("PRAGMA foreign_keys=ON")

    with engine.connect() as c:
        task = c.execute(select(Task.id).where(Task.kind == "path").limit(1)).scalar_one()
    w = TrialWriter.open(engine, task_id=task, source="mouse")
    return url, engine, w


def _hold_lock(db_file, seconds: float, until=None) -> threading.Thread:
    """Another connection takes the write lock (BEGIN IMMEDIATE) and keeps it for `seconds`, and further until
    `until()` is true (at most 60 s more: a loaded machine may be slow to get the writer refused)."""
    ready = threading.Event()

    def hold():
        con = sqlite3.connect(db_file, isolation_level=None)
        con.execute("BEGIN IMMEDIATE")
        ready.set()
        time.sleep(seconds)
        deadline = time.monotonic() + 60
        while until is not None and not until() and time.monotonic() < deadline:
            time.sleep(0.05)
        con.execute("ROLLBACK")
        con.close()

    th = threading.Thread(target=hold)
    th.start()
    ready.wait(5)
    return th


def _feed(writer, samples, period_s=0.0) -> float:
    """Put the samples chunk by chunk (as the servo thread does); returns the longest put, s."""
    longest = 0.0
    for i in range(0, len(samples), CHUNK):
        t0 = time.perf_counter()
        writer.put(samples[i : i + CHUNK])
        longest = max(longest, time.perf_counter() - t0)
        if period_s:
            time.sleep(period_s)
    return longest


def _spill(tmp_path, w, url):
    return SpillFile(tmp_path / "spill" / f"trial-{w.trial_id}.spill", w.trial_id, w.encoding, store_name(url))


def test_a_locked_store_queues_spills_beyond_the_memory_bound_and_loses_nothing(tmp_path):
    url, engine, w = _store(tmp_path)
    x = synthetic_trial(40 * CHUNK, seed=4)
    spill = _spill(tmp_path, w, url)
    writer = ChunkWriter(w, spill, memory_bytes=3 * CHUNK * len(CHANNELS) * 8)  # 3 chunks in memory at most
    _feed(writer, x[: 4 * CHUNK])
    time.sleep(0.3)
    fed = threading.Event()
    lock = _hold_lock(tmp_path / "store.db", 2.0, until=lambda: fed.is_set() and spill.pending > 0)
    longest_put = _feed(writer, x[4 * CHUNK :], period_s=0.04)  # 36 chunks while the lock is held
    fed.set()
    # the producer (the servo thread) only enqueues: a put never waits as long as one refused write (0.2 s)
    assert longest_put < 0.1, longest_put
    lock.join()
    writer.close(drain_s=20)
    st = writer.status()
    assert st["spilled_samples"] > 0  # the spill file took the overflow while the store was locked
    assert st["lost_samples"] == 0 and st["pending_samples"] == 0 and st["retries"] > 0
    assert st["longest_wait_s"] > 1.0  # the store kept a write waiting for most of the 2 s
    got, meta = read_trial(url, w.trial_id)
    assert np.array_equal(got.view(np.uint64), x.view(np.uint64))  # every sample, in order, bit for bit
    assert meta["n_samples"] == len(x) == writer.written
    spill.close(keep=True)
    assert not spill.path.exists()  # nothing left to replay: the file is gone


def test_a_writer_stopped_while_the_store_refuses_leaves_a_spill_file_that_replays_once(tmp_path):
    url, engine, w = _store(tmp_path)
    x = synthetic_trial(12 * CHUNK, seed=5)
    spill = _spill(tmp_path, w, url)
    writer = ChunkWriter(w, spill)
    _feed(writer, x[: 2 * CHUNK])
    time.sleep(0.3)
    lock = _hold_lock(tmp_path / "store.db", 3.0)
    _feed(writer, x[2 * CHUNK :])
    writer.close(drain_s=0.5)  # the trial ends while the store still refuses: the rest goes to the file
    assert replay_dir(url, spill.path.parent) == []  # its writer still holds the file: left alone
    spill.close(keep=True)
    header, records = read_spill(spill.path)
    assert header["trial_id"] == w.trial_id and sum(r[2] for r in records) == writer.status()["pending_samples"] > 0
    assert writer.status()["lost_samples"] == 0
    lock.join()
    assert replay_dir(url, spill.path.parent) == [] and spill.path.exists()  # the row is not ended yet: waits
    TrialWriter(engine, w.trial_id).finish("interrupted")  # as its station (or the lease reaper) ends it
    (done,) = replay_dir(url, spill.path.parent)
    assert done["trial_id"] == w.trial_id and done["samples"] == len(x) - writer.written
    got, meta = read_trial(url, w.trial_id)
    assert np.array_equal(got.view(np.uint64), x.view(np.uint64)) and meta["n_samples"] == len(x)
    assert not spill.path.exists() and replay_dir(url, spill.path.parent) == []
    with engine.connect() as c:
        q = c.execute(select(Trial.quality).where(Trial.id == w.trial_id)).scalar_one()
    assert q["store"] == {"pending_samples": 0, "replayed_samples": done["samples"]} and q["flags"] == []


def test_a_torn_spill_record_ends_the_replay_there_and_keeps_what_came_before(tmp_path):
    url, _engine, w = _store(tmp_path)
    x = synthetic_trial(3 * CHUNK, seed=6)
    spill = _spill(tmp_path, w, url)
    from backend.db.sample_codec import encode_chunk

    for i in range(3):
        a = x[i * CHUNK : (i + 1) * CHUNK]
        spill.append(1, float(a[0, 0]), len(a), encode_chunk(a, w.encoding))
    spill.close(keep=True)
    data = spill.path.read_bytes()
    spill.path.write_bytes(data[:-7])  # the process died while appending the third record
    TrialWriter(_engine, w.trial_id).finish("interrupted")
    (done,) = replay_dir(url, spill.path.parent)
    got, _ = read_trial(url, w.trial_id)
    assert done["samples"] == 2 * CHUNK and np.array_equal(got, x[: 2 * CHUNK])


def test_samples_the_store_refuses_for_good_are_counted_with_the_reason_and_flag_the_trial(tmp_path):
    url, engine, w = _store(tmp_path)
    x = synthetic_trial(6 * CHUNK, seed=7)
    writer = ChunkWriter(w, None)
    _feed(writer, x[: 2 * CHUNK])
    time.sleep(0.5)
    with engine.begin() as c:  # the trial row goes away while it records (its chunks' foreign key fails)
        c.execute(text("DELETE FROM samples WHERE trial_id = :t"), {"t": w.trial_id})
        c.execute(text("DELETE FROM trials WHERE id = :t"), {"t": w.trial_id})
    _feed(writer, x[2 * CHUNK :])
    writer.close(drain_s=5)
    st = writer.status()
    assert st["lost_samples"] == 4 * CHUNK and "FOREIGN KEY" in st["lost_reason"], st
    assert writer.written == 2 * CHUNK
    assert "samples_lost" in flags_of({"store": st})
