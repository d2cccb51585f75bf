"""A session running its protocol for one subject: the state machine of §3 (issue 4) and 1-tasks.md.

States: waiting (operator has not started) → instructions (before each trial; the block's instructions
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
What the session shows of itself (instructions, progress, the polled state, live input quality):
backend/runner/session_views.py; what it takes from the store and owes it (deferred writes, another station's
lease, the store's status): backend/runner/session_store.py.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque

from backend.analysis_error import AnalysisError
from backend.config import Settings
from backend.db.models import SessionStatus, TrialStatus
from backend.runner import adaptive_link, device_link, gc_guard, lsl_link, store_link
from backend.runner.deferred import DeferredWrites
from backend.runner.page_link import PageLink
from backend.runner.pointer_hand import PointerHand
from backend.runner.servo_job import Builder, TrialJob
from backend.runner.servo_process import WarmPool
from backend.runner.session_store import DISK_FULL, SessionError, SessionStore
from backend.runner.session_views import SessionViews
from backend.runner.trial_run import TrialRun
from device.contract import SessionState as S
from device.tasks import PathTask, build_task

log = logging.getLogger("aclab.runner")
DEFAULT_REST_S = 300.0  # s between the blocks (ACLAB_REST_S, backend/config.py, overrides it)
MONITOR_HZ = 50.0
FINISHED_GRACE_S = 5.0  # a completed/aborted session is released this long after its last use
FINISHED = (S.COMPLETED, S.ABORTED)
DEFAULT_SETTINGS = Settings.model_construct()  # field defaults, no environment (tests build sessions bare)


class LiveSession(PageLink, SessionViews, SessionStore):
    def __init__(
        self,
        db,
        rec: store_link.SessionRecord,
        view_factory=None,
        servo_pool: WarmPool | None = None,
        rest_s: float = DEFAULT_REST_S,
        lease_owner: str = "local",
        settings: Settings | None = None,
        deferred: DeferredWrites | None = None,
        spill_dir: str | None = None,
    ):
        self.db, self.rec = db, rec
        self.deferred = deferred if deferred is not None else DeferredWrites()  # the manager's: outlives us
        self.spill_dir = spill_dir
        self.settings = settings or DEFAULT_SETTINGS
        self.lease_owner = lease_owner
        self.last_touch = time.monotonic()
        self.servo_pool = servo_pool or WarmPool(device_link.warm_up)
        self.id = rec.id
        self.lock = threading.RLock()
        self.ws = store_link.load_workspace(db)
        cp = rec.checkpoint
        self.next_index = int(cp.get("next_index", 0))
        self.completed = list(cp.get("completed", []))
        self.interrupted = list(cp.get("interrupted", []))
        self.rest_s = float(cp.get("rest_s", rest_s))
        if rec.status == TrialStatus.COMPLETED or self.next_index >= len(rec.items):
            self.state = S.COMPLETED
        elif rec.status in (S.ABORTED, S.REVOKED):
            self.state = S(rec.status)  # a revoked session's link no longer works: nothing more runs
        elif rec.status == TrialStatus.RUNNING:
            self.state = S.INSTRUCTIONS  # resumed after a restart, at the first unfinished trial
        else:
            self.state = S.WAITING
        self.paused_from: str | None = None
        self.rest_until = 0.0
        self.rest_left = 0.0
        self.trial: TrialRun | None = None
        self.trial_writer = None
        self.last_trial: dict | None = rec.last_trial
        self.hand = PointerHand(self.ws)
        self.pointer_owner: object | None = None  # the one websocket whose input drives the hand
        self.lost_since: float | None = None  # monotonic time the owner's connection was lost (abruptly)
        self.lost_trial: int | None = None  # the trial that loss ended (its note gets the full length later)
        self.outages: list[dict] = []  # connection losses of the running trial: trial time and length, s
        self.stale_frames = 0  # state frames of the running trial the page was too slow to take (dropped)
        self.start_end: int | None = None  # the path end chosen for the next trial (to_start)
        self.to_start_since = 0.0
        self.start_error: str | None = None  # why the last trial could not start (shown to the subject)
        self.history: deque = deque(maxlen=3000)  # (t_wall, snapshot) for the console's strip chart
        self.input_gap_max = 0.0  # longest pointer silence at the server in this trial, s
        self.task = None
        self.view = None
        self._view_factory = view_factory
        self.lsl = None  # ACLAB_LSL: the session's outlet (lsl_outlet.py), made with the view
        self.active = False  # holds its task view (a viser server: threads, a port) and its monitor thread
        self._stop = threading.Event()
        self._monitor = threading.Thread(target=self._watch, name=f"aclab-session-{self.id}", daemon=True)
        if not self.finished and self.state not in (S.WAITING, S.REVOKED):  # resumed after a restart
            self._activate()
        self._prepare_item()

    # ---------------------------------------------------------------- life time (manager.py releases)
    @property
    def finished(self) -> bool:
        return self.state in FINISHED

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

    # ---------------------------------------------------------------- helpers
    def _checkpoint(self, status: str | None = None) -> None:
        store_link.save_checkpoint(
            self.db,
            self.id,
            {
                "next_index": self.next_index,
                "completed": self.completed,
                "interrupted": self.interrupted,
                "rest_s": self.rest_s,
            },
            status,
        )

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
                self.rest_s = float(rest_s)
            if self.state != S.WAITING:
                raise SessionError(f"cannot start: the session is {self.state}")
            self._check_not_started_elsewhere()
            self._check_adaptive(range(self.next_index, len(self.rec.items)))
            self._checkpoint(SessionStatus.RUNNING)  # the store first: a refused write changes nothing here
            self._activate()
            self._prepare_item()  # shows the item in the new view
            self.state = S.INSTRUCTIONS

    def pause(self) -> None:
        with self.lock:
            if self.state in (S.WAITING, S.PAUSED, S.COMPLETED, S.ABORTED, S.REVOKED):
                raise SessionError(f"cannot pause: the session is {self.state}")
            if self.state != S.RUNNING:
                self._check_here()
            if self.state == S.RUNNING:
                self._end_trial(TrialStatus.ABORTED, "paused by the operator")
                self.paused_from = S.INSTRUCTIONS
            else:
                self.paused_from = self.state
                if self.state == S.REST:
                    self.rest_left = max(0.0, self.rest_until - time.monotonic())
            self.state = S.PAUSED
        self._raise_if_deferred()

    def resume(self) -> None:
        with self.lock:
            if self.state != S.PAUSED:
                raise SessionError(f"cannot resume: the session is {self.state}")
            self._check_here()
            self.state = self.paused_from or S.INSTRUCTIONS
            self.to_start_since = time.monotonic()  # to_start again: a pointer sample from now on
            if self.state == S.REST:
                self.rest_until = time.monotonic() + self.rest_left

    def abort(self) -> None:
        with self.lock:
            if self.state in (S.COMPLETED, S.ABORTED, S.REVOKED):
                raise SessionError(f"cannot abort: the session is {self.state}")
            if self.state == S.RUNNING:
                self._end_trial(TrialStatus.ABORTED, "the operator aborted the session")
            self.state = S.ABORTED
            # the status only: a station not running the session must not write its stale checkpoint
            self._store("abort the session", lambda: store_link.end_session(self.db, self.id, SessionStatus.ABORTED))
        self._raise_if_deferred()

    def skip_rest(self) -> None:
        with self.lock:
            if self.state != S.REST and not (self.state == S.PAUSED and self.paused_from == S.REST):
                raise SessionError(f"cannot skip the rest: the session is {self.state}")
            self.state = S.INSTRUCTIONS

    # ---------------------------------------------------------------- subject actions
    def begin(self) -> None:
        with self.lock:
            if self.state != S.INSTRUCTIONS:
                raise SessionError(f"cannot begin: the session is {self.state}")
            self.start_error = None
            self._check_here()
            if isinstance(self.task, PathTask):
                self.state = S.CHOOSE_START
            else:
                self._to_start(None)

    def choose_start(self, end: int) -> None:
        with self.lock:
            if self.state != S.CHOOSE_START:
                raise SessionError(f"cannot choose a start: the session is {self.state}")
            if end not in (0, 1):
                raise ValueError("end: must be 0 (first end of the path) or 1 (last end)")
            self._to_start(end)

    def _to_start(self, start_end: int | None) -> None:
        """Wait for the hand at the start pose (to_start); the trial starts at once if it is there already."""
        self._check_adaptive([self.next_index])  # a missing model is refused now (409), not after the wait
        self.start_end, self.to_start_since, self.state = start_end, time.monotonic(), S.TO_START
        if self.view is not None and isinstance(self.task, PathTask):
            self.view.show_path_task(self.task, chosen_start=start_end)  # the chosen end green, the other red
        self._start_if_ready()

    def start_pose(self) -> tuple[float, float, float] | None:
        """(x, y, tolerance) of the start pose the next trial waits for, m (None outside to_start)."""
        if self.state != S.TO_START or self.task is None:
            return None
        return (*device_link.start_point(self.task, self.start_end or 0), device_link.start_tolerance(self.task))

    def _start_if_ready(self) -> None:
        """Start the trial once the subject's pointer (a sample since to_start began) is within the start
        tolerance; with no subject page connected at all, the hand is placed on the start at once."""
        x, y, tol = self.start_pose()
        if self.pointer_owner is not None:
            p = self.hand.latest_since(self.to_start_since)
            if p is None or math.hypot(p[0] - x, p[1] - y) > tol:
                return
        try:
            self._start_trial(self.start_end)
        except Exception as exc:  # back to the instructions, said (never retried 50 times a second)
            known = isinstance(exc, SessionError)  # e.g. another server's live trial in this session
            if self.state == S.TO_START:  # (a session the store ended meanwhile keeps the store's state)
                self.state = S.INSTRUCTIONS
            self.start_error = str(exc) if known else "the trial could not start; please tell the operator"
            if threading.current_thread() is not self._monitor:
                raise
            if not known:
                log.exception("session %s: the trial could not start", self.id)

    # ---------------------------------------------------------------- trials
    def _check_adaptive(self, positions) -> dict[int, dict]:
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
        adaptive = self._check_adaptive([self.next_index]).get(self.next_index)
        servo = self.servo_pool.take()  # a warm servo process (the next spare warms after this trial)
        gc_guard.trial_starting()  # the one full collection happens before the trial's row
        try:
            writer = store_link.open_trial(
                self.db, self.rec, item, start_end, self.lease_owner, self.settings.trial_lease_s
            )
        except BaseException as exc:
            gc_guard.trial_ended()
            servo.stop()
            self.servo_pool.prime()
            if isinstance(exc, store_link.LiveTrialConflict):
                raise SessionError(str(exc)) from exc
            if isinstance(exc, store_link.SessionEnded):
                self._follow_status(exc.status)
                raise SessionError(str(exc)) from exc
            raise
        trial = None
        try:
            self.hand.place(*device_link.start_point(self.task, start_end or 0))
            job = TrialJob(
                Builder.ADAPTIVE if adaptive is not None else Builder.TRIAL,
                self.ws,
                spec=item.spec,
                database=store_link.database_url(self.db),
                trial_id=writer.trial_id,
                start_end=start_end or 0,
                input_gap_s=self.settings.input_gap_s,
                hand_speed_max=self.settings.hand_speed_max,
                spill_dir=self.spill_dir,
                lsl=lsl_link.job(self.settings),
                adaptive=adaptive,
            )
            trial = TrialRun(servo, job, self.hand, writer)
            self.history.clear()
            self.input_gap_max = 0.0
            self.outages, self.stale_frames, self.lost_since, self.lost_trial = [], 0, None, None
            if self.lsl is not None:  # ACLAB_LSL: this session's outlet streams the trial (lsl_outlet.py)
                self.lsl.follow(servo.stream, self._lsl_trial(writer.trial_id, item, adaptive is not None))
            trial.start()
            self.trial, self.trial_writer = trial, writer
            self.state = S.RUNNING
        except BaseException:
            if trial is not None:
                trial.stop(TrialStatus.ABORTED)
            else:
                servo.stop()
                writer.finish(TrialStatus.ABORTED)
            self.servo_pool.prime()
            store_link.end_note(self.db, writer.trial_id, "the trial could not start")
            self.trial, self.trial_writer = None, None
            gc_guard.trial_ended()
            raise

    def _end_trial(self, status: str, reason: str | None = None) -> None:
        """Stop the running trial; the servo process ends its row (or we do, if it died); an unfinished
        trial keeps its samples and `reason`."""
        trial, writer = self.trial, self.trial_writer
        self.trial, self.trial_writer = None, None
        if trial is None:
            return
        res = trial.stop(status)
        gc_guard.trial_ended()
        self.servo_pool.prime()  # the next trial's servo process warms up now, not during this trial
        status = res["status"]  # "completed" if the flow finished before the stop arrived
        log.info(
            "session %s: trial %s ended %s%s",
            self.id,
            writer.trial_id,
            status,
            f" ({reason})" if status != TrialStatus.COMPLETED and reason else "",
        )
        tid = writer.trial_id
        if trial.unended:
            self._store(f"end trial {tid}", lambda: writer.finish(**trial.unended))
        if status != TrialStatus.COMPLETED and reason:
            self._store(f"end reason of trial {tid}", lambda: store_link.end_note(self.db, tid, reason))
        reconnects = self.hand.reconnects - trial.reconnects_at_start
        at_start = trial.frames_at_start
        frames = {k: n - at_start.get(k, 0) for k, n in self.hand.frames.items()}
        outages = list(self.outages)
        if self.lost_since is not None:  # still gone as the trial ends
            lost = time.monotonic() - self.lost_since
            outages.append({"t": round(trial.age() - lost, 3), "duration": round(lost, 3), "open": True})
        stale = self.stale_frames
        self._store(
            f"input record of trial {tid}",
            lambda: store_link.add_server_record(
                self.db, tid, reconnects=reconnects, frames=frames, outages=outages, stale_frames=stale
            ),
        )
        self.last_trial = {
            "id": tid,
            "status": status,
            "n_samples": res["n_samples"],
            "figures": {k: float(v) for k, v in res["figures"].items() if isinstance(v, (int, float))},
            "write_error": trial.write_error,
            "reason": reason if status != TrialStatus.COMPLETED else None,
            "quality": self._quality(tid),
        }
        if status == TrialStatus.COMPLETED:
            self.completed.append(tid)
            self.next_index += 1
        else:
            self.interrupted.append(tid)
        self._store("checkpoint", self._checkpoint)

    def _quality(self, trial_id: int) -> dict | None:
        try:
            return store_link.trial_quality(self.db, trial_id)
        except Exception:  # the store cannot be read now: the console shows the record once it can
            log.warning("session %s: quality record of trial %s not readable now", self.id, trial_id)
            return None

    def _trial_finished(self) -> None:
        self._end_trial(TrialStatus.COMPLETED)
        if self.next_index >= len(self.rec.items):
            self.state = S.COMPLETED
            self._store("session completed", lambda: self._checkpoint(SessionStatus.COMPLETED))
        elif self.rec.items[self.next_index].kind != self.rec.items[self.next_index - 1].kind:
            self.state = S.REST
            self.rest_until = time.monotonic() + self.rest_s
        else:
            self.state = S.INSTRUCTIONS
        self._prepare_item()

    def _watch(self) -> None:
        period = 1.0 / MONITOR_HZ
        while not self._stop.wait(period):
            try:
                with self.lock:
                    trial = self.trial
                    if self.state == S.RUNNING and trial is not None:
                        self.history.append((time.time(), trial.snapshot()))
                        self.input_gap_max = max(self.input_gap_max, min(self.hand.last_gap(), trial.age()))
                        if trial.done:
                            self._trial_finished()
                        elif self.lost_too_long():  # its page gone for longer than the grace
                            self.end_lost()
                        elif trial.store_full:  # kept as far as it was stored; the reason says why
                            self._end_trial(TrialStatus.INTERRUPTED, DISK_FULL)
                            self.state = S.INSTRUCTIONS
                        elif trial.age() > self.settings.max_trial_s:  # ACLAB_MAX_TRIAL_S: kept, re-run
                            self._end_trial(TrialStatus.ABORTED, f"max trial length ({self.settings.max_trial_s:g} s)")
                            self.state = S.INSTRUCTIONS
                        elif trial.failed:  # its servo process died: kept, to be re-run
                            log.error(
                                "session %s: the servo process of trial %s died", self.id, self.trial_writer.trial_id
                            )
                            self._end_trial(TrialStatus.INTERRUPTED, "its servo process died")
                            self.state = S.INSTRUCTIONS
                    elif self.state == S.TO_START:
                        self._start_if_ready()
                    elif self.state == S.REST and time.monotonic() >= self.rest_until:
                        self.state = S.INSTRUCTIONS
            except Exception:  # never let the monitor die silently
                log.exception("session %s monitor", self.id)

    def _lsl_trial(self, trial_id: int, item, adaptive: bool) -> dict:
        return {"trial_id": trial_id, "task": item.name, "kind": item.kind, "position": item.position,
                "block": item.block, "adaptive": adaptive, "subject_code": self.rec.subject_code}  # fmt: skip

    def close(self) -> None:
        self._stop.set()
        with self.lock:
            if self.state == S.RUNNING:
                self._end_trial(TrialStatus.INTERRUPTED, "the server shut down")
                self.state = S.INSTRUCTIONS
        if self._monitor.is_alive():
            self._monitor.join(2.0)
        if self.lsl is not None:
            self.lsl.close()
            self.lsl = None
        if self.view is not None:
            self.view.close()
            self.view = None
