"""What starts and stops the trials of a live session (backend/runner/live_session.py drives it).

A trial takes a warm servo process from the pool, opens its row in the store with this station's lease,
places the hand on the start and hands the servo child its job (backend/runner/servo_job.py TrialJob); it
ends by stopping the child, which ends the row (or, should it have died, the row is ended here), writing the
server's share of the trial's input record and the reason an unfinished trial ended.  No session state here:
the session's machine (backend/runner/session_machine.py) decides when, SessionTrials does it.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from typing import Any

from backend.config import Settings
from backend.db.models import TrialStatus
from backend.db.sample_writer import TrialWriter
from backend.runner import device_link, gc_guard, lsl_link, store_link
from backend.runner.pointer_hand import PointerHand
from backend.runner.servo_job import Builder, TrialJob
from backend.runner.servo_process import ServoProcess, WarmPool
from backend.runner.session_machine import SessionError
from backend.runner.session_store import SessionStore
from backend.runner.trial_run import TrialRun
from device.workspace import Workspace

log = logging.getLogger("aclab.runner")


class SessionTrials:
    """The running trial of one session (at most one), its writer and what the server records of it."""

    def __init__(
        self,
        rec: store_link.SessionRecord,
        ws: Workspace,
        hand: PointerHand,
        store: SessionStore,
        *,
        settings: Settings,
        servo_pool: WarmPool,
        spill_dir: str | None,
    ):
        self.rec, self.ws, self.hand, self.store = rec, ws, hand, store
        self.settings, self.servo_pool, self.spill_dir = settings, servo_pool, spill_dir
        self.trial: TrialRun | None = None
        self.writer: TrialWriter | None = None
        self.outages: list[dict[str, Any]] = []  # connection losses of the running trial: trial time and length, s
        self.stale_frames = 0  # state frames of the running trial the page was too slow to take (dropped)
        self.history: deque[tuple[float, dict[str, Any]]] = deque(maxlen=3000)  # (t_wall, snapshot): strip chart
        self.input_gap_max = 0.0  # longest pointer silence at the server in this trial, s

    def sample(self) -> None:
        """Monitor: one point of the running trial for the console's strip chart, and its input gap."""
        trial = self.trial
        if trial is not None:
            self.history.append((time.time(), trial.snapshot()))
            self.input_gap_max = max(self.input_gap_max, min(self.hand.last_gap(), trial.age()))

    def _open(self, item: store_link.ProtocolItem, start_end: int | None) -> TrialWriter:
        """The trial's row (with this station's lease); SessionError when another trial holds the session
        (store_link.SessionEnded, for the session to follow, when the store ended the session)."""
        db = self.store.db
        try:
            return store_link.open_trial(
                db, self.rec, item, start_end, lease_owner=self.store.lease_owner, lease_s=self.settings.trial_lease_s
            )
        except store_link.LiveTrialConflict as exc:
            raise SessionError(str(exc)) from exc

    def start(
        self,
        item: store_link.ProtocolItem,
        task: Any,
        start_end: int | None,
        *,
        adaptive: dict[str, Any] | None,
        lsl: Any = None,
    ) -> None:
        """Start the trial of `item` (geometry `task`) from end `start_end`, with live recognition `adaptive`
        (adaptive_link.job_of), streamed by the session's LSL outlet `lsl`; returns once its loop runs."""
        servo = self.servo_pool.take()  # a warm servo process (the next spare warms after this trial)
        gc_guard.trial_starting()  # the one full collection happens before the trial's row
        try:
            writer = self._open(item, start_end)
        except BaseException:
            gc_guard.trial_ended()
            servo.stop()
            self.servo_pool.prime()
            raise
        trial = None
        try:
            self.hand.place(*device_link.start_point(task, start_end or 0))
            trial = TrialRun(servo, self._job(item, writer, start_end, adaptive), self.hand, writer)
            self.history.clear()
            self.input_gap_max = 0.0
            self.outages, self.stale_frames = [], 0
            if lsl is not None:  # ACLAB_LSL: this session's outlet streams the trial (lsl_outlet.py)
                lsl.follow(servo.stream, self._lsl_trial(writer.trial_id, item, adaptive is not None))
            trial.start()
            self.trial, self.writer = trial, writer
        except BaseException:
            self._abandon(trial, servo, writer)
            raise

    def _job(
        self, item: store_link.ProtocolItem, writer: TrialWriter, start_end: int | None, adaptive: dict[str, Any] | None
    ) -> TrialJob:
        return TrialJob(
            Builder.ADAPTIVE if adaptive is not None else Builder.TRIAL,
            self.ws,
            spec=item.spec,
            database=store_link.database_url(self.store.db),
            trial_id=writer.trial_id,
            start_end=start_end or 0,
            input_gap_s=self.settings.input_gap_s,
            hand_speed_max=self.settings.hand_speed_max,
            spill_dir=self.spill_dir,
            lsl=lsl_link.job(self.settings),
            adaptive=adaptive,
        )

    def _abandon(self, trial: TrialRun | None, servo: ServoProcess, writer: TrialWriter) -> None:
        """A trial whose row is open but that could not start: its row ends as aborted, with the reason."""
        if trial is not None:
            trial.stop(TrialStatus.ABORTED)
        else:
            servo.stop()
            writer.finish(TrialStatus.ABORTED)
        self.servo_pool.prime()
        store_link.end_note(self.store.db, writer.trial_id, "the trial could not start")
        self.trial, self.writer = None, None
        gc_guard.trial_ended()

    def end(self, status: str, reason: str | None, lost_since: float | None) -> dict[str, Any] | None:
        """Stop the running trial (None: none runs); the servo process ends its row (or we do, if it died);
        an unfinished trial keeps its samples and `reason`.  Returns its summary (the console's last trial):
        its status is "completed" if the flow finished before the stop arrived."""
        trial, writer = self.trial, self.writer
        self.trial, self.writer = None, None
        if trial is None or writer is None:
            return None
        res = trial.stop(status)
        gc_guard.trial_ended()
        self.servo_pool.prime()  # the next trial's servo process warms up now, not during this trial
        db, tid, status = self.store.db, writer.trial_id, res["status"]
        unfinished = status != TrialStatus.COMPLETED
        log.info(
            "session %s: trial %s ended %s%s", self.rec.id, tid, status, f" ({reason})" if unfinished and reason else ""
        )
        unended = trial.unended
        if unended:
            self.store.write(f"end trial {tid}", lambda: writer.finish(**unended))
        if unfinished and reason:
            self.store.write(f"end reason of trial {tid}", lambda: store_link.end_note(db, tid, reason))
        self._store_input_record(trial, tid, lost_since)
        return {
            "id": tid,
            "status": status,
            "n_samples": res["n_samples"],
            "figures": {k: float(v) for k, v in res["figures"].items() if isinstance(v, (int, float))},
            "write_error": trial.write_error,
            "reason": reason if unfinished else None,
            "quality": self._quality(tid),
        }

    def _store_input_record(self, trial: TrialRun, tid: int, lost_since: float | None) -> None:
        """The server's share of the trial's input record: reconnects, frames, connection losses, stale frames."""
        reconnects = self.hand.reconnects - trial.reconnects_at_start
        at_start = trial.frames_at_start
        frames = {k: n - at_start.get(k, 0) for k, n in self.hand.frames.items()}
        outages = list(self.outages)
        if lost_since is not None:  # the page still gone as the trial ends
            lost = time.monotonic() - lost_since
            outages.append({"t": round(trial.age() - lost, 3), "duration": round(lost, 3), "open": True})
        stale, db = self.stale_frames, self.store.db
        self.store.write(
            f"input record of trial {tid}",
            lambda: store_link.add_server_record(
                db, tid, reconnects=reconnects, frames=frames, outages=outages, stale_frames=stale
            ),
        )

    def _quality(self, trial_id: int) -> dict[str, Any] | None:
        try:
            return store_link.trial_quality(self.store.db, trial_id)
        except Exception:  # the store cannot be read now: the console shows the record once it can
            log.warning("session %s: quality record of trial %s not readable now", self.rec.id, trial_id)
            return None

    def _lsl_trial(self, trial_id: int, item: store_link.ProtocolItem, adaptive: bool) -> dict[str, Any]:
        return {"trial_id": trial_id, "task": item.name, "kind": item.kind, "position": item.position,
                "block": item.block, "adaptive": adaptive, "subject_code": self.rec.subject_code}  # fmt: skip
