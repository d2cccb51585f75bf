"""A queue of minimum-jerk movements (Flash & Hogan; device/virtual/motion.py min_jerk) for a virtual hand.

`MinJerkPlan` is a mixin of the target-reaching subject (device/virtual/target_subject.py): movements are
queued as (t0, duration, x0, y0, x1, y1), each starting where the previous one ends; `_current(t)` is the
planned hand position at t, `_replan` drops what is left and continues from a point.  A reach of
REF_REACH lasts the subject's `reach_time`, longer reaches last longer as √distance.
"""

from __future__ import annotations

import math

from device.virtual.motion import min_jerk
from device.virtual.params import SubjectParams

REF_REACH = 0.040  # m, reach distance at which a reach lasts `reach_time`


class MinJerkPlan:
    """Planned hand movements (see the module docstring); positions in m, times in s."""

    params: SubjectParams
    _moves: list[tuple[float, float, float, float, float, float]]  # t0, dur, x0, y0, x1, y1
    _pos: tuple[float, float]

    def _move_to(self, t0: float, x1: float, y1: float, duration: float) -> None:
        x0, y0 = self._moves[-1][4:6] if self._moves else self._pos
        self._moves.append((t0, duration, x0, y0, x1, y1))

    def _reach_duration(self, x0, y0, x1, y1, factor: float) -> float:
        dist = math.hypot(x1 - x0, y1 - y0)
        return max(0.25, factor * self.params.reach_time * math.sqrt(max(dist, 1e-4) / REF_REACH))

    def _current(self, t: float) -> tuple[float, float]:
        while len(self._moves) > 1 and t >= self._moves[1][0]:
            m = self._moves.pop(0)
            self._pos = (m[4], m[5])
        if not self._moves:
            return self._pos
        t0, dur, x0, y0, x1, y1 = self._moves[0]
        s = min_jerk((t - t0) / dur)
        return x0 + (x1 - x0) * s, y0 + (y1 - y0) * s

    def _replan(self, t: float, x: float, y: float) -> None:
        """Drop the remaining movements and continue from the current planned point (x, y)."""
        self._moves = []
        self._pos = (x, y)
