"""Keep Python's cyclic garbage collector from stalling the server's pointer path during a live trial.

A full (generation-2) collection walks every tracked object with the GIL held; in the server process
(~200 000 objects: SQLAlchemy, viser, pinocchio, numba …) that takes ~100–250 ms.  The servo loop itself
runs in its own process (servo_process.py) and no longer feels it, but the pointer websocket that feeds
the hand and the state stream to the page would stall for that long.  So at the start of a trial we
collect once (before the trial's row is opened) and `gc.freeze()` everything that exists: later
collections only scan objects allocated during the trial.  When no trial is running any more,
`gc.unfreeze()` gives the frozen objects back to the collector.
"""

from __future__ import annotations

import gc
import threading

_lock = threading.Lock()
_running = 0


def trial_starting() -> None:
    global _running
    with _lock:
        if _running == 0:
            gc.collect()
            gc.freeze()
        _running += 1


def trial_ended() -> None:
    global _running
    with _lock:
        _running = max(0, _running - 1)
        if _running == 0:
            gc.unfreeze()
