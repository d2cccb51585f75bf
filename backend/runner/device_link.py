"""Builds the device side of one mouse trial from the contract modules of device/ (docs/contracts.md):
SimulatedOmni with its tip placed at the start, the task's constraint, a Recorder whose sink is the
runner's writer queue, the task flow, ServoLoop and RealTimeRunner.  Phase codes and names come from
device/task_flow.py.
"""
from __future__ import annotations

from device import task_flow
from device.constraints import GuidanceConstraint, RegionalConstraint
from device.loop import RealTimeRunner, ServoLoop
from device.omni import SimulatedOmni
from device.recorder import Recorder

CHUNK_SAMPLES = 250   # 250 ms per stored chunk: a kill -9 loses < ~0.5 s


HOLD_PHASE = task_flow.HOLD


def phase_name(code: int) -> str:
    return task_flow.PHASE_LABELS.get(code, str(code))


def is_hold_phase(code: int) -> bool:
    return code == HOLD_PHASE


def build(task, kind: str, workspace, hand, sink, start_end: int = 0):
    """(loop, runner, flow, recorder) for one trial; the tip starts at rest on the start point/centre."""
    device = SimulatedOmni()
    z = workspace.z_plane
    if kind == "path":
        constraint = GuidanceConstraint(task.path, task.tube_radius, task.K, task.D)
        flow = task_flow.PathFlow(task, start_end=start_end)
        pts = task.path.points
        sx, sy = (float(v) for v in (pts[0] if start_end == 0 else pts[-1]))
    else:
        constraint = RegionalConstraint(list(task.walls), task.K, task.D)
        flow = task_flow.TargetFlow(task, constraint)
        sx, sy = (float(v) for v in task.centre)
    device.place_tip(sx, sy, z)
    device.set_hand(sx, sy, z)
    recorder = Recorder(sink=sink, chunk_samples=CHUNK_SAMPLES)
    loop = ServoLoop(device, constraint, recorder, hand, workspace, flow)
    return loop, RealTimeRunner(loop), flow, recorder
