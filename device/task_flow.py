"""The protocol flow inside a trial (thesis §2.2.3.2), the same for mouse and virtual trials.

Pure state machines driven by the servo loop once per sample: `update(t, x, y)` with the simulated time
and the tip position; they expose `phase` (an int code, recorded in the `phase` channel), `element`
(recorded in the `element` channel), `enforce` (False: the loop applies no constraint force) and `done`.

* PathFlow:   START (bring the pointer to the chosen start end; no force) → FOLLOW (guidance constraint
  enforced) → DONE when the tip is within `end_tol` of the opposite end.  `element` = index of the nearest
  obstacle whose centre is within obstacle_radius + element_range of the tip, else −1.
* TargetFlow: CENTRE (go to the centre; no wall) → REACH (target k active, its wall active) → HOLD (tip
  within `hold_tol` (default DEFAULT_TARGET_TOL) of the target for `hold_time` s; leaving the tolerance
  returns to REACH and restarts the clock) → RETURN (wall k stays active until the tip is back within `tol`
  (default DEFAULT_TOL) of the centre) → REACH k+1 … → DONE after the last target.  The hold tolerance is
  tighter than the "reached a point" tolerance: a target behind a not-helpful wall sits about a millimetre
  inside it (thesis: 0.75 mm mean peak penetration), so being "on the target" means stopping accurately.
  `element` = `active_target` (−1 in CENTRE and DONE); the constraint's `active` wall is set to it.

Work per sample is O(1) (PathFlow: O(number of obstacles), a handful).  Both accept the task objects of
device/tasks/ or plain arrays.
"""

from __future__ import annotations

import math

import numpy as np

from device.contract import Phase

# the phase codes of device/contract.py Phase, as plain ints (compared once per servo sample)
NONE, START, FOLLOW, CENTRE, REACH, HOLD, RETURN, DONE = (int(p) for p in Phase)

PHASE_LABELS = {int(p): p.label for p in Phase}

DEFAULT_TOL = 0.003  # m: "the tip reached a point" (path start/end, the target task's centre)
DEFAULT_TARGET_TOL = 0.0012  # m: "the tip is on the target" (reach/hold of a target-reaching task)
DEFAULT_ELEMENT_RANGE = 0.010  # m beyond the obstacle radius within which an obstacle is "the element"
DEFAULT_HOLD_TIME = 3.0  # s on the target (thesis: ~3 s)


def _pair(p) -> tuple[float, float]:
    return float(p[0]), float(p[1])


class PathFlow:
    """START → FOLLOW → DONE.  start_end: 0 (first path point), 1 (last) or None (whichever end the tip
    reaches first is the start)."""

    def __init__(
        self,
        task=None,
        *,
        points=None,
        obstacles=None,
        obstacle_radius: float | None = None,
        start_end: int | None = 0,
        tol: float = DEFAULT_TOL,
        end_tol: float | None = None,
        element_range: float = DEFAULT_ELEMENT_RANGE,
    ):
        if task is not None:
            points = task.path.points
            obstacles = task.obstacles if obstacles is None else obstacles
            obstacle_radius = task.obstacle_radius if obstacle_radius is None else obstacle_radius
        if points is None:
            raise ValueError("points: a path task or the path's points are required")
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[0] < 2 or pts.shape[1] < 2:
            raise ValueError("points: need an (M ≥ 2, 2) array of path points")
        if start_end not in (0, 1, None):
            raise ValueError("start_end: must be 0 (first point), 1 (last point) or None (either)")
        self.ends = (_pair(pts[0]), _pair(pts[-1]))
        obs = np.zeros((0, 2)) if obstacles is None else np.asarray(obstacles, dtype=float).reshape(-1, 2)
        self._obstacles = [(float(a), float(b)) for a, b in obs]
        self._reach2 = (float(obstacle_radius or 0.0) + element_range) ** 2
        self.start_end = start_end
        self._tol2 = tol * tol
        self._end_tol2 = (tol if end_tol is None else end_tol) ** 2
        self.phase = START
        self.enforce = False
        self.done = False
        self.element = -1
        self.active_target = -1  # a path has no targets
        self.hold_time = 0.0  # nor holds
        self.t_follow: float | None = None
        self.t_done: float | None = None

    def nearest_obstacle(self, x: float, y: float) -> int:
        best, best_d2 = -1, self._reach2
        for i, (cx, cy) in enumerate(self._obstacles):
            d2 = (x - cx) ** 2 + (y - cy) ** 2
            if d2 <= best_d2:
                best, best_d2 = i, d2
        return best

    def update(self, t: float, x: float, y: float) -> None:
        if self._obstacles:
            self.element = self.nearest_obstacle(x, y)
        if self.phase == START:
            for end in (0, 1) if self.start_end is None else (self.start_end,):
                ex, ey = self.ends[end]
                if (x - ex) ** 2 + (y - ey) ** 2 <= self._tol2:
                    self.start_end = end
                    self.phase, self.enforce, self.t_follow = FOLLOW, True, t
                    break
        elif self.phase == FOLLOW:
            ex, ey = self.ends[1 - self.start_end]  # type: ignore[operator]  # FOLLOW: start_end is set
            if (x - ex) ** 2 + (y - ey) ** 2 <= self._end_tol2:
                self.phase, self.enforce, self.done, self.t_done = DONE, False, True, t


