"""What crosses the pipe to a servo process (backend/runner/servo_child.py): one frozen job.

`ServoJob` names its builder by a `Builder` member, never by a "module:function" string; the child resolves
it (`Builder.resolve`) to the function of the module in `BUILDER_MODULES`, imported there and only there: the
adaptive builder's module loads the models package (torch, scikit-learn), which the server must not pay
for, and the trial builders' load numba and pinocchio.  `TrialJob` adds what a mouse trial's builder reads
(device_link.build_trial, adaptive_child.build_adaptive_trial): the task spec (typed: device/tasks), the
store and trial row it records into, the start end and the input guard's settings, and the optional LSL
and live-recognition parts.  Plain picklable values throughout (the pipe pickles the job).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from device.tasks import TaskSpec
from device.workspace import Workspace

if TYPE_CHECKING:  # annotations only: the loop (numba, pinocchio) loads in the servo child
    from device.loop import ServoLoop
    from device.loop_state import TaskFlow


class Builder(StrEnum):
    """The servo-process builders; each `(shared, job, hand) -> ServoSetup`."""

    DEMO = "demo"  # backend.runner.demo.build_demo_loop: the live demo's tube or wall
    TRIAL = "trial"  # backend.runner.device_link.build_trial: a mouse trial, recorded into the store
    ADAPTIVE = "adaptive"  # backend.runner.adaptive_child.build_adaptive_trial: the trial with live recognition

    def resolve(self) -> Callable[..., Any]:
        """The builder function (its module is imported here: call it in the servo child only)."""
        module, name = BUILDER_MODULES[self]
        return getattr(importlib.import_module(module), name)


BUILDER_MODULES: dict[Builder, tuple[str, str]] = {
    Builder.DEMO: ("backend.runner.demo", "build_demo_loop"),
    Builder.TRIAL: ("backend.runner.device_link", "build_trial"),
    Builder.ADAPTIVE: ("backend.runner.adaptive_child", "build_adaptive_trial"),
}


@dataclass
class ServoSetup:
    """What a builder returns: the loop to run and the child-side hooks."""

    loop: ServoLoop
    flow: TaskFlow | None = None
    poll: Callable[[object], None] | None = None  # (shared) → None, every publication
    finish: Callable[[str, dict], dict] | None = None  # (status, figures) → extra outputs
    figures: Callable[[float], dict] | None = None  # (t) → figures of the builder's own (INPUT_FIGURES)
    live: Callable[[], tuple] | None = None  # () → values of ADAPTIVE_FIELDS, every publication


@dataclass(frozen=True)
class ServoJob:
    """A job of any builder: which one, and the workspace the loop runs in."""

    builder: Builder
    workspace: Workspace

    def build(self, shared, hand) -> ServoSetup:
        """Run the job's builder (in the servo child: it imports the builder's module)."""
        setup: ServoSetup = self.builder.resolve()(shared, self, hand)
        return setup


@dataclass(frozen=True)
class TrialJob(ServoJob):
    """A mouse trial's job (Builder.TRIAL, or Builder.ADAPTIVE with `adaptive` set).

    `database` is the store's URL (the child opens its own engine), `trial_id` the row the server opened;
    `spill_dir` is where the write path spills (backend/runner/spill.py; None: no spill file); `lsl` the
    LSL forwarding settings (backend/runner/lsl_link.py job; None: off); `adaptive` the recogniser's job
    (backend/runner/adaptive_link.py job_of: model bytes, Γ, policy, calibrator).
    """

    spec: TaskSpec
    database: str
    trial_id: int
    start_end: int  # the path end the trial starts at (0 first, 1 last; 0 for a target task)
    input_gap_s: float  # s of pointer silence before the hand holds (input_health.GuardedHand; ACLAB_INPUT_GAP_S)
    hand_speed_max: float  # m/s the hand may move (input_health.GuardedHand; ACLAB_HAND_SPEED_MAX)
    spill_dir: str | None = None
    lsl: dict[str, Any] | None = None
    adaptive: dict[str, Any] | None = None
