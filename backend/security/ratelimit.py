"""In-memory limiters (one server process): sign-in back-off per client, and a token bucket per websocket.

LoginThrottle: after `free` wrong passwords from one client address, every further attempt must wait
2^(k) s after the previous failure (k = failures − free, capped at `max_wait_s`), answered 429 +
Retry-After; a right password clears the client's record.  scrypt makes each attempt cost ~50 ms of CPU,
so the back-off also bounds what a guesser can make the server compute.
TokenBucket: `rate` messages per second with bursts of `burst`; `take()` is False past it.
"""

from __future__ import annotations

import threading
import time


class LoginThrottle:
    def __init__(self, free: int = 5, max_wait_s: float = 300.0, clock=time.monotonic):
        self.free, self.max_wait_s, self.clock = int(free), float(max_wait_s), clock
        self._fail: dict[str, tuple[int, float]] = {}  # client → (failures, time of the last one)
        self._lock = threading.Lock()

    def wait_s(self, client: str) -> float:
        """Seconds this client must still wait before its next attempt (0: go ahead)."""
        with self._lock:
            n, last = self._fail.get(client, (0, 0.0))
            if n < self.free:
                return 0.0
            return max(0.0, last + min(2.0 ** (n - self.free), self.max_wait_s) - self.clock())

    def failed(self, client: str) -> None:
        with self._lock:
            n, _ = self._fail.get(client, (0, 0.0))
            self._fail[client] = (n + 1, self.clock())
            if len(self._fail) > 10_000:  # bounded memory: forget the oldest records
                for k in sorted(self._fail, key=lambda c: self._fail[c][1])[:5_000]:
                    del self._fail[k]

    def succeeded(self, client: str) -> None:
        with self._lock:
            self._fail.pop(client, None)


class TokenBucket:
    def __init__(self, rate: float, burst: float, clock=time.monotonic):
        self.rate, self.burst, self.clock = float(rate), float(burst), clock
        self.tokens, self.t = float(burst), clock()

    def take(self) -> bool:
        now = self.clock()
        self.tokens = min(self.burst, self.tokens + (now - self.t) * self.rate)
        self.t = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False
