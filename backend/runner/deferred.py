"""Store writes a live session must make but the store refused for now (backend/db/store_errors.py: busy,
gone, disk full): kept in order and retried by the session manager's housekeeping until they land, so a
trial row never stays "running", an operator's abort is never lost, and the request that asked for them
answers 503/507 with a message instead of a 500 (docs/recording.md "Write path")."""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable

from backend.db.store_errors import StoreRefused, kind_of

log = logging.getLogger("aclab.runner")


class DeferredWrites:
    def __init__(self):
        self._items: deque[tuple[str, Callable[[], object]]] = deque()
        self._lock = threading.Lock()
        self.refused: StoreRefused | None = None  # why the oldest queued write waits

    def __len__(self) -> int:
        return len(self._items)

    def do(self, what: str, fn: Callable[[], object]) -> bool:
        """Run `fn` now, after anything queued before it; if the store refuses, queue it (True: done now).
        An error retrying cannot fix is raised as it is."""
        with self._lock:
            if not self._items:
                try:
                    fn()
                    return True
                except Exception as exc:
                    kind = kind_of(exc)
                    if kind is None:
                        raise
                    self.refused = StoreRefused(kind)
            self._items.append((what, fn))
        log.warning("store write deferred (%s): %s", what, self.refused)
        return False

    def flush(self) -> int:
        """Retry the queued writes in order, up to the first the store still refuses; returns how many wait."""
        with self._lock:
            while self._items:
                what, fn = self._items[0]
                try:
                    fn()
                except Exception as exc:
                    kind = kind_of(exc)
                    if kind is not None:
                        self.refused = StoreRefused(kind)
                        return len(self._items)
                    log.exception("deferred store write (%s) failed for good", what)
                self._items.popleft()
                log.info("deferred store write done: %s", what)
            self.refused = None
            return 0
