"""The registry of live sessions of this server process (one LiveSession per started session).

Sessions are loaded lazily from the store the first time the subject page or the operator touches them, so
after a server restart a session that was running comes back at its checkpoint (the first unfinished
trial) as soon as anyone opens it.  One WarmPool of servo processes serves every session's trials.

Housekeeping (one thread, every `HOUSEKEEPING_S`): every quarter of the lease it renews the database leases
of this server's running trials, follows the store (a session it says is aborted, revoked or completed ends
here too; a trial whose lease it no longer gives this server stops recording here — store_link, live_session
`follow_store`) and ends trials of any server whose lease expired; every tick it retries the store writes
the store refused (deferred.py), every SPILL_EVERY_S it replays spill files no writer holds
(spill_replay.py), and it releases sessions (their viser server, threads and port) that are finished or
aborted, or idle — no trial, no subject page, untouched — for `session_idle_s`.  At most `max_live_sessions`
sessions are live at once — *active*: started, holding a task view and a monitor thread (LiveSession.active).
A session the operator has not started holds neither, so opening its link (or many links) takes nothing from
the cap (issue 24: 8 opened links used to block new sessions for 10 min).  Past the cap, `start` — and `get`
of a session stored as running (resumed after a restart) — raise TooManySessions (→ HTTP 409) after
releasing what they can.
"""

from __future__ import annotations

import logging
import threading
import time
import uuid

from backend.config import Settings
from backend.db.models import ENDED_SESSION_STATUSES, SessionStatus
from backend.runner import device_link, store_link
from backend.runner.deferred import DeferredWrites
from backend.runner.live_session import DEFAULT_SETTINGS, LiveSession, SessionError
from backend.runner.servo_process import WarmPool
from backend.runner.spill import spill_dir
from backend.runner.spill_replay import replay_dir
from backend.runner.task_view import TaskView

log = logging.getLogger("aclab.runner")
HOUSEKEEPING_S = 0.5
SPILL_EVERY_S = 5.0


class TooManySessions(SessionError):
    """The server already runs its maximum number of live sessions."""


def make_view(session: LiveSession):
    return TaskView(session.ws)


