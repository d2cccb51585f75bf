"""What a live session shows of itself: its position in the protocol, the subject's instructions, the
state the pages poll and the input quality of the running trial (backend/runner/live_session.py).

Functions of a LiveSession that only read it (its machine's state and position, its task, trial, hand,
settings …), never change it, so the pages can call them from the event loop without the lock.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from backend.runner.projection import fit_camera
from device.contract import SessionState as S
from device.contract import TaskKind
from device.tasks import PathTask, TargetTask

if TYPE_CHECKING:
    from backend.runner.live_session import LiveSession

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


def block_position(live: LiveSession) -> dict[str, Any]:
    """Task k of n within the current block (path-following or target-reaching) and overall."""
    items, i, item = live.rec.items, live.machine.next_index, live.item
    if item is None:
        return {"k": len(items), "n": len(items), "block": None, "index": i}
    same = [j for j, it in enumerate(items) if it.kind == item.kind]
    return {"k": same.index(i) + 1, "n": len(same), "block": item.kind, "index": i, "total": len(items)}


def live_input(live: LiveSession) -> dict[str, Any]:
    """Input quality of the running trial as the server sees it (the stored record comes from the
    servo process at the end): pointer samples/s over the last second, longest gap, reconnects."""
    trial = live.trial
    if trial is None:
        return {}
    gap = min(live.hand.last_gap(), trial.age())
    return {
        "rate_hz": live.hand.rate_hz(),
        "longest_gap_s": max(live.trials.input_gap_max, gap),
        "gap_now_s": gap,
        "reconnects": live.hand.reconnects - trial.reconnects_at_start,
        "gap_limit_s": live.settings.input_gap_s,
    }


def snapshot(live: LiveSession) -> dict[str, Any]:
    trial = live.trial
    if trial is not None:
        return trial.snapshot()
    hx, hy = live.hand.position()
    return {"x": hx, "y": hy, "hx": hx, "hy": hy, "active_target": -1}


def public_state(live: LiveSession) -> dict[str, Any]:
    """Read without the lock (plain attribute reads): safe to call from the event loop at 20–100 Hz."""
    m, item, tw = live.machine, live.item, live.trial_writer
    d: dict[str, Any] = {
        "session_id": live.id,
        "state": m.state,
        "progress": block_position(live),
        "kind": item.kind if item else None,
        "task_name": item.name if item else None,
        "instructions": INSTRUCTIONS.get(item.kind) if item and m.first_of_block() else None,
        "rest_left": m.rest_remaining(time.monotonic()),
        "rest_s": m.rest_s,
        "completed": len(m.completed),
        "interrupted": len(m.interrupted),
        "last_trial": live.last_trial,
        "trial_id": tw.trial_id if tw is not None else None,
        "block_order": live.rec.block_order,
        "block": item.block if item else None,
    }
    lost = m.lost_since
    d["page"] = {
        "connected": live.pointer_owner is not None,
        "lost_s": round(time.monotonic() - lost, 2) if lost is not None else None,
        "grace_s": live.settings.reconnect_grace_s,
    }
    pose = live.start_pose()
    if pose is not None:
        d["start"] = [float(v) for v in pose]
    if live.start_error:
        d["start_error"] = live.start_error
    d.update(_geometry(live))
    return d


def _geometry(live: LiveSession) -> dict[str, Any]:
    """The current task's geometry for the pages: a path's ends (and the chosen one), or the targets."""
    task = live.task
    if isinstance(task, PathTask):
        pts = task.path.points
        chosen = live.machine.start_end if live.machine.state in (S.TO_START, S.RUNNING) else None
        return {"ends": [[float(p[0]), float(p[1])] for p in (pts[0], pts[-1])], "start_end": chosen}
    if isinstance(task, TargetTask):
        return {
            "centre": [float(v) for v in task.centre],
            "targets": [[float(x), float(y)] for x, y in task.targets],
            "walls": [[float(w.px), float(w.py), float(w.nx), float(w.ny)] for w in task.walls],
        }
    return {}


def run_items(live: LiveSession) -> list[dict[str, Any]]:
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
        for it in live.rec.items
    ]


def scene_info(live: LiveSession, aspect: float = 1.0) -> dict[str, Any]:
    """The workspace and the server's camera for a viewport `aspect` (the page re-derives it)."""
    return {"workspace": live.ws.to_dict(), "camera": fit_camera(live.ws, aspect).to_dict()}
