"""Mouse-driven hand input: pointer samples from the subject's page feed the servo loop (a `HandInput`).

The page batches coalesced pointer moves (already mapped to task-plane metres, see projection.py) and sends
them over the pointer websocket; `PointerHand.push` stores them from the web thread and hands the latest one
to `mirror` (during a trial: the servo process's shared memory, servo_process.ServoProcess.set_hand, read
there by SharedHand); `hand()` (an in-process HandInput) returns the latest sample (zero-order hold: the lowest-latency choice; between two
mouse samples ~4–16 ms apart the hand–stylus spring-damper already smooths the motion).  Samples are
clamped to the workspace; non-finite or malformed samples are dropped.  Everything on the servo side is
plain Python floats under one lock (no numpy on the 1 kHz path).

Epochs: every (re)connection of the subject's page starts a new epoch (`new_epoch`, called by the pointer
websocket); the page numbers its samples from 0 again, so the hand accepts, per epoch, only sequence numbers
newer than the last one it took; samples of any older epoch are dropped.  What the servo loop acknowledges
is `epoch * EPOCH_SPAN + seq` (one float64, exact), split again by `split_ack`.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque

from device.workspace import Workspace

EPOCH_SPAN = 2**32  # sequence numbers per epoch; the combined ack stays exact in a float64


def split_ack(ack: float) -> tuple[int, int]:
    """(epoch, seq) of a combined acknowledgement (-1, -1 before any sample)."""
    if not math.isfinite(ack) or ack < 0:
        return -1, -1
    a = int(ack)
    return a // EPOCH_SPAN, a % EPOCH_SPAN


class PointerHand:
    """Thread-safe latest-sample hand; `intent` is always 0 (a mouse subject's intent is unknown)."""

    def __init__(self, workspace: Workspace, start: tuple[float, float] | None = None):
        self.ws = workspace
        x0, y0 = (
            start
            if start is not None
            else (0.5 * (workspace.x_min + workspace.x_max), 0.5 * (workspace.y_min + workspace.y_max))
        )
        self._lock = threading.Lock()
        self._x, self._y = float(x0), float(y0)
        self.epoch = 0  # the current connection's epoch (0: none yet)
        self.reconnects = 0  # epochs started after the first one
        self.frames: dict[str, int] = {}  # pointer frames by outcome over all connections (ws_guard.FrameGuard)
        self._seq = -1  # client sequence number of the latest sample (in this epoch)
        self._client_t = 0.0  # client timestamp (ms, performance.now) of the latest sample
        self.applied_seq = -1  # sequence number the servo loop last used
        self.applied_client_t = 0.0
        self.received = 0
        self.dropped = 0
        self._arrivals: deque[float] = deque(maxlen=4096)  # server monotonic time of each sample
        self.mirror = None  # (x, y, seq, client_t) -> None: where the latest sample also goes

    def place(self, x: float, y: float) -> None:
        """Put the hand at (x, y) (e.g. the chosen start point) regardless of the pointer."""
        with self._lock:
            self._x, self._y = self._clamp(x, y)
            self._mirror()

    def new_epoch(self) -> int:
        """A new connection: its samples start a new sequence; older epochs' samples are dropped from now on."""
        with self._lock:
            if self.epoch > 0:
                self.reconnects += 1
            self.epoch += 1
            self._seq = -1
            return self.epoch

    def push(self, samples: list, epoch: int | None = None) -> int:
        """Store a batch of [seq, t_client_ms, x, y] samples (oldest first) of connection `epoch` (None: the
        current one); returns how many were kept."""
        now = time.monotonic()
        kept = 0
        with self._lock:
            if epoch is not None and epoch != self.epoch:
                self.dropped += len(samples)
                return 0
            for s in samples:
                try:
                    seq, tc, x, y = int(s[0]), float(s[1]), float(s[2]), float(s[3])
                except (TypeError, ValueError, IndexError):
                    self.dropped += 1
                    continue
                if (
                    not (math.isfinite(x) and math.isfinite(y) and math.isfinite(tc))
                    or not self._seq < seq < EPOCH_SPAN
                ):
                    self.dropped += 1
                    continue
                self._x, self._y = self._clamp(x, y)
                self._seq, self._client_t = seq, tc
                self._arrivals.append(now)
                kept += 1
            self.received += kept
            if kept:
                self._mirror()
        return kept

    def attach(self, mirror) -> None:
        """Forward every new sample to `mirror` (None: stop), starting with the current one."""
        with self._lock:
            self.mirror = mirror
            self._mirror()

    def _mirror(self) -> None:
        """Forward the latest sample (called with the lock held, so samples arrive in order)."""
        mirror = self.mirror
        if mirror is not None:
            ack = self.epoch * EPOCH_SPAN + self._seq if self._seq >= 0 else -1
            mirror(self._x, self._y, ack, self._client_t)

    def hand(self, t: float, state=None) -> tuple[float, float, int]:
        with self._lock:
            self.applied_seq, self.applied_client_t = self._seq, self._client_t
            return self._x, self._y, 0

    def position(self) -> tuple[float, float]:
        with self._lock:
            return self._x, self._y

    def latest_since(self, t0: float) -> tuple[float, float] | None:
        """The latest pointer position if it arrived after monotonic time `t0`, else None."""
        with self._lock:
            return (self._x, self._y) if self._arrivals and self._arrivals[-1] > t0 else None

    def last_gap(self) -> float:
        """Seconds since the latest sample arrived (inf before any)."""
        with self._lock:
            return time.monotonic() - self._arrivals[-1] if self._arrivals else math.inf

    def rate_hz(self, window_s: float = 1.0) -> float:
        """Pointer samples per second that reached the server over the last `window_s`."""
        now = time.monotonic()
        with self._lock:
            n = sum(1 for a in self._arrivals if now - a <= window_s)
        return n / window_s

    def _clamp(self, x: float, y: float) -> tuple[float, float]:
        ws = self.ws
        return min(max(x, ws.x_min), ws.x_max), min(max(y, ws.y_min), ws.y_max)