class TargetFlow:
    """CENTRE → (REACH → HOLD → RETURN) per target → DONE; sets `constraint.active` to the active wall."""

    def __init__(
        self,
        task=None,
        constraint=None,
        *,
        centre=None,
        targets=None,
        tol: float = DEFAULT_TOL,
        hold_tol: float | None = DEFAULT_TARGET_TOL,
        hold_time: float = DEFAULT_HOLD_TIME,
        order=None,
    ):
        if task is not None:
            centre = task.centre if centre is None else centre
            targets = task.targets if targets is None else targets
        if centre is None or targets is None:
            raise ValueError("targets: a target task or the centre and targets are required")
        tg = np.asarray(targets, dtype=float).reshape(-1, 2)
        if len(tg) == 0:
            raise ValueError("targets: need at least one target")
        if not hold_time >= 0 or not math.isfinite(hold_time):
            raise ValueError("hold_time: must be a finite number ≥ 0 s")
        self.centre = _pair(centre)
        self.targets = [_pair(p) for p in tg]
        self.order = list(range(len(tg))) if order is None else [int(i) for i in order]
        if sorted(self.order) != list(range(len(tg))):
            raise ValueError("order: must be a permutation of the target indices")
        self.constraint = constraint
        self._tol2 = tol * tol
        hold_tol = DEFAULT_TARGET_TOL if hold_tol is None else float(hold_tol)
        if not hold_tol > 0 or not math.isfinite(hold_tol):
            raise ValueError("hold_tol: must be a finite distance > 0 m")
        self._hold_tol2 = hold_tol * hold_tol
        self.hold_time = float(hold_time)
        self.phase = CENTRE
        self.enforce = True
        self.done = False
        self._i = -1  # position in self.order
        self.active_target = -1
        self.element = -1
        self._hold_since = 0.0
        self.reached: list[float] = []  # sim time each hold completed
        self._set_active(-1)

    def _set_active(self, k: int) -> None:
        self.active_target = self.element = k
        if self.constraint is not None:  # a RegionalConstraint (or anything with `active`)
            self.constraint.active = k

    def _near(self, x, y, p, tol2) -> bool:
        return (x - p[0]) ** 2 + (y - p[1]) ** 2 <= tol2

    def _next(self) -> None:
        self._i += 1
        if self._i >= len(self.order):
            self._set_active(-1)
            self.phase, self.done = DONE, True
        else:
            self._set_active(self.order[self._i])
            self.phase = REACH

    def update(self, t: float, x: float, y: float) -> None:
        ph = self.phase
        if ph == CENTRE or ph == RETURN:
            if self._near(x, y, self.centre, self._tol2):
                self._next()
        elif ph == REACH:
            if self._near(x, y, self.targets[self.active_target], self._hold_tol2):
                self.phase, self._hold_since = HOLD, t
        elif ph == HOLD:
            if not self._near(x, y, self.targets[self.active_target], self._hold_tol2):
                self.phase = REACH
            elif t - self._hold_since >= self.hold_time:
                self.phase = RETURN
                self.reached.append(t)
