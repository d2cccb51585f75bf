"""A session running its protocol for one subject: the driver of its state machine (docs/live.md).

The machine (backend/runner/session_machine.py) holds the state and decides what each event does; LiveSession
performs it: it starts trials (a warm servo process, the trial row, the hand), stops them, writes the store,
shows the task view, and tells the machine what happened.  States: waiting (operator has not started) → instructions (before each trial; the block's instructions
before its first) → choose_start (path-following: the subject clicks either end) → to_start (the subject
brings the hand to the start pose: the target task's centre, the path's chosen end, within
device_link.start_tolerance; no trial row exists and nothing is recorded until then, and the trial's hand
target starts at the tip) → running → next instructions … ; between the path-following and target-reaching
blocks a `rest` of `rest_s` seconds that the operator may cut short; paused (operator) ; completed ; aborted.
With no subject page connected (an API client driving the session) the hand is placed on the start point
and held there, so the trial starts at once.

Checkpoints are written at trial boundaries only (store_link.save_checkpoint).  A trial that does not
finish is kept with its samples and the reason (trial params "end_reason"), and the session goes back to
the instructions of that same trial, which is re-run: an operator pause, or the trial outlasting
ACLAB_MAX_TRIAL_S ("max trial length"), ends it as "aborted"; the
subject's page closing or reloading, its connection lost for longer than ACLAB_RECONNECT_GRACE_S (a shorter
loss keeps the trial: the hand holds, the reconnect is counted), its servo process dying, or a server
shutdown as "interrupted".
The subject page's connection: the pointer websocket (backend/api/pointer_socket.py) reports each connection
(`pointer_connected`), its end (`pointer_lost`, closed cleanly or lost abruptly) and the state frames its page
was too slow to take (`stale_frame`).  A page closed or reloaded ends a running trial at once; a connection lost
abruptly gives the page ACLAB_RECONNECT_GRACE_S (default 2 s) to come back: meanwhile the hand target holds
(input_health.GuardedHand), a reconnection within the grace keeps the trial (the loss goes into its quality
record), and after the grace the monitor ends it as interrupted; the loss's length is added to the reason when
the page comes back.
What the session shows of itself (instructions, progress, the polled state, live input quality):
backend/runner/session_views.py; what it takes from the store and owes it (deferred writes, another station's
lease, the store's status): backend/runner/session_store.py.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from backend.analysis_error import AnalysisError
from backend.config import Settings
from backend.db.models import SessionStatus, TrialStatus
from backend.db.sample_writer import TrialWriter
from backend.runner import adaptive_link, device_link, store_link
from backend.runner.deferred import DeferredWrites
from backend.runner.pointer_hand import PointerHand
from backend.runner.servo_process import WarmPool
from backend.runner.session_machine import (
    ABORT_FROM,
    FINISHED,
    PAUSE_FROM,
    SERVO_DIED,
    START_FROM,
    SessionError,
    SessionMachine,
    TrialEnd,
    TrialFacts,
    at_start,
)
from backend.runner.session_store import ENDED_ELSEWHERE, LEASE_LOST, SessionStore
from backend.runner.session_trials import SessionTrials
from backend.runner.trial_run import TrialRun
from device.contract import SessionState as S
from device.tasks import PathTask, build_task

__all__ = ["DEFAULT_SETTINGS", "FINISHED", "LiveSession", "SessionError"]

log = logging.getLogger("aclab.runner")
DEFAULT_REST_S = 300.0  # s between the blocks (ACLAB_REST_S, backend/config.py, overrides it)
MONITOR_HZ = 50.0
FINISHED_GRACE_S = 5.0  # a completed/aborted session is released this long after its last use
DEFAULT_SETTINGS = Settings.model_construct()  # field defaults, no environment (tests build sessions bare)


class LiveSession:
    def __init__(
        self,
        db: Any,
        rec: store_link.SessionRecord,
        view_factory: Callable[[LiveSession], Any] | None = None,
        servo_pool: WarmPool | None = None,
        *,
        rest_s: float = DEFAULT_REST_S,
        lease_owner: str = "local",
        settings: Settings | None = None,
        deferred: DeferredWrites | None = None,
        spill_dir: str | None = None,
    ):
        self.db, self.rec, self.id = db, rec, rec.id
        deferred = deferred if deferred is not None else DeferredWrites()  # the manager's: outlives us
        self.store = SessionStore(db, rec.id, lease_owner, deferred)
        self.spill_dir = spill_dir
        self.settings = settings or DEFAULT_SETTINGS
        self.lease_owner = lease_owner
        self.last_touch = time.monotonic()
        self.servo_pool = servo_pool or WarmPool(device_link.warm_up)
        self.lock = threading.RLock()
        self.ws = store_link.load_workspace(db)
        self.machine = SessionMachine.resumed([it.kind for it in rec.items], rec.checkpoint, rec.status, rest_s)
        self.last_trial: dict[str, Any] | None = rec.last_trial
        self.hand = PointerHand(self.ws)
        self.trials = SessionTrials(
            rec, self.ws, self.hand, self.store, settings=self.settings, servo_pool=self.servo_pool, spill_dir=spill_dir
        )
        self.pointer_owner: object | None = None  # the one websocket whose input drives the hand
        self.start_error: str | None = None  # why the last trial could not start (shown to the subject)
        self.task: Any = None  # the current item's geometry (device.tasks PathTask | TargetTask)
        self.view: Any = None  # its task view (backend/runner/task_view.py), made when started
        self._view_factory = view_factory
        self.lsl: Any = None  # ACLAB_LSL: the session's outlet (lsl_outlet.py), made with the view
        self.active = False  # holds its task view (a viser server: threads, a port) and its monitor thread
        self._stop = threading.Event()
        self._monitor = threading.Thread(target=self._watch, name=f"aclab-session-{self.id}", daemon=True)
        if not self.finished and self.state not in (S.WAITING, S.REVOKED):  # resumed after a restart
            self._activate()
        self._prepare_item()

    # ---------------------------------------------------------------- reading (session_views.py: the rest)
    @property
    def state(self) -> S:
        return self.machine.state

    @property
    def finished(self) -> bool:
        return self.machine.finished

    @property
    def rest_s(self) -> float:
        return self.machine.rest_s

    @property
    def trial(self) -> TrialRun | None:
        return self.trials.trial

    @property
    def trial_writer(self) -> TrialWriter | None:
        return self.trials.writer

    @property
    def item(self) -> store_link.ProtocolItem | None:
        items, i = self.rec.items, self.machine.next_index
        return items[i] if i < len(items) else None

    def start_pose(self) -> tuple[float, float, float] | None:
        """(x, y, tolerance) of the start pose the next trial waits for, m (None outside to_start)."""
        if self.state != S.TO_START or self.task is None:
            return None
        x, y = device_link.start_point(self.task, self.machine.start_end or 0)
        return (x, y, device_link.start_tolerance(self.task))

    # ---------------------------------------------------------------- life time (manager.py releases)
    def _activate(self) -> None:
        """Take what a started session needs: its task view, its monitor thread (and its LSL outlet).  A
        session nobody has started (WAITING: a subject link opened, or not) holds none (issue 24); `start`
        activates it."""
        if self.active:
            return
        self.active = True
        if self._view_factory is not None:
            self.view = self._view_factory(self)
        if self.settings.lsl:
            from backend.runner.lsl_outlet import SessionOutlet

            self.lsl = SessionOutlet(self.settings, self.rec.id, self.rec.subject_code, self.rec.protocol_name)
        self._monitor.start()

    def touch(self) -> None:
        self.last_touch = time.monotonic()

    def idle_for(self) -> float:
        """Seconds since anyone used this session (0 while a trial runs or, unfinished, a page drives it)."""
        if not self.finished and (self.state == S.RUNNING or self.pointer_owner is not None):
            return 0.0
        return time.monotonic() - self.last_touch

    def releasable(self) -> bool:
        """Finished or aborted and untouched for FINISHED_GRACE_S, or idle for the configured time."""
        limit = FINISHED_GRACE_S if self.finished else self.settings.session_idle_s
        return self.idle_for() >= limit

    def _checkpoint(self, status: str | None = None) -> None:
        store_link.save_checkpoint(self.db, self.id, self.machine.checkpoint(), status)

    def _prepare_item(self) -> None:
        """Build the geometry of the current item and show it (no trial running yet)."""
        item = self.item
        self.task = build_task(item.spec, self.ws) if item else None
        if self.view is not None and self.task is not None:
            if isinstance(self.task, PathTask):
                self.view.show_path_task(self.task)
            else:
                self.view.show_target_task(self.task)

    # ---------------------------------------------------------------- operator actions
    def start(self, rest_s: float | None = None) -> None:
        with self.lock:
            if rest_s is not None:
                self.machine.rest_s = float(rest_s)
            self.machine.check("start", START_FROM)
            status = self.store.status()
            if status is not None:
                self._follow_status(status)  # ended at another station: ended here too
            self.store.check_waiting(self.id, status)
            self._check_adaptive(range(self.machine.next_index, len(self.rec.items)))
            self._checkpoint(SessionStatus.RUNNING)  # the store first: a refused write changes nothing here
            self._activate()
            self._prepare_item()  # shows the item in the new view
            self.machine.start()

    def pause(self) -> None:
        with self.lock:
            self.machine.check("pause", PAUSE_FROM)
            if self.state == S.RUNNING:
                self._end_trial(TrialStatus.ABORTED, "paused by the operator")
            else:
                self.store.check_here()
            self.machine.pause(time.monotonic())
        self.store.raise_if_deferred()

    def resume(self) -> None:
        with self.lock:
            self.machine.check("resume", (S.PAUSED,))
            self.store.check_here()
            self.machine.resume(time.monotonic())

    def abort(self) -> None:
        with self.lock:
            self.machine.check("abort", ABORT_FROM)
            if self.state == S.RUNNING:
                self._end_trial(TrialStatus.ABORTED, "the operator aborted the session")
            self.machine.abort()
            # the status only: a station not running the session must not write its stale checkpoint
            self.store.write(
                "abort the session", lambda: store_link.end_session(self.db, self.id, SessionStatus.ABORTED)
            )
        self.store.raise_if_deferred()

    def skip_rest(self) -> None:
        with self.lock:
            self.machine.skip_rest()

    # ---------------------------------------------------------------- subject actions
    def begin(self) -> None:
        with self.lock:
            self.machine.check("begin", (S.INSTRUCTIONS,))
            self.start_error = None
            self.store.check_here()
            if isinstance(self.task, PathTask):
                self.machine.begin()
            else:
                self._to_start(None)

    def choose_start(self, end: int) -> None:
        with self.lock:
            self.machine.check_end(end)
            self._to_start(end)

    def _to_start(self, start_end: int | None) -> None:
        """Wait for the hand at the start pose (to_start); the trial starts at once if it is there already."""
        self._check_adaptive([self.machine.next_index])  # a missing model is refused now (409), not after the wait
        self.machine.to_start(start_end, time.monotonic())
        if self.view is not None and isinstance(self.task, PathTask):
            self.view.show_path_task(self.task, chosen_start=start_end)  # the chosen end green, the other red
        self._start_if_ready()

    def _start_if_ready(self) -> None:
        """Start the trial once the subject's pointer (a sample since to_start began) is within the start
        tolerance; with no subject page connected at all, the hand is placed on the start at once."""
        pose = self.start_pose()
        if pose is None:
            return
        if self.pointer_owner is not None and not at_start(self.hand.latest_since(self.machine.to_start_since), pose):
            return
        try:
            self._start_trial(self.machine.start_end)
        except Exception as exc:  # back to the instructions, said (never retried 50 times a second)
            known = isinstance(exc, SessionError)  # e.g. another server's live trial in this session
            self.machine.start_failed()
            self.start_error = str(exc) if known else "the trial could not start; please tell the operator"
            if threading.current_thread() is not self._monitor:
                raise
            if not known:
                log.exception("session %s: the trial could not start", self.id)

    # ---------------------------------------------------------------- trials
    def _check_adaptive(self, positions: Iterable[int]) -> dict[int, dict[str, Any]]:
        """The servo jobs (adaptive_link.job_of) of the items at `positions` with live recognition, from the
        store's current settings; SessionError naming the item and model_id when a model went away."""
        store_link.refresh_adaptive(self.db, self.rec)
        jobs = {}
        for k in positions:
            item = self.rec.items[k]
            if item.adaptive:
                try:
                    jobs[k] = adaptive_link.job_of(self.db, item.adaptive, item.kind)
                except AnalysisError as exc:
                    raise SessionError(f"protocol item {k}: {exc}") from exc
        return jobs

    def _start_trial(self, start_end: int | None) -> None:
        item = self.item
        assert item is not None  # to_start: an item is next
        adaptive = self._check_adaptive([self.machine.next_index]).get(self.machine.next_index)
        try:
            self.trials.start(item, self.task, start_end, adaptive=adaptive, lsl=self.lsl)
        except store_link.SessionEnded as exc:
            self._follow_status(exc.status)
            raise SessionError(str(exc)) from exc
        self.machine.trial_started()

    def _end_trial(self, status: str, reason: str | None = None) -> None:
        """Stop the running trial (SessionTrials.end) and record how it ended (its state is the caller's)."""
        ended = self.trials.end(status, reason, self.machine.lost_since)
        if ended is None:
            return
        self.last_trial = ended
        self.machine.trial_ended(ended["id"], ended["status"])
        self.store.write("checkpoint", self._checkpoint)

    def _stop_running(self, end: TrialEnd) -> None:
        """End the running trial as the machine decided: a completed one advances the protocol (and may end
        the session or start the rest), any other is re-run."""
        if end.status != TrialStatus.COMPLETED:
            self._end_trial(end.status, end.reason)
            self.machine.rerun()
            return
        self._end_trial(TrialStatus.COMPLETED)
        if self.machine.after_completed(time.monotonic()) == S.COMPLETED:
            self.store.write("session completed", lambda: self._checkpoint(SessionStatus.COMPLETED))
        self._prepare_item()

    def _watch(self) -> None:
        period = 1.0 / MONITOR_HZ
        while not self._stop.wait(period):
            try:
                with self.lock:
                    self._tick()
            except Exception:  # never let the monitor die silently
                log.exception("session %s monitor", self.id)

    def _tick(self) -> None:
        """One monitor tick: record the running trial and apply the machine's verdict on it; poll the start
        pose; let the rest run out."""
        trial, now = self.trial, time.monotonic()
        if self.state == S.RUNNING and trial is not None:
            self.trials.sample()
            facts = TrialFacts(done=trial.done, failed=trial.failed, store_full=trial.store_full, age=trial.age())
            end = self.machine.watch(
                facts,
                now,
                max_trial_s=self.settings.max_trial_s,
                grace_s=self.settings.reconnect_grace_s,
                connected=self.pointer_owner is not None,
            )
            if end is not None and end.page_gone:
                self._end_lost(end)
            elif end is not None:
                if end.reason == SERVO_DIED:
                    log.error("session %s: the servo process of trial %s died", self.id, trial.writer.trial_id)
                self._stop_running(end)
        elif self.state == S.TO_START:
            self._start_if_ready()
        else:
            self.machine.tick(now)

    # ---------------------------------------------------------------- the store's word
    def follow_store(self, status: str | None, trial_id: int | None = None) -> None:
        """Act on what the store says: a session it ended (aborted, revoked or completed, maybe at another
        station) ends here too, a running trial with it; trial `trial_id`, whose lease the store no longer
        gives this station, stops recording here."""
        with self.lock:
            if status is not None:
                self._follow_status(status)
            trial, writer = self.trial, self.trial_writer
            if trial_id is not None and trial is not None and writer is not None and writer.trial_id == trial_id:
                if not trial.done:
                    log.warning("session %s: the store no longer gives trial %s to this station", self.id, trial_id)
                    self._stop_running(TrialEnd(TrialStatus.INTERRUPTED, LEASE_LOST))

    def _follow_status(self, status: str) -> None:
        if not self.machine.follows(status):
            return
        log.info("session %s is %s in the store: ending it here", self.id, status)
        if self.state == S.RUNNING:
            self._end_trial(TrialStatus.ABORTED, ENDED_ELSEWHERE[status])
        self.machine.end_as(status)

    # ---------------------------------------------------------------- the subject's page
    def pointer_connected(self, owner: object) -> int:
        """A (re)connection of the subject's page: it owns the input from now on; returns its epoch.  Back
        within the grace of an abrupt loss, the running trial goes on (the loss is kept in its record)."""
        with self.lock:
            self.pointer_owner = owner
            self.touch()
            back = self.machine.page_back(time.monotonic())
            if back is not None and back.in_trial and self.trial is not None:
                self.trials.outages.append(
                    {"t": round(self.trial.age() - back.lost_s, 3), "duration": round(back.lost_s, 3)}
                )
            elif back is not None and back.ended_trial is not None:  # that loss ended it: now its length is known
                self._note_lost(back.ended_trial, back.lost_s)
            return self.hand.new_epoch()

    def _note_lost(self, trial_id: int, lost: float) -> None:
        reason = f"connection to the subject's page lost for {lost:.1f} s (grace {self.settings.reconnect_grace_s:g} s)"
        self.store.write(f"end reason of trial {trial_id}", lambda: store_link.end_note(self.db, trial_id, reason))
        if self.last_trial and self.last_trial.get("id") == trial_id:
            self.last_trial = {**self.last_trial, "reason": reason}

    def pointer_lost(self, owner: object, closed: bool = True) -> None:
        """The subject's page went away.  Closed (reload, close, navigation: a clean close or its "bye"): an
        unfinished trial is interrupted now, to be re-run.  Lost abruptly (a network drop): the hand holds
        and the monitor ends the trial only if no new connection comes within the grace."""
        with self.lock:
            if owner is not self.pointer_owner:
                return
            self.pointer_owner = None
            self.touch()
            end = self.machine.page_lost(time.monotonic(), closed=closed, grace_s=self.settings.reconnect_grace_s)
            if end is not None:
                self._stop_running(end)

    def stale_frame(self, owner: object) -> None:
        """The owner's page had not taken the previous state frames: one more dropped (pointer_socket.py)."""
        if owner is self.pointer_owner and self.state == S.RUNNING:
            self.trials.stale_frames += 1

    def _end_lost(self, end: TrialEnd) -> None:
        """Monitor: end the running trial whose page has been gone for longer than the grace."""
        writer = self.trial_writer
        assert writer is not None and end.reason is not None
        self._end_trial(end.status, end.reason)
        self.machine.lost_ended(writer.trial_id)

    def close(self) -> None:
        self._stop.set()
        with self.lock:
            if self.state == S.RUNNING:
                self._stop_running(TrialEnd(TrialStatus.INTERRUPTED, "the server shut down"))
        if self._monitor.is_alive():
            self._monitor.join(2.0)
        if self.lsl is not None:
            self.lsl.close()
            self.lsl = None
        if self.view is not None:
            self.view.close()
            self.view = None
