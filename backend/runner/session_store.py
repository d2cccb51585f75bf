"""What a live session takes from the store and owes it (docs/recording.md "One clock, and the store decides";
backend/runner/live_session.py).

`SessionStore` is the session's handle on the store: its writes go through the manager's DeferredWrites (made
now, or kept and retried while the store refuses; the action then answers 503/507 with a message), and it
refuses an action while another station holds the session's trial lease.  What the store ended (a session
aborted, revoked or completed at another station, a trial whose lease the store no longer gives this station)
the session ends here too (LiveSession.follow_store, called by the manager's housekeeping).
"""

from __future__ import annotations

from collections.abc import Callable

from backend.db.models import SessionStatus
from backend.db.store_errors import StoreRefused
from backend.runner import store_link
from backend.runner.deferred import DeferredWrites
from backend.runner.session_machine import DISK_FULL, SessionError

__all__ = ["ABORTED_ELSEWHERE", "DISK_FULL", "ENDED_ELSEWHERE", "LEASE_LOST", "SessionError", "SessionStore"]

ABORTED_ELSEWHERE = "the operator aborted the session at another station"
ENDED_ELSEWHERE = {  # why a trial running here ends when the store ended its session
    "aborted": ABORTED_ELSEWHERE,
    "revoked": "the operator revoked the session's link",
    "completed": "the session was completed at another station",
}
LEASE_LOST = "the store gave this trial's lease up (another station ended it): recording stopped here"


class SessionStore:
    """The store as one session (`session_id`, run by station `lease_owner`) sees it."""

    def __init__(self, db: object, session_id: int, lease_owner: str, deferred: DeferredWrites):
        self.db, self.session_id, self.lease_owner, self.deferred = db, session_id, lease_owner, deferred

    def write(self, what: str, fn: Callable[[], object]) -> None:
        """A store write this session needs: made now, or (store busy, gone or full) kept and retried by the
        manager's housekeeping until it lands."""
        self.deferred.do(f"session {self.session_id}: {what}", fn)

    def raise_if_deferred(self) -> None:
        """After an action: if its writes wait for the store, say so (→ 503/507 with the message)."""
        refused = self.deferred.refused if len(self.deferred) else None
        if refused is not None:
            raise StoreRefused(
                refused.kind, f"{refused}; done at this station, and written to the store when it answers"
            )

    def check_here(self) -> None:
        """SessionError when another station runs a live trial of this session (the store's lease says so)."""
        other = store_link.running_elsewhere(self.db, self.session_id, self.lease_owner)
        if other is not None:
            raise SessionError(
                f"session {self.session_id} runs its trial {other['trial_id']} at another station "
                "(the store holds that station's lease): act there, or abort the session"
            )

    def status(self) -> str | None:
        """The session's status in the store now."""
        return store_link.session_statuses(self.db, [self.session_id]).get(self.session_id)

    @staticmethod
    def check_waiting(session_id: int, status: str | None) -> None:
        """SessionError when the store says the session is no longer waiting to start (another station
        started or ended it after this one loaded it): this station's copy is stale and must not be written."""
        if status != SessionStatus.CREATED:
            raise SessionError(f"session {session_id} is {status} in the store (started at another station?)")
