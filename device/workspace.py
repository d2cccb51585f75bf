"""Workspace settings (thesis Fig. 2.6): six position bounds and three maximum joint torques.

All values SI (m, N·m).  The task plane is the x–y plane of the device frame at z = z_plane, the centre of
the z bounds.  Thesis bounds used with subjects: x ∈ (−90, +90) mm, y ∈ (−70, +5) mm.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

# Peak joint torque of the Omni ≈ 3.3 N × 0.133 m ≈ 0.44 N·m. Assumed limit.
MOTOR_TORQUE_LIMIT = 0.44


class WorkspaceError(ValueError):
    """A workspace setting is invalid; `field` names it, `reason` says why."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


@dataclass(frozen=True)
class Workspace:
    x_min: float = -0.090
    x_max: float = 0.090
    y_min: float = -0.070
    y_max: float = 0.005
    z_min: float = -0.030
    z_max: float = 0.030
    tau_max: tuple[float, float, float] = (0.35, 0.35, 0.35)

    def __post_init__(self) -> None:
        self.validate()

    @property
    def z_plane(self) -> float:
        return 0.5 * (self.z_min + self.z_max)

    def validate(self) -> None:
        for axis in "xyz":
            lo, hi = getattr(self, f"{axis}_min"), getattr(self, f"{axis}_max")
            for name, v in ((f"{axis}_min", lo), (f"{axis}_max", hi)):
                if not isinstance(v, (int, float)) or v != v or abs(v) > 0.25:
                    raise WorkspaceError(name, "must be a finite number within ±250 mm of the calibration point")
            if not lo < hi:
                raise WorkspaceError(f"{axis}_max", f"must be greater than {axis}_min")
        if len(self.tau_max) != 3:
            raise WorkspaceError("tau_max", "needs one maximum torque per actuated joint (3)")
        for i, t in enumerate(self.tau_max):
            if not (isinstance(t, (int, float)) and 0 < t <= MOTOR_TORQUE_LIMIT):
                raise WorkspaceError(f"tau_max.{i}", f"must be > 0 and ≤ the motor limit {MOTOR_TORQUE_LIMIT} N·m")

    def contains(self, x: float, y: float, z: float | None = None, tol: float = 0.0) -> bool:
        ok = self.x_min - tol <= x <= self.x_max + tol and self.y_min - tol <= y <= self.y_max + tol
        if z is not None:
            ok = ok and self.z_min - tol <= z <= self.z_max + tol
        return ok

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tau_max"] = list(self.tau_max)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Workspace:
        d = dict(d)
        if "tau_max" in d:
            d["tau_max"] = tuple(d["tau_max"])
        return cls(**d)


DEFAULT_WORKSPACE = Workspace()
