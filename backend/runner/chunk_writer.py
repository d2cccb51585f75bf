"""A writer thread between the servo loop's Recorder and the store's incremental TrialWriter.

The Recorder calls its sink from the servo thread every `chunk_samples` samples; `ChunkWriter.put` only
enqueues the chunk (never touches SQLite), and a daemon thread hands each chunk to the store in order.
So a kill -9 loses at most the chunk being filled plus any chunk still queued (≤ ~0.5 s at 250-sample
chunks), and the servo thread is never blocked on a database commit.
In the servo process the writer thread is the only other Python thread: `rt_priority` makes it SCHED_FIFO
too (below the servo thread), so it is never descheduled by the machine's ordinary load while it holds the
GIL the servo thread waits for (priority inversion: measured as 100–300 ms servo lags on a loaded machine).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable

import numpy as np

from device.loop_runners import request_fifo

_STOP = object()


class ChunkWriter:
    def __init__(self, write: Callable[[np.ndarray], None], name: str = "aclab-writer", rt_priority: int | None = None):
        self._write = write
        self.rt_priority = rt_priority
        self._q: queue.Queue = queue.Queue()
        self.written = 0  # samples handed to the store
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, chunk: np.ndarray) -> None:
        """Recorder sink: enqueue a copy of the (n, channels) chunk; O(1), no I/O."""
        self._q.put(np.array(chunk, dtype=np.float64, copy=True))

    def _run(self) -> None:
        if self.rt_priority is not None:
            request_fifo(self.rt_priority)
        while True:
            item = self._q.get()
            if item is _STOP:
                return
            if self.error is not None:
                continue
            try:
                self._write(item)
                self.written += len(item)
            except BaseException as exc:  # keep the trial running; the run reports the failure
                self.error = exc

    def close(self, timeout: float = 10.0) -> None:
        """Write everything queued, then stop the thread."""
        self._q.put(_STOP)
        self._thread.join(timeout)

    @property
    def backlog(self) -> int:
        return self._q.qsize()
