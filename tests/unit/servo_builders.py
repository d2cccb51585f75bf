"""A servo job for tests: its `build` (run in the spawned child, which imports this module to unpickle the
job) makes a free loop whose finish hook raises."""

from __future__ import annotations

from dataclasses import dataclass

from backend.runner.servo_job import Builder, ServoJob, ServoSetup
from device.constraints import NoConstraint
from device.loop import ServoLoop
from device.omni import SimulatedOmni
from device.recorder import Recorder
from device.workspace import DEFAULT_WORKSPACE


class DiskOnFire(OSError):
    pass


@dataclass(frozen=True)
class FailingJob(ServoJob):
    """A free loop whose finish hook raises (as a store that cannot end the trial row would)."""

    marker: str = ""

    def build(self, shared, hand) -> ServoSetup:
        loop = ServoLoop(SimulatedOmni(), NoConstraint(), Recorder(keep=False), hand, DEFAULT_WORKSPACE)

        def finish(status: str, figures: dict) -> dict:
            raise DiskOnFire(f"cannot end the trial row ({status}): {self.marker}")

        return ServoSetup(loop, finish=finish)


def failing(marker: str) -> FailingJob:
    return FailingJob(Builder.DEMO, DEFAULT_WORKSPACE, marker=marker)
