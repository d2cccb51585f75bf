"""Minimal local stand-in for device/constraints.py (another stage), used only while that module has not
landed; the real one is always preferred (see cohort.py).  Contract: docs/contracts.md.  Remove once it
exists."""
from __future__ import annotations

import math
from dataclasses import dataclass

@dataclass
class ConstraintOutput:
    fx: float
    fy: float
    qx: float
    qy: float
    penetration: float
    element: int


class GuidanceConstraint:
    """Tube of radius r around a Polyline, Eq. 2.16–2.18."""

    def __init__(self, path, r: float, K: float, D: float):
        self.path, self.r, self.K, self.D = path, r, K, D

    def force(self, x, y, vx, vy) -> ConstraintOutput:
        qx, qy, _, d = self.path.closest(x, y)
        if d <= self.r:
            return ConstraintOutput(0.0, 0.0, qx, qy, 0.0, -1)
        px, py = (x - qx) / d, (y - qy) / d
        ex, ey = x - qx - self.r * px, y - qy - self.r * py
        return ConstraintOutput(-self.K * ex - self.D * vx, -self.K * ey - self.D * vy, qx, qy, d - self.r, -1)


class RegionalConstraint:
    """Forbidden half-planes behind walls, only `active` enforced, Eq. 2.19."""

    def __init__(self, walls, K: float, D: float):
        self.walls, self.K, self.D, self.active = walls, K, D, -1

    def force(self, x, y, vx, vy) -> ConstraintOutput:
        if self.active < 0:
            return ConstraintOutput(0.0, 0.0, x, y, 0.0, -1)
        w = self.walls[self.active]
        d = w.depth(x, y)
        qx, qy = w.project(x, y)
        if d <= 0.0:
            return ConstraintOutput(0.0, 0.0, qx, qy, 0.0, self.active)
        return ConstraintOutput(-self.K * (x - qx) - self.D * vx, -self.K * (y - qy) - self.D * vy, qx, qy, d,
                                self.active)
