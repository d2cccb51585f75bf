"""What a live session shows of itself: its position in the protocol, the subject's instructions, the
state the pages poll and the input quality of the running trial (backend/runner/live_session.py).

`SessionViews` is a mixin of LiveSession: it only reads the session's attributes (rec, next_index, state,
task, trial, trial_writer, hand, settings, ws …), never changes them, so the pages can call it from the
event loop without the lock.
"""

from __future__ import annotations

import time

from backend.runner import store_link
from backend.runner.projection import fit_camera
from device.contract import SessionState as S
from device.contract import TaskKind
from device.tasks import PathTask, TargetTask

INSTRUCTIONS = {
    TaskKind.PATH: (
        "Path-following. Your mouse holds the hand (grey ring); the tip (pink dot) is pulled toward it "
        "by a spring. Keep the tip inside the blue band along the path, as accurately as you can. Near "
        "the band's edge the tip is pulled back toward the path; push harder to leave the band (the "
        "orange line from tip to hand grows with the force). Go around the brown discs on either "
        "side, never through them. Time is not important. Click either end of the path to start "
        "there; the trial ends at the opposite end."
    ),
    TaskKind.TARGET: (
        "Target-reaching. Your mouse holds the hand (grey ring); the tip (pink dot) is pulled toward it "
        "by a spring. Move the tip onto the blue centre. A target turns green: reach it, stop on it "
        "as accurately as you can and wait about 3 s (the bar shows the hold), then return to the "
        "centre. A dark wall may stand before a target: the tip is pushed back at the wall; push "
        "harder to go through it. The task ends when every target is reached."
    ),
}


class SessionViews:
    """Read-only views of a LiveSession's state (mixin; see the module docstring)."""

    @property
    def item(self) -> store_link.ProtocolItem | None:
        items = self.rec.items
        return items[self.next_index] if self.next_index < len(items) else None

    def block_position(self) -> dict:
        """Task k of n within the current block (path-following or target-reaching) and overall."""
        item = self.item
        if item is None:
            return {"k": len(self.rec.items), "n": len(self.rec.items), "block": None, "index": self.next_index}
        same = [i for i, it in enumerate(self.rec.items) if it.kind == item.kind]
        return {
            "k": same.index(self.next_index) + 1,
            "n": len(same),
            "block": item.kind,
            "index": self.next_index,
            "total": len(self.rec.items),
        }

    def _first_of_block(self) -> bool:
        i = self.next_index
        return i == 0 or self.rec.items[i - 1].kind != self.rec.items[i].kind

    def live_input(self) -> dict:
        """Input quality of the running trial as the server sees it (the stored record comes from the
        servo process at the end): pointer samples/s over the last second, longest gap, reconnects."""
        trial = self.trial
        if trial is None:
            return {}
        gap = min(self.hand.last_gap(), trial.age())
        return {
            "rate_hz": self.hand.rate_hz(),
            "longest_gap_s": max(self.input_gap_max, gap),
            "gap_now_s": gap,
            "reconnects": self.hand.reconnects - trial.description["reconnects_at_start"],
            "gap_limit_s": self.settings.input_gap_s,
        }

    def snapshot(self) -> dict | None:
        trial = self.trial
        if trial is not None:
            return trial.snapshot()
        hx, hy = self.hand.position()
        return {"x": hx, "y": hy, "hx": hx, "hy": hy, "active_target": -1}

    def public_state(self) -> dict:
        """Read without the lock (plain attribute reads): safe to call from the event loop at 20–100 Hz."""
        item, tw = self.item, self.trial_writer
        d = {
            "session_id": self.id,
            "state": self.state,
            "progress": self.block_position(),
            "kind": item.kind if item else None,
            "task_name": item.name if item else None,
            "instructions": INSTRUCTIONS.get(item.kind) if item and self._first_of_block() else None,
            "rest_left": (
                max(0.0, self.rest_until - time.monotonic())
                if self.state == S.REST
                else self.rest_left
                if self.paused_from == S.REST and self.state == S.PAUSED
                else 0.0
            ),
            "rest_s": self.rest_s,
            "completed": len(self.completed),
            "interrupted": len(self.interrupted),
            "last_trial": self.last_trial,
            "trial_id": tw.trial_id if tw is not None else None,
            "block_order": self.rec.block_order,
            "block": item.block if item else None,
        }
        lost = self.lost_since
        d["page"] = {
            "connected": self.pointer_owner is not None,
            "lost_s": round(time.monotonic() - lost, 2) if lost is not None else None,
            "grace_s": self.settings.reconnect_grace_s,
        }
        pose = self.start_pose()
        if pose is not None:
            d["start"] = [float(v) for v in pose]
        if self.start_error:
            d["start_error"] = self.start_error
        task = self.task
        if isinstance(task, PathTask):
            pts = task.path.points
            d["ends"] = [[float(pts[0][0]), float(pts[0][1])], [float(pts[-1][0]), float(pts[-1][1])]]
            d["start_end"] = self.start_end if self.state in (S.TO_START, S.RUNNING) else None
        if isinstance(task, TargetTask):
            d["centre"] = [float(v) for v in task.centre]
            d["targets"] = [[float(x), float(y)] for x, y in task.targets]
            d["walls"] = [[float(w.px), float(w.py), float(w.nx), float(w.ny)] for w in task.walls]
        return d

    def run_items(self) -> list[dict]:
        """The session's run of items for the console: protocol position, task, kind, block, live recognition."""
        return [
            {
                "position": it.position,
                "task_id": it.task_id,
                "name": it.name,
                "kind": it.kind,
                "block": it.block,
                "adaptive": bool(it.adaptive),
            }
            for it in self.rec.items
        ]

    def scene_info(self, aspect: float = 1.0) -> dict:
        """The workspace and the server's camera for a viewport `aspect` (the page re-derives it)."""
        return {"workspace": self.ws.to_dict(), "camera": fit_camera(self.ws, aspect).to_dict()}
