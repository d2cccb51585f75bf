"""A writer thread between the servo loop's Recorder and the store's incremental TrialWriter.

The Recorder calls its sink from the servo thread every `chunk_samples` samples; `ChunkWriter.put` only
enqueues the chunk (never touches the store), and a daemon thread hands the chunks to the store in order.
So a kill -9 loses at most the chunk being filled plus any chunk still queued (≤ ~0.5 s at 250-sample
chunks), and the servo thread is never blocked on a database commit.
In the servo process the writer thread is the only other Python thread: `rt_priority` makes it SCHED_FIFO
too (below the servo thread), so it is never descheduled by the machine's ordinary load while it holds the
GIL the servo thread waits for (priority inversion: measured as 100–300 ms servo lags on a loaded machine).

Nothing is dropped while the store is slow (docs/recording.md "Write path"): a write the store refuses for a
reason worth waiting on (backend/db/store_errors.py: busy, gone, disk full) is retried, with a back-off of
at most RETRY_MAX_S, until it lands; meanwhile chunks queue in memory up to `memory_bytes`, beyond that the
oldest go to the trial's spill file (backend/runner/spill.py) and are replayed from it first once the store
answers; a backlog is committed in batches of up to BATCH chunks per transaction.  Samples are lost only
when neither the store nor the spill file takes them (the disk is full, or an error retrying cannot fix):
they are counted with the reason (`status()`, the trial's quality record "store").
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections import deque

import numpy as np

from backend.db.sample_codec import encode_chunk
from backend.db.store_errors import kind_of
from backend.runner.spill import CHUNK, SpillFile
from device.loop_runners import request_fifo

log = logging.getLogger("aclab.servo")
_STOP = object()
MEMORY_BYTES = 64 * 2**20  # ≈ 4 min of 1 kHz samples held in memory while the store is slow
BATCH = 64  # chunks per transaction when catching up
RETRY_MIN_S, RETRY_MAX_S = 0.05, 1.0


class ChunkWriter:
    def __init__(
        self,
        store,
        spill: SpillFile | None = None,
        memory_bytes: int = MEMORY_BYTES,
        name: str = "aclab-writer",
        rt_priority: int | None = None,
    ):
        """`store`: a TrialWriter (write_encoded, resync, encoding); `spill`: where an overflowing backlog goes."""
        self.store, self.spill, self.memory_bytes = store, spill, int(memory_bytes)
        self.rt_priority = rt_priority
        self._q: queue.Queue = queue.Queue()
        self._mem: deque[np.ndarray] = deque()
        self._mem_bytes = 0
        self.written = 0  # samples in the store
        self.lost = 0  # samples neither the store nor the spill file took
        self.lost_reason: str | None = None
        self.spilled = 0  # samples that went through the spill file
        self.retries = 0
        self.wait_max = 0.0  # longest time the store kept a write waiting, s
        self._wait_since: float | None = None
        self.full = False  # the last refusal was a full disk
        self.last_error: str | None = None
        self._closing = False
        self._deadline = float("inf")
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    # ---------------------------------------------------------------- servo thread
    def put(self, chunk: np.ndarray) -> None:
        """Recorder sink: enqueue a copy of the (n, channels) chunk; O(1), no I/O."""
        self._q.put(np.array(chunk, dtype=np.float64, copy=True))

    # ---------------------------------------------------------------- writer thread
    def _accept(self, item) -> None:
        if item is _STOP:
            self._closing = True
        elif len(item):
            self._mem.append(item)
            self._mem_bytes += item.nbytes

    def _take_queued(self) -> None:
        while True:
            try:
                self._accept(self._q.get_nowait())
            except queue.Empty:
                return

    def _next_batch(self) -> tuple[str, list]:
        """The oldest pending chunks: from the spill file first (they are older), else from memory."""
        if self.spill is not None and self.spill.pending:
            recs = self.spill.take(BATCH)
            if recs:
                return "spill", recs
        return "mem", list(self._mem)[:BATCH]

    def _spilled_file(self) -> SpillFile:
        """The spill file a "spill" batch was read from (`_oldest` reads one only when there is a file)."""
        if self.spill is None:
            raise RuntimeError("a spill batch without a spill file")
        return self.spill

    def _write(self, source: str, batch: list) -> None:
        if source == "spill":
            self.store.write_encoded([(n, t, blob) for kind, t, n, blob in batch if kind == CHUNK])
            self._spilled_file().consumed(batch)
            self.written += sum(n for kind, _t, n, _b in batch if kind == CHUNK)
            return
        enc = self.store.encoding
        self.store.write_encoded([(len(a), float(a[0, 0]), encode_chunk(a, enc)) for a in batch])
        for a in batch:
            self._pop_mem()
            self.written += len(a)

    def _pop_mem(self) -> np.ndarray:
        a = self._mem.popleft()
        self._mem_bytes -= a.nbytes
        return a

    def _refused(self, exc: BaseException, source: str, batch: list) -> None:
        kind = kind_of(exc)
        self.last_error = f"{type(exc).__name__}: {str(exc)[:300]}"
        if kind is None and _is_duplicate(exc) and self._skip_stored(source, batch, self.store.resync()):
            return  # an earlier commit had landed after all: read back, skipped
        if kind is None:  # retrying cannot fix it: these samples are lost, and counted
            n = self._drop(source, batch)
            self._lose(n, f"the store refused the samples ({self.last_error})")
            log.error("trial %s: %d samples not stored: %s", self.store.trial_id, n, self.last_error)
            return
        self.full = kind == "full"
        self.retries += 1
        self.wait_max = max(self.wait_max, self.waiting_s())
        self._overflow()

    def _skip_stored(self, source: str, batch: list, newest: float | None) -> bool:
        """Skip the batch's chunks the store already holds (t_first ≤ `newest`); False if there were none."""
        if newest is None:
            return False
        if source == "spill":
            done = [r for r in batch if r[1] <= newest]
            self._spilled_file().consumed(done)
            self.written += sum(r[2] for r in done if r[0] == CHUNK)
            return bool(done)
        n0 = len(self._mem)
        while self._mem and float(self._mem[0][0, 0]) <= newest:
            self.written += len(self._pop_mem())
        return len(self._mem) < n0

    def _drop(self, source: str, batch: list) -> int:
        if source == "spill":
            self._spilled_file().consumed(batch)
            return sum(r[2] for r in batch if r[0] == CHUNK)
        return sum(len(self._pop_mem()) for _ in batch)

    def _lose(self, n: int, reason: str) -> None:
        self.lost += n
        self.lost_reason = self.lost_reason or reason

    def _overflow(self, everything: bool = False) -> None:
        """Move the oldest chunks in memory beyond `memory_bytes` (all of them: `everything`) to the spill
        file; a chunk the spill file cannot take either (no spill, disk full) is lost and counted."""
        while self._mem and (everything or self._mem_bytes > self.memory_bytes):
            a = self._mem[0]
            if self.spill is not None:
                try:
                    self.spill.append(CHUNK, float(a[0, 0]), len(a), encode_chunk(a, self.store.encoding))
                    self.spilled += len(self._pop_mem())
                    continue
                except OSError as exc:
                    why = f"neither the store nor the spill file took them ({exc.strerror or exc})"
            else:
                why = "the store did not take them and there is no spill file"
            self._lose(len(self._pop_mem()), why)

    def _pending(self) -> bool:
        return bool(self._mem) or bool(self.spill is not None and self.spill.pending)

    def _run(self) -> None:
        if self.rt_priority is not None:
            request_fifo(self.rt_priority)
        backoff = RETRY_MIN_S
        while True:
            self._take_queued()
            if not self._pending():
                if self._closing:
                    return
                self._accept(self._q.get())  # block until the next chunk (or the stop)
                continue
            if self._closing and time.monotonic() > self._deadline:
                self._overflow(everything=True)  # the rest waits in the spill file for a replay
                return
            source, batch = self._next_batch()
            self._wait_since = self._wait_since or time.monotonic()
            try:
                self._write(source, batch)
                self.wait_max = max(self.wait_max, time.monotonic() - self._wait_since)
                self._wait_since, self.full, backoff = None, False, RETRY_MIN_S
            except Exception as exc:  # sorted by _refused: retried, skipped (already stored) or counted
                self._refused(exc, source, batch)
                if self._pending():
                    time.sleep(backoff)
                    backoff = min(RETRY_MAX_S, 2 * backoff)

    def close(self, drain_s: float = 8.0) -> None:
        """Stop after writing everything queued; what the store has not taken within `drain_s` goes to the
        spill file (or, without one, is counted lost)."""
        self._deadline = time.monotonic() + drain_s
        self._q.put(_STOP)
        self._thread.join(drain_s + 30.0)  # a write in flight may still take its busy timeout

    # ---------------------------------------------------------------- status
    @property
    def backlog(self) -> int:
        """Samples recorded and not yet in the store (memory and spill file)."""
        spilled = self.spill.pending_samples if self.spill is not None else 0
        return sum(len(a) for a in list(self._mem)) + spilled

    @property
    def error(self) -> str | None:
        """Why samples were lost (None: none were)."""
        return self.lost_reason

    def waiting_s(self) -> float:
        """How long the store has kept the oldest pending write waiting now (0: it is answering)."""
        since = self._wait_since
        return 0.0 if since is None else time.monotonic() - since

    def status(self) -> dict:
        """The trial's quality record "store" section (docs/contracts.md)."""
        return {
            "lost_samples": int(self.lost),
            "lost_reason": self.lost_reason,
            "pending_samples": int(self.spill.pending_samples) if self.spill is not None else 0,
            "spilled_samples": int(self.spilled),
            "longest_wait_s": round(max(self.wait_max, self.waiting_s()), 3),
            "retries": int(self.retries),
            "disk_full": bool(self.full),
        }


def _is_duplicate(exc: BaseException) -> bool:
    from sqlalchemy.exc import IntegrityError

    return isinstance(exc, IntegrityError)
