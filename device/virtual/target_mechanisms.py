"""Human mechanisms of the target-reaching virtual subject (thesis §2.2.3.2; device/virtual/target_subject.py).

SubjectParams' last fields; off in the `easy` preset; per-event tables from the trial's `events` stream;
every reaction time log-normal around the subject's median with spread `event_spread`:
- momentum hit: on touching a helpful wall the hand keeps going along its reach for `momentum` × the
  reflex time before the correction (brief; novice: up to 30 % of the reflex, tens of milliseconds of the
  reach — about until the reflexes stop the hand, so not harder at 100 ms than a deliberate push's onset);
- leaning (prob. `lean_prob` per such hit): the subject then rests on the helpful wall as a stop, lightly
  (hand LEAN_DEPTH past it), for ~`lean_time`, before going back to the target (long, weak, unintentional);
- drift while holding (prob. `hold_drift_prob` per helpful hold): the hand creeps at `hold_drift_speed`
  into the helpful wall and is corrected a reaction time after the wall is felt (the hold restarts);
- probing touch (prob. `probe_prob` per not-helpful reach): the wall is felt, the hand backs off
  PROBE_BACK, then approaches gently and pushes (a short contact before the intentional one; intent +1:
  the subject is after the target throughout);
- slow build-up: the push lasts `push_build` × its easy duration; a pause (prob. `pause_prob`) holds the
  push still for ~`pause_time` part-way;
- aborted push (prob. `abort_prob`): part-way the subject gives up (intent −1 from that sample), backs off
  out of the wall, waits, and tries again with a gentle approach (intent +1 again).
`TargetMechanisms` is a mixin of TargetSubject: the attributes it declares are set by TargetSubject.
"""

from __future__ import annotations

import math
from typing import Any

from device.virtual.min_jerk_plan import MinJerkPlan

CORRECTION_TIME = 0.35  # s, corrective sub-movement after an overshoot
APPROACH_DEPTH = 0.4e-3  # m, a careful reach ends this far (hand) past a not-helpful wall: a gentle touch
LEAN_DEPTH = 0.5e-3  # m, a leaning hand rests this far past the helpful wall (≈ 0.1 N at K = 0.5 N/mm) …
LEAN_MOVE = 0.3  # s … reached in this time from where the momentum hit left it
PROBE_BACK = 1.0e-3  # m, a probing (or giving-up) hand backs off this far out of the wall …
BACK_TIME = 0.4  # s … in this time
INF = math.inf


class TargetMechanisms(MinJerkPlan):
    """The human mechanisms' events on top of the planned movements (see the module docstring)."""

    _key: Any
    targets: list[tuple[float, float]]
    normals: list[tuple[float, float]]
    wall_points: list[tuple[float, float]]
    _i: int
    _lean_t: list
    _pause_t: list
    _contact_t: list
    _hes: float
    _target_xy: tuple[float, float]
    _drift_watch: bool
    _settled: bool
    _wait_at: float
    _push_at: float
    _push_end: float
    _pause_start: float
    _resume_at: float
    _abort_t: float
    _retry_at: float
    pushing: bool
    frozen: bool
    intent: int

    def _wall_depth(self, x: float, y: float) -> tuple[float, float, float]:
        """(depth past the active wall, its normal x, y) of a point (normal into the forbidden side)."""
        k = self._key[1]
        (wx, wy), (nx, ny) = self.wall_points[k], self.normals[k]
        return (x - wx) * nx + (y - wy) * ny, nx, ny

    def _on_helpful_wall(self, t: float, reflex: float, lean: bool) -> None:
        """The helpful wall is felt: the hand keeps going (momentum × reflex), optionally leans on the wall
        for a while, then moves back to the target."""
        tx, ty = self.targets[self._key[1]]
        ahead = self._current(t + self.params.momentum * reflex)
        here = self._current(t)
        self._replan(t, *here)
        self._move_to(t, *ahead, reflex)
        t1 = t + reflex
        if lean:
            d, nx, ny = self._wall_depth(*ahead)
            lx, ly = ahead[0] - (d - LEAN_DEPTH) * nx, ahead[1] - (d - LEAN_DEPTH) * ny
            self._move_to(t1, lx, ly, LEAN_MOVE)
            self._move_to(t1 + LEAN_MOVE, lx, ly, self._lean_t[self._i])
            t1 += LEAN_MOVE + self._lean_t[self._i]
        self._move_to(t1, tx, ty, CORRECTION_TIME)

    def _start_drift(self, t: float) -> None:
        here = self._current(t)
        d, nx, ny = self._wall_depth(*here)
        dist = -d + 1.0e-3  # to 1 mm (hand) past the wall
        self._replan(t, *here)
        self._move_to(t, here[0] + dist * nx, here[1] + dist * ny, dist / max(self.params.hold_drift_speed, 1e-4))
        self._drift_watch = True

    def _back_off(self, t0: float, wait: float) -> None:
        """From the end of the current plan: back out of the wall by PROBE_BACK, wait, approach gently
        (to APPROACH_DEPTH past the wall) and watch for the wall again."""
        x, y = self._moves[-1][4:6] if self._moves else self._pos
        d, nx, ny = self._wall_depth(x, y)
        out = d + PROBE_BACK
        self._move_to(t0, x - out * nx, y - out * ny, BACK_TIME)
        d2 = d - APPROACH_DEPTH
        self._move_to(t0 + BACK_TIME + wait, x - d2 * nx, y - d2 * ny, 0.6 * self.params.reach_time)
        self._wait_at = t0 + BACK_TIME + wait
        self._push_at = self._push_end = INF

    def _push_events(self, t: float) -> None:
        """Pause and give-up events inside a push (not once settled on the target)."""
        if t >= self._pause_start:
            self._pause_start = INF
            here = self._current(t)
            pause = self._pause_t[self._i]
            self._replan(t, *here)
            self._move_to(t, *here, pause)
            self._move_to(t + pause, *self._target_xy, max(self._push_end - t, CORRECTION_TIME))
            self._push_end = t + pause + max(self._push_end - t, CORRECTION_TIME)
            self.pushing, self.frozen = False, True
            self._resume_at = t + pause
        if t >= self._resume_at:
            self._resume_at = INF
            self.pushing, self.frozen = True, False
        if t >= self._abort_t and not self._settled:
            self._abort_t = self._pause_start = self._resume_at = INF
            self.pushing, self.frozen = False, False
            self.intent = -1
            here = self._current(t)
            react = self._contact_t[self._i]
            self._replan(t, *here)
            self._move_to(t, *here, react)
            self._back_off(t + react, 2.0 * self._hes)
            self._retry_at = self._wait_at
        if t >= self._retry_at:  # trying again: intent +1, gentle approach, push
            self._retry_at = INF
            self.intent = 1
