"""The live session's state machine (docs/live.md): pure, synchronous, free of side effects.

It holds the session's state and its place in the protocol, and decides what each event does — an operator or
subject action, a trial ending, the subject's page lost or back, a timeout — from the event and the time `now`
(monotonic s) it is given.  It starts nothing, stores nothing and reads no clock: the driver
(backend/runner/live_session.py LiveSession) performs what it decides (starts and stops trials, writes the
store) and tells it what happened.  An event the current state does not allow raises `IllegalTransition`
("cannot pause: the session is waiting", HTTP 409).

States: waiting → instructions → (path-following: choose_start) → to_start → running → instructions … ;
`rest` between the blocks (a change of task kind), `rest_s` long, cut short by the operator; paused;
completed; aborted; revoked.  A trial that does not complete is re-run: the session goes back to the
instructions of the same item.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from backend.db.models import ENDED_SESSION_STATUSES, SessionStatus, TrialStatus
from device.contract import SessionState as S
from device.contract import TaskKind

FINISHED = (S.COMPLETED, S.ABORTED)
START_FROM = (S.WAITING,)  # the states each operator action is allowed in
PAUSE_FROM = (S.INSTRUCTIONS, S.CHOOSE_START, S.TO_START, S.RUNNING, S.REST)
ABORT_FROM = tuple(s for s in S if s not in (S.COMPLETED, S.ABORTED, S.REVOKED))
DISK_FULL = "the store's disk is full: recording stopped (samples stored up to then are kept)"
PAGE_CLOSED = "the subject's page closed or reloaded"
PAGE_LOST = "connection to the subject's page lost"
SERVO_DIED = "its servo process died"


class SessionError(RuntimeError):
    """An action that the session's current state (or the store) does not allow (→ HTTP 409)."""


class IllegalTransition(SessionError):
    """An event the session's state machine does not allow in its current state."""


@dataclass(frozen=True)
class TrialEnd:
    """The machine's verdict on a running trial: end it with `status` (`reason` kept with an unfinished one)."""

    status: TrialStatus
    reason: str | None = None
    page_gone: bool = False  # the page stayed away past the grace (the loss's length is noted when it is back)


@dataclass(frozen=True)
class TrialFacts:
    """What the monitor sees of the running trial at one tick."""

    done: bool  # its flow finished
    failed: bool  # its servo process died
    store_full: bool  # the store refused its samples: disk full
    age: float  # s since it started


@dataclass(frozen=True)
class Reconnect:
    """The subject's page came back `lost_s` after an abrupt loss: within the running trial (`in_trial`),
    or after the loss ended trial `ended_trial` (its end reason gets the full length now)."""

    lost_s: float
    in_trial: bool
    ended_trial: int | None


def at_start(p: tuple[float, float] | None, pose: tuple[float, float, float]) -> bool:
    """Is pointer sample `p` (x, y, m) within the start pose (x, y, tolerance, m)?"""
    x, y, tol = pose
    return p is not None and math.hypot(p[0] - x, p[1] - y) <= tol


