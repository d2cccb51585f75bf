"""Field checks for task specs (device/tasks/): each failure raises TaskValidationError(field, reason).

Reasons quote lengths in millimetres, as the settings pages show them.
"""

from __future__ import annotations

import math

import numpy as np

from device.workspace import Workspace


class TaskValidationError(ValueError):
    """A task setting is invalid: `field` names the spec field, `reason` says why (mm in the text)."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


# how a bound is quoted: the SI unit of the spec → (factor, the unit the settings pages show)
SHOWN_AS = {"m": (1e3, "mm"), "N/m": (1e-3, "N/mm"), "N·s/m": (1.0, "N·s/m")}


def check_number(spec, name: str, lo: float, hi: float, lo_open: bool = True, unit: str = "m") -> float:
    """A finite number in (lo, hi] (or [lo, hi]); the reason quotes the bounds in the pages' unit."""
    v = getattr(spec, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise TaskValidationError(name, "must be a finite number")
    if (v <= lo if lo_open else v < lo) or v > hi:
        k, shown = SHOWN_AS[unit]
        raise TaskValidationError(name, f"must be {'>' if lo_open else '≥'} {lo * k:g} and ≤ {hi * k:g} {shown}")
    return float(v)


def check_count(spec, name: str, lo: int, hi: int) -> int:
    v = getattr(spec, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v != int(v):
        raise TaskValidationError(name, "must be a whole number")
    if not lo <= v <= hi:
        raise TaskValidationError(name, f"must be between {lo} and {hi}")
    return int(v)


def check_point(spec, name: str, dims: int) -> np.ndarray:
    v = getattr(spec, name)
    try:
        p = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise TaskValidationError(name, f"must be {dims} numbers (m)") from None
    if p.shape != (dims,) or not np.all(np.isfinite(p)):
        raise TaskValidationError(name, f"must be {dims} finite numbers (m)")
    return p


def mm(v: float) -> str:
    return f"{v * 1e3:.1f} mm"


def outside_bound(ws: Workspace, x: float, y: float, margin: float = 0.0) -> str | None:
    """Which workspace bound (x, y) ± margin crosses, in words; None when inside."""
    for axis, v in (("x", x), ("y", y)):
        lo, hi = getattr(ws, f"{axis}_min"), getattr(ws, f"{axis}_max")
        if v - margin < lo - 1e-12:
            return f"{axis} = {mm(v - margin)} is below {axis}_min = {mm(lo)}"
        if v + margin > hi + 1e-12:
            return f"{axis} = {mm(v + margin)} is above {axis}_max = {mm(hi)}"
    return None


def check_inside(ws: Workspace, field: str, what: str, x: float, y: float, margin: float = 0.0) -> None:
    why = outside_bound(ws, x, y, margin)
    if why:
        extra = f" (with its {mm(margin)} clearance)" if margin else ""
        raise TaskValidationError(field, f"{what} at ({mm(x)}, {mm(y)}){extra} is outside the workspace: {why}")


def check_seed(spec) -> int:
    return check_count(spec, "seed", 0, 2**32 - 1)
