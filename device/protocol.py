"""The one haptic-device protocol the servo loop depends on (docs/contracts.md, device/protocol.py).

`device/omni.py: SimulatedOmni` implements it; a driver for a real Omni (OpenHaptics HDAPI) could implement
the same six methods without touching the loop, the constraints or the task flow.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class HapticDevice(Protocol):
    """A haptic device the servo loop can drive (simulated or real)."""

    def read_joints(self) -> tuple[float, float, float]:
        """Return the joint angles, encoder-quantised.

        Returns
        -------
        tuple of float
            (waist, shoulder, elbow) (rad).
        """

    def read_tip(self) -> tuple[float, float, float]:
        """Return the tip position in the device frame, from forward kinematics of the read joints.

        Returns
        -------
        tuple of float
            (x, y, z) (m).
        """

    def jacobian(self) -> tuple[tuple[float, ...], ...]:
        """Return the 3×3 translational Jacobian (LOCAL_WORLD_ALIGNED) at the read joints.

        Returns
        -------
        tuple of tuple of float
            Three rows of three (m/rad), row-major.
        """

    def command_torques(self, tau: tuple[float, float, float]) -> None:
        """Set the motor torques to apply until the next command.

        Parameters
        ----------
        tau : tuple of float
            Joint torques (N·m), already saturated by the caller.
        """

    def command_force(self, f: tuple[float, float, float]) -> None:
        """Command a tip force: command_torques(Jᵀ f) (Eq. 2.24).

        Parameters
        ----------
        f : tuple of float
            Tip force (N).
        """

    def advance(self, dt: float) -> None:
        """Advance one servo period.

        Simulated device: integrate the dynamics by dt. Real device: wait for the next servo tick.

        Parameters
        ----------
        dt : float
            Time step (s).
        """
