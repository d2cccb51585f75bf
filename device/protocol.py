"""The one haptic-device protocol the servo loop depends on (docs/contracts.md, device/protocol.py).

`device/omni.py: SimulatedOmni` implements it; a driver for a real Omni (OpenHaptics HDAPI) could implement
the same six methods without touching the loop, the constraints or the task flow.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class HapticDevice(Protocol):
    def read_joints(self) -> tuple[float, float, float]:
        """Joint angles (rad), encoder-quantised."""

    def read_tip(self) -> tuple[float, float, float]:
        """Tip position (m) in the device frame, from forward kinematics of the read joints."""

    def jacobian(self) -> tuple[tuple[float, ...], ...]:
        """3×3 translational Jacobian (LOCAL_WORLD_ALIGNED) at the read joints, row-major."""

    def command_torques(self, tau: tuple[float, float, float]) -> None:
        """Motor torques (N·m) to apply until the next command (already saturated by the caller)."""

    def command_force(self, f: tuple[float, float, float]) -> None:
        """Tip force (N): command_torques(J^T f)."""

    def advance(self, dt: float) -> None:
        """Simulated device: integrate the dynamics by dt (s).  Real device: wait for the next servo tick."""
