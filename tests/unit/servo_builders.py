"""Servo-process builders for tests (imported by the spawned child by name, "module:function")."""

from __future__ import annotations

from backend.runner.servo_child import ServoSetup
from device.constraints import NoConstraint
from device.loop import ServoLoop
from device.omni import SimulatedOmni
from device.recorder import Recorder
from device.workspace import DEFAULT_WORKSPACE

FAILING = "tests.unit.servo_builders:failing_finish"


class DiskOnFire(OSError):
    pass


def failing_finish(shared, description: dict, hand) -> ServoSetup:
    """A free loop whose finish hook raises (as a store that cannot end the trial row would)."""
    loop = ServoLoop(SimulatedOmni(), NoConstraint(), Recorder(keep=False), hand, DEFAULT_WORKSPACE)

    def finish(status: str, figures: dict) -> dict:
        raise DiskOnFire(f"cannot end the trial row ({status}): {description['marker']}")

    return ServoSetup(loop, finish=finish)
