"""What a live session takes from the store and owes it (docs/recording.md "One clock, and the store decides";
backend/runner/live_session.py).

`SessionStore` is a mixin of LiveSession: its store writes go through the manager's DeferredWrites (made now,
or kept and retried while the store refuses; the action then answers 503/507 with a message), it refuses to
act while another station holds the session's trial lease, and `follow_store` (called by the manager's
housekeeping) ends here what the store ended: a session aborted, revoked or completed at another station, a
trial whose lease the store no longer gives this station.
"""

from __future__ import annotations

import logging

from backend.db.models import SessionStatus, TrialStatus
from backend.db.store_errors import StoreRefused
from backend.runner import store_link
from device.contract import SessionState as S

log = logging.getLogger("aclab.runner")
DISK_FULL = "the store's disk is full: recording stopped (samples stored up to then are kept)"
ABORTED_ELSEWHERE = "the operator aborted the session at another station"
ENDED_ELSEWHERE = {  # why a trial running here ends when the store ended its session
    "aborted": ABORTED_ELSEWHERE,
    "revoked": "the operator revoked the session's link",
    "completed": "the session was completed at another station",
}
LEASE_LOST = "the store gave this trial's lease up (another station ended it): recording stopped here"


class SessionError(RuntimeError):
    """An action that the session's current state does not allow (→ HTTP 409)."""


class SessionStore:
    """Store-facing part of a LiveSession (mixin; see the module docstring)."""

    def _store(self, what: str, fn) -> None:
        """A store write this session needs: made now, or (store busy, gone or full) kept and retried by the
        manager's housekeeping until it lands."""
        self.deferred.do(f"session {self.id}: {what}", fn)

    def _raise_if_deferred(self) -> None:
        """After an action: if its writes wait for the store, say so (→ 503/507 with the message)."""
        refused = self.deferred.refused if len(self.deferred) else None
        if refused is not None:
            raise StoreRefused(
                refused.kind, f"{refused}; done at this station, and written to the store when it answers"
            )

    def _check_here(self) -> None:
        """SessionError when another station runs a live trial of this session (the store's lease says so)."""
        other = store_link.running_elsewhere(self.db, self.id, self.lease_owner)
        if other is not None:
            raise SessionError(
                f"session {self.id} runs its trial {other['trial_id']} at another station "
                "(the store holds that station's lease): act there, or abort the session"
            )

    def _check_not_started_elsewhere(self) -> None:
        """SessionError when the store says the session is no longer waiting to start (another station
        started or ended it after this one loaded it): this station's copy is stale and must not be written."""
        status = store_link.session_statuses(self.db, [self.id]).get(self.id)
        if status in store_link.ENDED_STATUSES:
            self._follow_status(status)
        if status != SessionStatus.CREATED:
            raise SessionError(f"session {self.id} is {status} in the store (started at another station?)")

    def follow_store(self, status: str | None, trial_id: int | None = None) -> None:
        """Act on what the store says: a session it ended (aborted, revoked or completed, maybe at another
        station) ends here too, a running trial with it; trial `trial_id`, whose lease the store no longer
        gives this station, stops recording here."""
        with self.lock:
            if status is not None:
                self._follow_status(status)
            trial = self.trial
            if trial_id is not None and trial is not None and self.trial_writer.trial_id == trial_id and not trial.done:
                log.warning("session %s: the store no longer gives trial %s to this station", self.id, trial_id)
                self._end_trial(TrialStatus.INTERRUPTED, LEASE_LOST)
                self.state = S.INSTRUCTIONS

    def _follow_status(self, status: str) -> None:
        if status not in store_link.ENDED_STATUSES or self.finished or self.state == S.REVOKED:
            return
        log.info("session %s is %s in the store: ending it here", self.id, status)
        if self.state == S.RUNNING:
            self._end_trial(TrialStatus.ABORTED, ENDED_ELSEWHERE[status])
        self.state = S(status)
