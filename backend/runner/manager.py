"""The registry of live sessions of this server process (one LiveSession per started session).

Sessions are loaded lazily from the store the first time the subject page or the operator touches them, so
after a server restart a session that was running comes back at its checkpoint (the first unfinished
trial) as soon as anyone opens it.  One WarmPool of servo processes serves every session's trials.
"""
from __future__ import annotations

import threading

from backend.runner import device_link, store_link
from backend.runner.live_session import DEFAULT_REST_S, LiveSession
from backend.runner.servo_process import WarmPool
from backend.runner.task_view import TaskView
from device.tasks import build_task as _build
from device.tasks import spec_from_dict


def build_task(kind: str, spec: dict, workspace):
    return _build(spec_from_dict(kind, spec), workspace)


def make_view(session: LiveSession):
    return TaskView(session.ws, session.snapshot)


class SessionManager:
    def __init__(self, db, with_view: bool = True, rest_s: float = DEFAULT_REST_S):
        self.db = db
        self.rest_s = float(rest_s)       # the rest between blocks of a session that has not set its own
        self.with_view = with_view
        self._lock = threading.Lock()
        self.sessions: dict[int, LiveSession] = {}
        self.servo_pool = WarmPool(device_link.WARM_UP, "aclab-trial-servo")
        self.servo_pool.prime()          # the first trial starts within ms, not after the seconds of warm-up

    def get(self, session_id: int) -> LiveSession | None:
        with self._lock:
            live = self.sessions.get(session_id)
            if live is None:
                rec = store_link.load_session(self.db, session_id)
                if rec is None:
                    return None
                live = LiveSession(self.db, rec, build_task, make_view if self.with_view else None,
                                   servo_pool=self.servo_pool, rest_s=self.rest_s)
                self.sessions[session_id] = live
            return live

    def drop(self, session_id: int) -> None:
        """Close and forget a session's live state (a running trial ends as interrupted)."""
        with self._lock:
            live = self.sessions.pop(session_id, None)
        if live is not None:
            live.close()

    def live(self) -> list[LiveSession]:
        with self._lock:
            return list(self.sessions.values())

    def close(self) -> None:
        with self._lock:
            sessions, self.sessions = list(self.sessions.values()), {}
        for s in sessions:
            s.close()
        self.servo_pool.close()
