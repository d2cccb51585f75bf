"""Builds the device side of one mouse trial from the contract modules of device/ (docs/contracts.md):
SimulatedOmni with its tip placed at the start, the task's constraint, a Recorder, the task flow and
ServoLoop.  Phase codes and names come from device/contract.py.

`build_trial` is the servo-process builder (Builder.TRIAL, backend/runner/servo_job.py) of a mouse trial: it
runs in the spawned child, builds the task from its job's spec (seeded, so the same geometry as the server's), and
records through the store's TrialWriter (the child's own engine) behind a ChunkWriter thread, so the servo
thread never waits on SQLite.  The loop reads the pointer through input_health.GuardedHand (hold on gaps,
bounded hand speed).  Its `finish` hook drains the recorder and ends the trial row (status, m, q, dt_real,
the input-quality record).  `warm_up` runs once in every fresh servo process before it waits for its job: the first task
build, constraint call and chunk encoding load compiled kernels, which takes seconds.
The server imports this module for its names and `start_point` only: what loads numba and pinocchio (the
loop, the simulated Omni, the fast runner) is imported inside the child-side builders.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from backend.db.engine import get_engine
from backend.db.sample_codec import encode_chunk
from backend.db.sample_writer import TrialWriter
from backend.db.store_errors import kind_of
from backend.runner.chunk_writer import ChunkWriter
from backend.runner.input_health import GuardedHand, flags_of
from backend.runner.servo_job import ServoSetup, TrialJob
from backend.runner.servo_layout import INPUT_FIGURES, STORE_FIGURES
from backend.runner.spill import END, SUFFIX, SpillFile, store_name
from device import task_flow
from device.constraints import GuidanceConstraint, RegionalConstraint
from device.contract import CHUNK_SAMPLES, phase_label
from device.default_protocol import DEFAULT_PROTOCOL
from device.loop_state import FixedHand
from device.recorder import Recorder
from device.tasks import PathTask, TaskSpec, build_task
from device.workspace import DEFAULT_WORKSPACE

WRITER_RT_PRIORITY = 5  # SCHED_FIFO of the child's chunk-writer thread, below the servo thread's 10
DRAIN_S = 8.0  # at the trial's end, how long the writer keeps trying the store before it spills the rest
FINISH_S = 4.0  # then how long the trial row's end is retried before it too goes to the spill file


phase_name = phase_label  # device/contract.py


def start_point(task, start_end: int = 0) -> tuple[float, float]:
    """Where the trial starts: the chosen end of the path, or the target task's centre (m)."""
    if isinstance(task, PathTask):
        pts = task.path.points
        x, y = pts[0] if start_end == 0 else pts[-1]
        return float(x), float(y)
    return float(task.centre[0]), float(task.centre[1])


def start_tolerance(task) -> float:
    """How near the start point the subject's hand must be before a mouse trial starts (m): the flow's "reached
    a point" tolerance, and on a path at most half the tube's radius, so the tip it pulls stays in the tube."""
    if isinstance(task, PathTask):
        return min(task_flow.DEFAULT_TOL, 0.5 * float(task.tube_radius))
    return task_flow.DEFAULT_TOL


def build(task, workspace, hand, sink, *, start_end: int = 0, assist=None):
    """(loop, flow, recorder) for one trial; the tip starts at rest on the start point/centre; `assist`:
    device.adaptation Assist of an adaptive trial (backend/runner/adaptive_child.py), None for a fixed one."""
    from device.loop import ServoLoop  # child-side imports (numba, pinocchio): see the module docstring
    from device.omni import SimulatedOmni

    device = SimulatedOmni()
    z = workspace.z_plane
    constraint: GuidanceConstraint | RegionalConstraint
    flow: task_flow.PathFlow | task_flow.TargetFlow
    if isinstance(task, PathTask):
        constraint = GuidanceConstraint(task.path, task.tube_radius, task.K, task.D)
        flow = task_flow.PathFlow(task, start_end=start_end)
    else:
        constraint = RegionalConstraint(list(task.walls), task.K, task.D)
        flow = task_flow.TargetFlow(task, constraint)
    sx, sy = start_point(task, start_end)
    device.place_tip(sx, sy, z)
    device.set_hand(sx, sy, z)
    recorder = Recorder(sink=sink, chunk_samples=CHUNK_SAMPLES)
    loop = ServoLoop(device, constraint, recorder, hand, workspace, flow, assist=assist)
    return loop, flow, recorder