class SessionManager:
    def __init__(self, db, with_view: bool = True, settings: Settings | None = None):
        self.db = db
        self.with_view = with_view
        self.settings = settings or DEFAULT_SETTINGS
        self.owner = f"{uuid.uuid4().hex[:12]}"  # this server instance, as lease owner
        self._lock = threading.Lock()
        self._start_lock = threading.Lock()  # one start at a time: the cap cannot be passed by a race
        self.sessions: dict[int, LiveSession] = {}
        self.released = 0
        self.deferred = DeferredWrites()  # store writes of any session, kept until the store takes them
        self.spill_dir = str(spill_dir(db.url, self.settings.data_dir))
        self.servo_pool = WarmPool(device_link.warm_up, "aclab-trial-servo")
        if self.settings.servo_prewarm:  # the first trial starts within ms, not after the seconds of warm-up
            self.servo_pool.prime()
        self._stop = threading.Event()
        self._keeper = threading.Thread(target=self._housekeeping, name="aclab-sessions", daemon=True)
        self._keeper.start()

    def get(self, session_id: int) -> LiveSession | None:
        with self._lock:
            live = self.sessions.get(session_id)
            if live is not None:
                live.touch()
                return live
        rec = store_link.load_session(self.db, session_id)
        if rec is None:
            return None
        # a finished session and one nobody started (sessions.status "created") hold nothing: no cap
        active = rec.status not in (*ENDED_SESSION_STATUSES, SessionStatus.CREATED)
        if active and self.live_count() >= self.settings.max_live_sessions:
            self.release_idle()
        with self._lock:
            live = self.sessions.get(session_id)
            if live is not None:
                return live
            if active and self._active() >= self.settings.max_live_sessions:
                raise self._too_many()
            live = LiveSession(
                self.db,
                rec,
                make_view if self.with_view else None,  # made when the session is started (LiveSession.active)
                servo_pool=self.servo_pool,
                rest_s=self.settings.rest_s,
                lease_owner=self.owner,
                settings=self.settings,
                deferred=self.deferred,
                spill_dir=self.spill_dir,
            )
            self.sessions[session_id] = live
            return live

    def start(self, live: LiveSession, rest_s: float | None = None) -> None:
        """The operator starts `live`: it becomes active (its view and monitor) unless the cap is reached."""
        with self._start_lock:
            if not live.active and self.live_count() >= self.settings.max_live_sessions:
                self.release_idle()
                if self.live_count() >= self.settings.max_live_sessions:
                    raise self._too_many()
            live.start(rest_s)

    def _too_many(self) -> TooManySessions:
        return TooManySessions(
            f"session_id: this server already runs {self.settings.max_live_sessions} live sessions "
            "(ACLAB_MAX_LIVE_SESSIONS); finish or abort one, or wait until an idle one is released"
        )

    def _active(self) -> int:
        """Started, unfinished sessions (call with the lock held)."""
        return sum(s.active and not s.finished for s in self.sessions.values())

    def drop(self, session_id: int) -> None:
        """Close and forget a session's live state (a running trial ends as interrupted)."""
        with self._lock:
            live = self.sessions.pop(session_id, None)
        if live is not None:
            live.close()

    def live(self) -> list[LiveSession]:
        with self._lock:
            return list(self.sessions.values())

    def live_count(self) -> int:
        """Sessions counted against max_live_sessions: started and unfinished."""
        with self._lock:
            return self._active()

    # ---------------------------------------------------------------- housekeeping
    def release(self, session_id: int) -> None:
        with self._lock:
            live = self.sessions.pop(session_id, None)
        if live is not None:
            live.close()
            self.released += 1

    def release_idle(self) -> int:
        """Release finished/aborted sessions (after a short grace) and those idle ≥ session_idle_s."""
        ids = [s.id for s in self.live() if s.releasable()]
        for sid in ids:
            self.release(sid)
        return len(ids)

    def _housekeeping(self) -> None:
        lease_s = self.settings.trial_lease_s
        steps = [  # (step, every s): the lease step every quarter of the lease, the others as said
            (self._follow_store, lease_s / 4),
            (self._replay_spills, SPILL_EVERY_S),
            (self._flush_and_release, 0.0),
        ]
        due = [0.0] * len(steps)
        while not self._stop.wait(HOUSEKEEPING_S):
            for i, (step, every) in enumerate(steps):
                now = time.monotonic()
                if now < due[i]:
                    continue
                due[i] = now + every
                try:
                    step(lease_s)
                except Exception as exc:  # never let housekeeping die silently
                    self._log_failure(step.__name__, exc)

    def _flush_and_release(self, _lease_s: float) -> None:
        self.deferred.flush()
        self.release_idle()

    @staticmethod
    def _log_failure(what: str, exc: Exception) -> None:
        from backend.db.store_errors import kind_of

        if kind_of(exc) is not None:  # the store refuses for now: said once per attempt, without a traceback
            log.warning("session housekeeping (%s): %s", what, str(exc).splitlines()[0][:200])
        else:
            log.exception("session housekeeping (%s)", what)

    def _follow_store(self, lease_s: float) -> None:
        """Renew this server's leases, then make every live session follow what the store says (its status,
        and whether it still holds its trial's lease), then end other servers' trials whose lease expired."""
        live = self.live()
        running = {s.trial_writer.trial_id: s for s in live if s.trial_writer is not None}
        held = store_link.renew_leases(self.db, list(running), self.owner, lease_s)
        statuses = store_link.session_statuses(self.db, [s.id for s in live if not s.finished])
        for session in live:
            status = statuses.get(session.id)
            lost = next((t for t, s in running.items() if s is session and t not in held), None)
            ended = status in store_link.ENDED_STATUSES and not session.finished and session.state != status
            if lost is not None or ended:
                # a trial's end takes a moment (its servo process drains): not on this thread
                threading.Thread(target=session.follow_store, args=(status, lost), daemon=True).start()
        n = store_link.reap_expired(self.db, own_owner=self.owner)
        if n:
            log.warning("%d trial(s) whose lease expired marked interrupted", n)

    def _replay_spills(self, _lease_s: float) -> None:
        for done in replay_dir(self.db.url, self.spill_dir):
            log.warning("trial %s: %s samples replayed from a spill file", done["trial_id"], done["samples"])

    def close(self) -> None:
        self._stop.set()
        self._keeper.join(2.0)
        with self._lock:
            sessions, self.sessions = list(self.sessions.values()), {}
        for s in sessions:
            s.close()
        self.servo_pool.close()
