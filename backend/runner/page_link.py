"""The subject page's connection to a live session (a mixin of backend/runner/live_session.py LiveSession).

The pointer websocket (backend/api/pointer_socket.py) reports each connection (`pointer_connected`), its
end (`pointer_lost`, closed cleanly or lost abruptly) and the state frames its page was too slow to take
(`stale_frame`).  A page closed or reloaded ends a running trial at once ("the subject's page closed or
reloaded"); a connection lost abruptly gives the page ACLAB_RECONNECT_GRACE_S (default 2 s) to come back:
meanwhile the hand target holds (no new pointer samples: input_health.GuardedHand), a reconnection within
the grace keeps the trial (the reconnect and the loss, its trial time and length, go into the trial's
quality record), and the session's monitor ends it after the grace (`end_lost`) as interrupted with the
reason; the length of that loss is added to the reason when the page comes back.
"""

from __future__ import annotations

import time

from backend.db.models import TrialStatus
from backend.runner import store_link
from device.contract import SessionState as S

PAGE_CLOSED = "the subject's page closed or reloaded"


class PageLink:
    """Connection bookkeeping of a LiveSession (uses its lock, state, trial, hand, settings, db)."""

    def pointer_connected(self, owner) -> int:
        """A (re)connection of the subject's page: it owns the input from now on; returns its epoch.  Back
        within the grace of an abrupt loss, the running trial goes on (the loss is kept in its record)."""
        with self.lock:
            self.pointer_owner = owner
            self.touch()
            if self.lost_since is not None:
                lost = time.monotonic() - self.lost_since
                if self.state == S.RUNNING and self.trial is not None:
                    self.outages.append({"t": round(self.trial.age() - lost, 3), "duration": round(lost, 3)})
                elif self.lost_trial is not None:  # the loss ended that trial: now its length is known
                    self._note_lost(self.lost_trial, lost)
                self.lost_since, self.lost_trial = None, None
            return self.hand.new_epoch()

    def _note_lost(self, trial_id: int, lost: float) -> None:
        reason = f"connection to the subject's page lost for {lost:.1f} s (grace {self.settings.reconnect_grace_s:g} s)"
        self._store(f"end reason of trial {trial_id}", lambda: store_link.end_note(self.db, trial_id, reason))
        if self.last_trial and self.last_trial.get("id") == trial_id:
            self.last_trial = {**self.last_trial, "reason": reason}

    def pointer_lost(self, owner, closed: bool = True) -> None:
        """The subject's page went away.  Closed (reload, close, navigation: a clean close or its "bye"): an
        unfinished trial is interrupted now, to be re-run.  Lost abruptly (a network drop): the hand holds
        and the monitor ends the trial only if no new connection comes within the grace."""
        with self.lock:
            if owner is not self.pointer_owner:
                return
            self.pointer_owner = None
            self.touch()
            if self.state != S.RUNNING:
                return
            if closed or self.settings.reconnect_grace_s <= 0:
                self._end_trial(
                    TrialStatus.INTERRUPTED, PAGE_CLOSED if closed else "connection to the subject's page lost"
                )
                self.state = S.INSTRUCTIONS
            else:
                self.lost_since = time.monotonic()

    def stale_frame(self, owner) -> None:
        """The owner's page had not taken the previous state frames: one more dropped (pointer_socket.py)."""
        if owner is self.pointer_owner and self.state == S.RUNNING:
            self.stale_frames += 1

    def lost_too_long(self) -> bool:
        """The running trial's page has been gone (no new connection) for longer than the grace."""
        lost = self.lost_since
        return (
            lost is not None
            and self.pointer_owner is None
            and time.monotonic() - lost > self.settings.reconnect_grace_s
        )

    def end_lost(self) -> None:
        """Monitor: end the running trial whose page has been gone for longer than the grace."""
        grace = self.settings.reconnect_grace_s
        trial_id = self.trial_writer.trial_id
        self._end_trial(
            TrialStatus.INTERRUPTED, f"connection to the subject's page lost (no reconnection within {grace:g} s)"
        )
        self.state, self.lost_trial = S.INSTRUCTIONS, trial_id
