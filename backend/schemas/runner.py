"""Schemas of the trial runner (a live session's state) and the live device demo (SI units)."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from backend.schemas.common import JobOut, Out


# ---------------------------------------------------------------- live sessions (backend/runner/session_views.py public_state)
class SessionStateOut(Out):
    session_id: int
    state: str
    progress: dict[str, Any] = {}
    kind: str | None = None
    task_name: str | None = None
    instructions: Any = None
    rest_left: float = 0.0
    rest_s: float | None = None
    completed: int = 0
    interrupted: int = 0
    last_trial: dict[str, Any] | None = None
    trial_id: int | None = None
    ends: list[list[float]] | None = None
    centre: list[float] | None = None
    targets: list[list[float]] | None = Field(None, description="target task: the targets (x, y), m")
    walls: list[list[float]] | None = Field(
        None, description="target task: each target's wall as (px, py, nx, ny): a point on it and its normal, m"
    )
    start: list[float] | None = Field(
        None, description="to_start: the start pose (x, y, tolerance) the hand must reach before the trial starts, m"
    )
    start_end: int | None = Field(None, description="path task: the chosen start end (0, 1) while to_start or running")
    start_error: str | None = Field(None, description="why the last trial could not start")
    page: dict[str, Any] | None = Field(
        None, description="the subject page's connection: connected, lost_s (lost this long, s), grace_s"
    )
    block_order: str | None = Field(None, description='"fixed-adaptive" | "adaptive-fixed"; null: no blocks')
    block: str | None = Field(
        None, description='the current item\'s block, "fixed" | "adaptive" (progress.block is its task kind)'
    )


class SubjectStateOut(SessionStateOut):
    workspace: dict[str, Any]
    camera: dict[str, Any]
    view_host: str | None = None


class LiveSessionOut(SessionStateOut):
    subject: str | None = None
    protocol: str | None = None
    token: str | None = None
    items: list[dict[str, Any]] | None = Field(
        None, description="the session's run of items: position (in the protocol), task_id, name, kind, block, adaptive"
    )


# ---------------------------------------------------------------- simulate
class CohortJobStarted(Out):
    job: str
    status: str


CohortJobOut = JobOut


# ---------------------------------------------------------------- demo (backend/runner/demo.py LiveDemo)
class DemoStateOut(Out):
    running: bool
    mode: str
    hand_set: list[float]
    t: float | None = None
    x: float | None = None
    y: float | None = None
    z: float | None = None
    hx: float | None = None
    hy: float | None = None
    fx: float | None = None
    fy: float | None = None
    f: float | None = None
    penetration: float | None = None
    lag: float | None = None
    m: float | None = None
    q: float | None = None
    dt_real: float | None = None
    lag_p99: float | None = None
    lag_max: float | None = None
    lag_max_t: float | None = None
    xeq: list[float | None] | None = None
    fb: float | None = None
    saturated: int | None = None
    steps: int | None = None
    samples: int | None = None
    misses: int | None = None
    rt_scheduled: bool | None = None
    error: str | None = None


class DemoGeometryOut(Out):
    path: list[list[float]]
    tube_radius: float
    wall: dict[str, float]
    K: dict[str, float]
    workspace: dict[str, Any]
    modes: list[str]


class DemoHandOut(Out):
    hand_set: list[float]
    running: bool
