"""Active-constraint force laws: first-order spring-damper model (thesis §2.2.1.2.3, Eq. 2.1–2.5, 2.16–2.19).

Signs are restoring (the thesis writes "+"; what matters is that the force pushes back and |f| is the
recorded interaction force).  Positive K (attractive behaviour, Fig. 2.13); ẋ_eq = 0, f_τ = 0.

  * GuidanceConstraint — tube of radius r about a Polyline.  d = |x − x_eq|, π = (x − x_eq)/d:
        f = 0                              while d ≤ r
        f = −K (x − x_eq − r π) − D ẋ      outside (Eq. 2.16–2.18), penetration = d − r.
  * RegionalConstraint — forbidden half-planes behind Walls, only `active` enforced:
        f = 0                              on the safe side (depth ≤ 0)
        f = −K (x − x_eq) − D ẋ            inside, x_eq the projection on the wall (Eq. 2.19),
                                           penetration = depth.
  * NoConstraint — always zero.

`penetration` is signed (negative = clear of the constraint by that much), so "violating" is
penetration > 0 for both kinds.  A NaN/inf position or velocity gives zero force (and penetration 0,
x_eq = the last valid one): never a wild force.  Python floats only: called per sample from the 1 kHz loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:  # annotations only: device.geometry loads numba
    from device.geometry import Polyline, Wall


@dataclass(slots=True)
class ConstraintOutput:
    fx: float  # N, constraint force on the tip (task plane)
    fy: float
    qx: float  # m, x_eq: closest point of the constraint geometry
    qy: float
    penetration: float  # m, signed: > 0 when the constraint is violated
    element: int  # guidance: nearest obstacle (−1, set by the caller); regional: active wall (−1 none)


class Constraint(Protocol):
    """What the servo loop asks of a constraint, once per sample."""

    def force(self, x: float, y: float, vx: float, vy: float) -> ConstraintOutput:
        """The constraint force on the tip (Eq. 2.16–2.19).

        Parameters
        ----------
        x, y : float
            Tip position in the task plane, m.
        vx, vy : float
            Tip velocity (FOAW), m/s.

        Returns
        -------
        ConstraintOutput
            Force (N), signed penetration (m, > 0 violating) and the closest point x_eq.
        """
        ...


def _gain(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}: must be finite and ≥ 0, got {value!r}")
    return value


class NoConstraint:
    """Free motion: zero force, x_eq = the tip, penetration 0."""

    def force(self, x: float, y: float, vx: float, vy: float) -> ConstraintOutput:
        return ConstraintOutput(0.0, 0.0, x, y, 0.0, -1)


class GuidanceConstraint:
    """Tube of radius r (m) around `path`; K in N/m, D in N·s/m (Eq. 2.16–2.18)."""

    def __init__(self, path: Polyline, r: float, K: float, D: float):
        self.path = path
        self.r, self.K, self.D = _gain("r", r), _gain("K", K), _gain("D", D)
        self.element = -1
        self._q = (float(path.points[0, 0]), float(path.points[0, 1]))

    def force(self, x: float, y: float, vx: float, vy: float) -> ConstraintOutput:
        if not math.isfinite(x + y + vx + vy):  # NaN/inf propagate through the sum
            return ConstraintOutput(0.0, 0.0, self._q[0], self._q[1], 0.0, self.element)
        qx, qy, _, d = self.path.closest(x, y)
        self._q = (qx, qy)
        pen = d - self.r
        if pen <= 0.0:
            return ConstraintOutput(0.0, 0.0, qx, qy, pen, self.element)
        # x − x_eq − r π = (d − r) π  with π = (x − x_eq)/d
        k = self.K * pen / d
        return ConstraintOutput(-k * (x - qx) - self.D * vx, -k * (y - qy) - self.D * vy, qx, qy, pen, self.element)


class RegionalConstraint:
    """Forbidden half-planes behind `walls`; only walls[active] is enforced (active = −1: none; Eq. 2.19)."""

    def __init__(self, walls: list[Wall], K: float, D: float):
        self.walls = list(walls)
        self.K, self.D = _gain("K", K), _gain("D", D)
        self.active = -1

    def force(self, x: float, y: float, vx: float, vy: float) -> ConstraintOutput:
        k = self.active
        if not 0 <= k < len(self.walls):
            return ConstraintOutput(0.0, 0.0, x, y, 0.0, -1)
        w = self.walls[k]
        if not math.isfinite(x + y + vx + vy):  # NaN/inf propagate through the sum
            return ConstraintOutput(0.0, 0.0, w.px, w.py, 0.0, k)
        depth = (x - w.px) * w.nx + (y - w.py) * w.ny
        qx, qy = x - depth * w.nx, y - depth * w.ny
        if depth <= 0.0:
            return ConstraintOutput(0.0, 0.0, qx, qy, depth, k)
        # x − x_eq = depth · n
        kd = self.K * depth
        return ConstraintOutput(-kd * w.nx - self.D * vx, -kd * w.ny - self.D * vy, qx, qy, depth, k)
