"""Local stand-ins used only while device/task_flow.py and device/constraints.py have not landed
(docs/contracts.md interfaces; device_link prefers the real modules).  Keep them minimal.

Path flow: START → FOLLOW (constraint on from the start point) → DONE when the tip is within REACH_TOL of
the opposite end.  Target flow: CENTRE (no constraint) → REACH (target k green, its wall active) → HOLD
(HOLD_S within REACH_TOL of the target; leaving resets the hold) → RETURN (to the centre) → next … → DONE.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

START, FOLLOW, CENTRE, REACH, HOLD, RETURN, DONE = 1, 2, 3, 4, 5, 6, 9
REACH_TOL = 0.003   # m
HOLD_S = 3.0        # s


class PathFlow:
    def __init__(self, task, start_end: int = 0, reach_tol: float = REACH_TOL):
        pts = task.path.points
        self.goal = tuple(float(v) for v in (pts[-1] if start_end == 0 else pts[0]))
        self.tol = reach_tol
        self.phase, self.element, self.enforce, self.done = START, -1, True, False
        self.active_target = -1

    def update(self, t: float, x: float, y: float) -> None:
        if self.done:
            return
        self.phase = FOLLOW
        if math.hypot(x - self.goal[0], y - self.goal[1]) <= self.tol:
            self.phase, self.done = DONE, True


class TargetFlow:
    def __init__(self, task, constraint=None, reach_tol: float = REACH_TOL, hold_s: float = HOLD_S):
        self.centre = tuple(float(v) for v in task.centre)
        self.targets = [tuple(float(v) for v in p) for p in task.targets]
        self.constraint = constraint
        self.tol, self.hold_s = reach_tol, hold_s
        self.phase, self.element, self.enforce, self.done = CENTRE, -1, False, False
        self.active_target = -1
        self._k, self._hold_t0 = 0, 0.0

    def _activate(self, k: int) -> None:
        self.active_target = self.element = k
        if self.constraint is not None:
            self.constraint.active = k

    def update(self, t: float, x: float, y: float) -> None:
        if self.done:
            return
        near = lambda p: math.hypot(x - p[0], y - p[1]) <= self.tol  # noqa: E731
        if self.phase == CENTRE and near(self.centre):
            self.phase, self.enforce = REACH, True
            self._activate(self._k)
        elif self.phase == REACH and near(self.targets[self._k]):
            self.phase, self._hold_t0 = HOLD, t
        elif self.phase == HOLD:
            if not near(self.targets[self._k]):
                self.phase = REACH
            elif t - self._hold_t0 >= self.hold_s:
                self.phase = RETURN
        elif self.phase == RETURN and near(self.centre):
            self._k += 1
            if self._k >= len(self.targets):
                self.phase, self.done, self.enforce = DONE, True, False
                self._activate(-1)
            else:
                self.phase = REACH
                self._activate(self._k)


@dataclass
class ConstraintOutput:
    fx: float
    fy: float
    qx: float
    qy: float
    penetration: float
    element: int


class GuidanceConstraint:
    """Eq. 2.16–2.18 (restoring): zero inside the tube, f = −K(x − x_eq − rπ) − Dẋ outside."""

    def __init__(self, path, r: float, K: float, D: float):
        self.path, self.r, self.K, self.D = path, float(r), float(K), float(D)

    def force(self, x, y, vx, vy) -> ConstraintOutput:
        qx, qy, _, d = self.path.closest(x, y)
        if d <= self.r or d == 0.0:
            return ConstraintOutput(0.0, 0.0, qx, qy, 0.0, -1)
        px, py = (x - qx) / d, (y - qy) / d
        pen = d - self.r
        return ConstraintOutput(-self.K * pen * px - self.D * vx, -self.K * pen * py - self.D * vy, qx, qy, pen, -1)


class RegionalConstraint:
    """Eq. 2.19: inside the active wall's forbidden half-plane f = −K(x − x_eq) − Dẋ, else zero."""

    def __init__(self, walls, K: float, D: float):
        self.walls, self.K, self.D, self.active = list(walls), float(K), float(D), -1

    def force(self, x, y, vx, vy) -> ConstraintOutput:
        if not 0 <= self.active < len(self.walls):
            return ConstraintOutput(0.0, 0.0, x, y, 0.0, -1)
        w = self.walls[self.active]
        depth = w.depth(x, y)
        qx, qy = w.project(x, y)
        if depth <= 0:
            return ConstraintOutput(0.0, 0.0, qx, qy, 0.0, self.active)
        return ConstraintOutput(-self.K * (x - qx) - self.D * vx, -self.K * (y - qy) - self.D * vy, qx, qy, depth,
                                self.active)
