"""Servo-process side of the LSL outlet (docs/interchange.md "Live to LSL"): the trial's chunks, off the
servo's critical path, to the server process that owns the outlet (backend/runner/lsl_outlet.py).

The servo thread's only work is the Recorder sink it already calls once per 250-sample chunk: `put` puts
the chunk (a fresh array the Recorder never touches again) on a queue — O(1), no copy, no I/O; an adaptive
trial's recogniser channels come the same way (`put_assist`, AdaptiveAssist's sink).  A thread of its own
(SCHED_FIFO below the chunk writer where allowed) sends each item over the servo process's one-way stream
pipe as raw bytes (`frame`: no pickling, the GIL released while the pipe is written) with the loop's clock
origin t0_cpu (perf_counter at the first step), so the server can stamp every sample at the instant the servo
computed it.  A reader that stops reading never blocks the trial: past
MAX_BACKLOG queued chunks the forwarder drops them and says how many in its last message.
"""

from __future__ import annotations

import json
import queue
import struct
import threading

import numpy as np

from device.loop_runners import request_fifo

LSL_RT_PRIORITY = 4  # below the chunk writer's 5 and the servo thread's 10
MAX_BACKLOG = 40  # chunks (10 s at 250 samples)
ASSIST_ORDER = ("score", "decision", "scale", "p")  # the recogniser's channels, in the frames' column order


def frame(kind: bytes, t0: float, rows: np.ndarray) -> bytes:
    """One message on the stream pipe: kind (1 byte), t0_cpu (float64), the rows' float64 values (C order)."""
    return kind + struct.pack("<d", t0) + np.ascontiguousarray(rows, dtype="<f8").tobytes()


def unframe(data: bytes, width: int) -> tuple[bytes, float, np.ndarray | dict]:
    """(kind, t0, rows (n, width)) of a chunk frame, or (b"e", 0, {status, dropped}) of the last one."""
    kind = data[:1]
    if kind == b"e":
        return kind, 0.0, json.loads(data[1:])
    t0 = struct.unpack("<d", data[1:9])[0]
    return kind, t0, np.frombuffer(data, dtype="<f8", offset=9).reshape(-1, width)


class Forwarder:
    def __init__(self, conn, loop):
        self.conn, self.loop = conn, loop
        self._q: queue.Queue = queue.Queue()
        self.dropped = 0
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="aclab-lsl", daemon=True)
        self._thread.start()

    def _offer(self, item) -> None:
        if self._q.qsize() >= MAX_BACKLOG:
            self.dropped += 1
            return
        self._q.put(item)

    def put(self, chunk) -> None:
        """Recorder sink of the samples (servo thread)."""
        self._offer(("s", chunk))

    def put_assist(self, channels: dict) -> None:
        """AdaptiveAssist sink of the recogniser's channels (servo thread)."""
        self._offer(("a", channels))

    def close(self, status: str, timeout: float = 5.0) -> None:
        self._q.put(("end", status))
        self._thread.join(timeout)

    def _run(self) -> None:
        request_fifo(LSL_RT_PRIORITY)
        while True:
            kind, item = self._q.get()
            try:
                if kind == "end":
                    self.conn.send_bytes(b"e" + json.dumps({"status": item, "dropped": self.dropped}).encode())
                    return
                if kind == "a":
                    item = np.column_stack([np.asarray(item[c], dtype=float) for c in ASSIST_ORDER])
                self.conn.send_bytes(frame(kind.encode(), self.loop.t0_cpu, item))
            except (OSError, ValueError) as exc:  # the server stopped reading: the trial goes on
                self.error = exc
                if kind == "end":
                    return