@dataclass
class SessionMachine:
    """State and protocol position of one session; `kinds` are its items' task kinds in run order."""

    kinds: Sequence[str]
    state: S = S.WAITING
    next_index: int = 0
    completed: list[int] = field(default_factory=list)
    interrupted: list[int] = field(default_factory=list)
    rest_s: float = 300.0
    paused_from: S | None = None
    rest_until: float = 0.0  # monotonic s the rest ends at (state rest)
    rest_left: float = 0.0  # s of rest left when paused during it
    start_end: int | None = None  # the path end chosen for the next trial (to_start)
    to_start_since: float = 0.0  # only pointer samples from then on count for the start pose
    lost_since: float | None = None  # when the running trial's page was lost abruptly
    lost_trial: int | None = None  # the trial that loss ended (its note gets the full length later)

    @classmethod
    def resumed(cls, kinds: Sequence[str], checkpoint: dict[str, Any], status: str, rest_s: float) -> SessionMachine:
        """The machine of a stored session: its checkpoint (next_index, completed, interrupted, rest_s) and status."""
        m = cls(
            kinds,
            next_index=int(checkpoint.get("next_index", 0)),
            completed=list(checkpoint.get("completed", [])),
            interrupted=list(checkpoint.get("interrupted", [])),
            rest_s=float(checkpoint.get("rest_s", rest_s)),
        )
        if status == SessionStatus.COMPLETED or m.next_index >= len(kinds):
            m.state = S.COMPLETED
        elif status in (SessionStatus.ABORTED, SessionStatus.REVOKED):
            m.state = S(status)  # a revoked session's link no longer works: nothing more runs
        elif status == SessionStatus.RUNNING:
            m.state = S.INSTRUCTIONS  # resumed after a restart, at the first unfinished trial
        return m

    def checkpoint(self) -> dict[str, Any]:
        return {
            "next_index": self.next_index,
            "completed": self.completed,
            "interrupted": self.interrupted,
            "rest_s": self.rest_s,
        }

    # ---------------------------------------------------------------- reading
    @property
    def finished(self) -> bool:
        return self.state in FINISHED

    @property
    def kind(self) -> str | None:
        """The task kind of the next item (None: the protocol is done)."""
        return self.kinds[self.next_index] if self.next_index < len(self.kinds) else None

    def first_of_block(self) -> bool:
        i = self.next_index
        return i == 0 or (i < len(self.kinds) and self.kinds[i - 1] != self.kinds[i])

    def rest_remaining(self, now: float) -> float:
        if self.state == S.REST:
            return max(0.0, self.rest_until - now)
        return self.rest_left if self.state == S.PAUSED and self.paused_from == S.REST else 0.0

    def lost_too_long(self, now: float, grace_s: float, *, connected: bool) -> bool:
        """The running trial's page has been gone (no new connection) for longer than the grace."""
        return self.lost_since is not None and not connected and now - self.lost_since > grace_s

    def check(self, action: str, allowed: Sequence[S]) -> None:
        """IllegalTransition unless the state is one of `allowed` (the message names the action and state)."""
        if self.state not in allowed:
            raise IllegalTransition(f"cannot {action}: the session is {self.state}")

    # ---------------------------------------------------------------- operator events
    def start(self) -> None:
        self.check("start", START_FROM)
        self.state = S.INSTRUCTIONS

    def pause(self, now: float) -> None:
        """Pause; a running trial (which the driver has ended) resumes at the instructions of its item."""
        self.check("pause", PAUSE_FROM)
        if self.state == S.RUNNING:
            self.paused_from = S.INSTRUCTIONS
        else:
            self.paused_from = self.state
            if self.state == S.REST:
                self.rest_left = max(0.0, self.rest_until - now)
        self.state = S.PAUSED

    def resume(self, now: float) -> None:
        self.check("resume", (S.PAUSED,))
        self.state = self.paused_from or S.INSTRUCTIONS
        self.to_start_since = now  # to_start again: a pointer sample from now on
        if self.state == S.REST:
            self.rest_until = now + self.rest_left

    def abort(self) -> None:
        self.check("abort", ABORT_FROM)
        self.state = S.ABORTED

    def skip_rest(self) -> None:
        if self.state != S.REST and not (self.state == S.PAUSED and self.paused_from == S.REST):
            raise IllegalTransition(f"cannot skip the rest: the session is {self.state}")
        self.state = S.INSTRUCTIONS

    def follows(self, status: str) -> bool:
        """Does a store status end this session here (aborted, revoked or completed elsewhere)?"""
        return status in ENDED_SESSION_STATUSES and not self.finished and self.state != S.REVOKED

    def end_as(self, status: str) -> None:
        """The store ended the session (`follows(status)`): this copy ends the same way."""
        if not self.follows(status):
            raise IllegalTransition(f"cannot end as {status}: the session is {self.state}")
        self.state = S(status)

    # ---------------------------------------------------------------- subject events
    def begin(self) -> None:
        """Instructions read: a path-following trial first asks for its start end (choose_start)."""
        self.check("begin", (S.INSTRUCTIONS,))
        if self.kind != TaskKind.PATH:
            raise IllegalTransition("cannot choose a start: a target-reaching trial starts at the centre")
        self.state = S.CHOOSE_START

    def check_end(self, end: int) -> None:
        self.check("choose a start", (S.CHOOSE_START,))
        if end not in (0, 1):
            raise ValueError("end: must be 0 (first end of the path) or 1 (last end)")

    def to_start(self, start_end: int | None, now: float) -> None:
        """Wait for the hand at the start pose: a path's chosen end, or (target-reaching) the centre."""
        if self.kind == TaskKind.PATH:
            self.check_end(-1 if start_end is None else start_end)
        else:
            self.check("begin", (S.INSTRUCTIONS,))
        self.start_end, self.to_start_since, self.state = start_end, now, S.TO_START

    def trial_started(self) -> None:
        self.check("start a trial", (S.TO_START,))
        self.state, self.lost_since, self.lost_trial = S.RUNNING, None, None

    def start_failed(self) -> None:
        """The trial could not start: back to the instructions (a session the store ended keeps its state)."""
        if self.state == S.TO_START:
            self.state = S.INSTRUCTIONS

    # ---------------------------------------------------------------- trial events
    def trial_ended(self, trial_id: int, status: str) -> None:
        """The running trial ended with `status` (the state changes with the event that ended it): a completed
        trial advances the protocol, any other is kept to be re-run."""
        self.check("end a trial", (S.RUNNING,))
        if status == TrialStatus.COMPLETED:
            self.completed.append(trial_id)
            self.next_index += 1
        else:
            self.interrupted.append(trial_id)

    def after_completed(self, now: float) -> S:
        """After a completed trial: the session is done, rests (the next item is of another kind) or shows
        the next instructions."""
        self.check("go on after a trial", (S.RUNNING,))
        if self.next_index >= len(self.kinds):
            self.state = S.COMPLETED
        elif self.kinds[self.next_index] != self.kinds[self.next_index - 1]:
            self.state, self.rest_until = S.REST, now + self.rest_s
        else:
            self.state = S.INSTRUCTIONS
        return self.state

    def rerun(self) -> None:
        """The running trial was stopped unfinished: back to its instructions, to be re-run."""
        self.check("stop a trial", (S.RUNNING,))
        self.state = S.INSTRUCTIONS

    def watch(
        self, trial: TrialFacts, now: float, *, max_trial_s: float, grace_s: float, connected: bool
    ) -> TrialEnd | None:
        """What one monitor tick does to the running trial: nothing (None), or end it (the verdict).  A
        completed trial's verdict has no reason; any other ends it to be re-run."""
        if trial.done:
            return TrialEnd(TrialStatus.COMPLETED)
        if self.lost_too_long(now, grace_s, connected=connected):
            return TrialEnd(TrialStatus.INTERRUPTED, f"{PAGE_LOST} (no reconnection within {grace_s:g} s)", True)
        if trial.store_full:
            return TrialEnd(TrialStatus.INTERRUPTED, DISK_FULL)
        if trial.age > max_trial_s:
            return TrialEnd(TrialStatus.ABORTED, f"max trial length ({max_trial_s:g} s)")
        if trial.failed:
            return TrialEnd(TrialStatus.INTERRUPTED, SERVO_DIED)
        return None

    def tick(self, now: float) -> None:
        """A timeout: the rest between the blocks ends."""
        if self.state == S.REST and now >= self.rest_until:
            self.state = S.INSTRUCTIONS

    # ---------------------------------------------------------------- the subject's page
    def page_lost(self, now: float, *, closed: bool, grace_s: float) -> TrialEnd | None:
        """The page went away: closed (or no grace), a running trial ends now (to be re-run); lost abruptly,
        the grace starts (`lost_too_long` after it)."""
        if self.state != S.RUNNING:
            return None
        if closed or grace_s <= 0:
            return TrialEnd(TrialStatus.INTERRUPTED, PAGE_CLOSED if closed else PAGE_LOST)
        self.lost_since = now
        return None

    def page_back(self, now: float) -> Reconnect | None:
        """A (re)connection of the page: after an abrupt loss, how long it was gone and what it cost."""
        if self.lost_since is None:
            return None
        back = Reconnect(now - self.lost_since, self.state == S.RUNNING, self.lost_trial)
        self.lost_since, self.lost_trial = None, None
        return back

    def lost_ended(self, trial_id: int) -> None:
        """The grace ran out and ended trial `trial_id` (the driver stopped it): re-run it."""
        self.rerun()
        self.lost_trial = trial_id