def build_trial(shared, job: TrialJob, hand, assist=None):
    """Servo-process builder of a mouse trial (Builder.TRIAL; with `assist`, adaptive_child's)."""
    ws, start_end = job.workspace, job.start_end
    task = build_task(job.spec, ws)
    store = TrialWriter(get_engine(job.database), job.trial_id)
    spill = _spill_of(job, store)
    writer = ChunkWriter(store, spill, rt_priority=WRITER_RT_PRIORITY)
    guard = GuardedHand(hand, gap_s=job.input_gap_s, v_max=job.hand_speed_max, start=start_point(task, start_end))
    lsl = None

    def tee(chunk):  # with ACLAB_LSL the chunk goes to the LSL thread's queue too (O(1), no copy)
        writer.put(chunk)
        lsl.put(chunk)

    loop, flow, recorder = build(task, ws, guard, tee if job.lsl else writer.put, start_end=start_end, assist=assist)
    if job.lsl:  # the chunks to the server's LSL outlet (backend/runner/lsl_forward.py)
        from backend.runner import servo_child
        from backend.runner.lsl_forward import Forwarder

        lsl = Forwarder(servo_child.STREAM, loop)
        if assist is not None:  # the recogniser's channels, chunk for chunk beside the samples
            assist.sink = lsl.put_assist
            assist.reset()

    def finish(status: str, fig: dict) -> dict:
        recorder.flush()
        if lsl is not None:
            if assist is not None:
                assist.flush()
            lsl.close(status)
        writer.close(DRAIN_S)
        quality = guard.record(loop.state.t, fig)
        quality["store"] = writer.status()
        quality["flags"] = flags_of(quality)
        end = dict(status=status, m=fig.get("m"), q=fig.get("q"), dt_real=fig.get("dt_real"), quality=quality)
        if fig.get("end_reason"):  # servo_child: the server died (ORPHANED)
            end["end_reason"] = fig["end_reason"]
        try:
            _finish_retrying(store, spill, end)
        finally:
            if spill is not None:
                spill.close(keep=True)
        return {"written": writer.written, "write_failed": 1.0 if writer.lost else 0.0}

    def figures(t: float) -> dict:
        st = (writer.backlog, writer.waiting_s(), writer.lost, writer.spilled, 1.0 if writer.full else 0.0)
        return {**dict(zip(INPUT_FIGURES, guard.live(t), strict=True)), **dict(zip(STORE_FIGURES, st, strict=True))}

    return ServoSetup(loop, flow=flow, finish=finish, figures=figures)


def _spill_of(job: TrialJob, store: TrialWriter) -> SpillFile | None:
    if not job.spill_dir:
        return None
    path = Path(job.spill_dir) / f"trial-{store.trial_id}{SUFFIX}"
    return SpillFile(path, store.trial_id, store.encoding, store_name(job.database))


def _spill_end(spill: SpillFile | None, end: dict) -> bool:
    """Leave the trial's end in the spill file, replayed after its chunks; False if there is none to take it."""
    if spill is None:
        return False
    try:
        spill.append(END, 0.0, 0, json.dumps(end).encode())
        return True
    except OSError:  # the disk is full there too
        return False


class EndNotStored(RuntimeError):
    """The store refused the trial row's end; `end` (TrialWriter.finish keywords, None when the spill file
    holds it) goes to the parent, which then keeps retrying it (backend/runner/deferred.py)."""

    def __init__(self, end: dict | None, cause: BaseException):
        self.end = end
        super().__init__(f"the trial's end was not stored: {cause}")


def _finish_retrying(store: TrialWriter, spill: SpillFile | None, end: dict) -> None:
    """End the trial row, retrying for FINISH_S while the store refuses for a reason worth waiting on; then
    leave the end in the spill file (replayed with the chunks) or, where it cannot go, hand it to the parent
    (EndNotStored).  One of the two writes it, never both: their order cannot matter."""
    deadline = time.monotonic() + FINISH_S
    while True:
        try:
            store.finish(**end)
            return
        except Exception as exc:
            if kind_of(exc) is None or time.monotonic() > deadline:
                raise EndNotStored(None if _spill_end(spill, end) else end, exc) from exc
            time.sleep(0.2)


def warm_up() -> None:
    """Load every compiled kernel a trial needs (task build, constraints, FOAW, FK, chunk encoding)."""
    from device.loop_runners import run_fast  # child-side import: see the module docstring

    kinds: dict[str, TaskSpec] = {}
    for spec in DEFAULT_PROTOCOL:
        kinds.setdefault(type(spec).__name__, spec)
    for spec in kinds.values():
        task = build_task(spec, DEFAULT_WORKSPACE)
        sx, sy = start_point(task)
        loop, _, recorder = build(task, DEFAULT_WORKSPACE, FixedHand(sx + 0.01, sy), None)
        run_fast(loop, 300)
        encode_chunk(np.asarray(recorder.to_array(), dtype=np.float64))
