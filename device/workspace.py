"""Workspace settings (thesis Fig. 2.6): six position bounds and three maximum joint torques.

All values SI (m, N·m).  The task plane is the x–y plane of the device frame at z = z_plane, the centre of
the z bounds.  Thesis bounds used with subjects: x ∈ (−90, +90) mm, y ∈ (−70, +5) mm.
"""

from __future__ import annotations

from dataclasses import dataclass

from device.json_fields import JsonFields

# Peak joint torque of the Omni ≈ 3.3 N × 0.133 m ≈ 0.44 N·m. Assumed limit.
MOTOR_TORQUE_LIMIT = 0.44


class WorkspaceError(ValueError):
    """A workspace setting is invalid; `field` names it, `reason` says why.

    Parameters
    ----------
    field : str
        Name of the invalid setting (e.g. "x_max", "tau_max.1").
    reason : str
        Why it is invalid.
    """

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


@dataclass(frozen=True)
class Workspace(JsonFields):
    """Workspace settings (thesis Fig. 2.6): six position bounds and three maximum joint torques.

    Validated on construction.

    Parameters
    ----------
    x_min, x_max : float, optional
        x bounds (m); default ±0.090.
    y_min, y_max : float, optional
        y bounds (m); default −0.070, +0.005.
    z_min, z_max : float, optional
        z bounds (m); default ±0.030.
    tau_max : tuple of float, optional
        Maximum torque per actuated joint (N·m), each in (0, MOTOR_TORQUE_LIMIT]; default 0.35 each.

    Raises
    ------
    WorkspaceError
        If a setting is invalid (see `validate`).
    """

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
        """float: Height of the task plane, the centre of the z bounds (m)."""
        return 0.5 * (self.z_min + self.z_max)

    def validate(self) -> None:
        """Check the settings.

        Raises
        ------
        WorkspaceError
            If a bound is not a finite number within ±250 mm, a min is not below its max, or `tau_max`
            does not hold three torques in (0, MOTOR_TORQUE_LIMIT] N·m.
        """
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
        """Tell whether a point lies inside the box.

        Parameters
        ----------
        x, y : float
            Position (m).
        z : float, optional
            Height (m); None checks x and y only.
        tol : float, optional
            Margin added to every bound (m); default 0.

        Returns
        -------
        bool
            True inside the (widened) box.
        """
        ok = self.x_min - tol <= x <= self.x_max + tol and self.y_min - tol <= y <= self.y_max + tol
        if z is not None:
            ok = ok and self.z_min - tol <= z <= self.z_max + tol
        return ok


DEFAULT_WORKSPACE = Workspace()
