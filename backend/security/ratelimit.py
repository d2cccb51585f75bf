"""In-memory limiters (one server process): sign-in back-off per client, and a token bucket per websocket.

LoginThrottle: after `free` wrong passwords from one key (a client address, or a browser's device cookie:
backend/api/auth.py), every further attempt must wait 2^(k) s after the previous failure (k = failures −
free, capped at `max_wait_s`), answered 429 + Retry-After; a right password clears the key's record.
`begin(key)` checks and counts in one step under the lock: an attempt is counted as a failure the moment it
is let through (a right password then clears it), so N concurrent guesses cannot all pass the check before
any of them has failed — exactly `free` are checked, the rest wait.  scrypt makes each attempt cost ~50 ms
of CPU, so the back-off also bounds what a guesser can make the server compute.
TokenBucket: `rate` messages per second with bursts of `burst`; `take()` is False past it.
"""

from __future__ import annotations

import threading
import time


class LoginThrottle:
    def __init__(self, free: int = 5, max_wait_s: float = 300.0, clock=time.monotonic):
        self.free, self.max_wait_s, self.clock = int(free), float(max_wait_s), clock
        self._fail: dict[str, tuple[int, float]] = {}  # key → (failures, time of the last one)
        self._lock = threading.Lock()

    def _wait(self, key: str) -> float:
        n, last = self._fail.get(key, (0, 0.0))
        if n < self.free:
            return 0.0
        return max(0.0, last + min(2.0 ** (n - self.free), self.max_wait_s) - self.clock())

    def wait_s(self, key: str) -> float:
        """Seconds this key must still wait before its next attempt (0: go ahead)."""
        with self._lock:
            return self._wait(key)

    def begin(self, key: str) -> float:
        """Atomic check-and-count: the wait (> 0, the attempt is refused and not counted), or 0 after counting
        the attempt as a failure (`succeeded` clears it, `failed` dates it)."""
        with self._lock:
            wait = self._wait(key)
            if wait == 0.0:
                self._count(key)
            return wait

    def failed(self, key: str) -> None:
        """A wrong password of an attempt `begin` let through: the back-off counts from now."""
        with self._lock:
            n, _ = self._fail.get(key, (1, 0.0))
            self._fail[key] = (n, self.clock())

    def _count(self, key: str) -> None:
        n, _ = self._fail.get(key, (0, 0.0))
        self._fail[key] = (n + 1, self.clock())
        if len(self._fail) > 10_000:  # bounded memory: forget the oldest records
            for k in sorted(self._fail, key=lambda c: self._fail[c][1])[:5_000]:
                del self._fail[k]

    def succeeded(self, key: str) -> None:
        with self._lock:
            self._fail.pop(key, None)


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
