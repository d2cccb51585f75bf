"""Schemas of the design side of the service: sign-in, workspace, tasks, protocols, subjects, sessions,
trials (SI units in every body)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator

from backend.limits import MAX_POLICY_LIST, MAX_POLICY_PARAMS, MAX_PROTOCOL_ITEMS, MAX_SPEC_KEYS, MAX_TAU
from backend.schemas.common import In as _In

TaskKind = Literal["path", "target"]


# ---------------------------------------------------------------- auth
class LoginIn(_In):
    password: str = Field(min_length=1, max_length=1000)


class MeOut(BaseModel):
    role: Literal["operator", "subject"]
    session_id: int | None = None


# ---------------------------------------------------------------- workspace
class WorkspaceIO(_In):
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    z_min: float
    z_max: float
    tau_max: list[float] = Field(max_length=MAX_TAU, description="maximum joint torques (N·m), one per actuated joint")


class TaskOutside(BaseModel):
    id: int
    name: str
    field: str
    reason: str


class WorkspaceSaved(WorkspaceIO):
    model_config = ConfigDict(extra="ignore")
    tasks_outside: list[TaskOutside] = Field(
        default_factory=list, description="saved tasks that no longer fit these bounds"
    )


# ---------------------------------------------------------------- tasks
class TaskPreviewIn(_In):
    kind: TaskKind
    spec: dict[str, Any] = Field(
        max_length=MAX_SPEC_KEYS,
        description="path: start, end, n_middle, scale, n_obstacles, obstacle_radius, "
        "tube_radius, K, D, seed; target: centre, n_targets, radius, "
        "d_helpful, d_not_helpful, K, D, seed (SI units)",
    )


class TaskIn(TaskPreviewIn):
    name: str = Field(min_length=1, max_length=200)

    @field_validator("name")
    @classmethod
    def _strip(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("must not be blank")
        return v.strip()


class TaskOut(BaseModel):
    id: int
    kind: TaskKind
    name: str
    spec: dict[str, Any]
    created_at: datetime
    updated_at: datetime
    geometry: dict[str, Any] | None = None


class GeometryOut(BaseModel):
    kind: TaskKind
    spec: dict[str, Any]
    geometry: dict[str, Any]


# ---------------------------------------------------------------- protocols
class ProtocolIn(_In):
    name: str = Field(min_length=1, max_length=200)
    task_ids: list[int] = Field(
        max_length=MAX_PROTOCOL_ITEMS, description="ordered task ids (a task may come back: a repeated trial)"
    )


class AdaptiveIn(_In):
    """Live recognition attached to one protocol item (docs/contracts.md "Adaptive protocol items")."""

    model_id: int = Field(ge=1, description="a fitted model (fitted_models id) trained on the item's task kind")
    sp: float = Field(0.95, gt=0.0, le=1.0, description="specificity level of Γ (the model's validation half)")
    policy: Literal["none", "yield", "modulate"] = "yield"
    policy_params: dict[str, float | Annotated[list[float], Field(max_length=MAX_POLICY_LIST)]] = Field(
        default_factory=dict,
        max_length=MAX_POLICY_PARAMS,
        description="device.adaptation parameters: floor, ramp (s), restore, hard (element ids)",
    )
    rule: Literal["revert", "latch"] = "revert"
    period: int = Field(35, ge=1, le=1000, description="samples between decision instants")
    calibration: Literal["isotonic", "platt"] = "isotonic"


class BlocksIn(_In):
    """Counterbalanced fixed/adaptive blocks of a protocol (docs/contracts.md "Adaptive protocol items")."""

    counterbalance: StrictBool = Field(
        description="true: each session runs every item in a fixed and an adaptive block, the order "
        "counterbalanced over subjects; false: the items once"
    )


class ProtocolOut(BaseModel):
    id: int
    name: str
    task_ids: list[int]
    adaptive: list[dict[str, Any] | None] = Field(
        default_factory=list, description="per item: the attached live recognition (with its Γ) or null"
    )
    counterbalance: bool = Field(False, description="sessions created now run counterbalanced fixed/adaptive blocks")
    created_at: datetime
    updated_at: datetime


class TrialAdaptiveOut(BaseModel):
    """GET /api/trials/{id}/adaptive: one value per recorded row in each channel (models/replay.py CHANNELS)."""

    trial_id: int
    n: int
    settings: dict[str, Any] = Field(description="the trial's params.adaptive: model_id, sp, Γ, policy, …, scaled")
    channels: dict[str, list[float | None]] = Field(description="segment, score (null: NaN), decision, scale, p")


# ---------------------------------------------------------------- subjects (a code, never a name)
class SubjectIn(_In):
    code: str = Field(
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$",
        description="pseudonymous code (letters, digits, _ . -); never a name",
    )
    age_band: str | None = Field(default=None, max_length=32, description='e.g. "20-30"')
    handedness: Literal["left", "right", "ambidextrous"] | None = None
    notes: str | None = Field(default=None, max_length=2000)


class SubjectOut(BaseModel):
    id: int
    code: str
    age_band: str | None
    handedness: str | None
    notes: str | None
    created_at: datetime


# ---------------------------------------------------------------- sessions
class SessionIn(_In):
    subject_id: int
    protocol_id: int


class SessionOut(BaseModel):
    id: int
    subject_id: int
    protocol_id: int
    token: str | None = Field(description="the subject's capability; null once revoked")
    link: str | None = Field(description="/s/{token}; null once revoked")
    url: str | None = Field(
        None, description="the link's absolute URL (on ACLAB_PUBLIC_URL when set, else this server); null once revoked"
    )
    url_loopback: bool | None = Field(
        None,
        description="the URL's host is this computer only (127.0.0.1, localhost): no phone or other computer can open it",
    )
    subject_code: str | None = None
    protocol_name: str | None = None
    status: str
    position: dict[str, Any]
    created_at: datetime
    link_expires_at: datetime | None = Field(None, description="after this the link answers 404")
    block_order: str | None = Field(
        None, description='"fixed-adaptive" | "adaptive-fixed" (protocol counterbalanced at creation); null: items once'
    )


class SubjectSessionOut(BaseModel):
    """What a subject's browser may learn about its own session."""

    session_id: int
    status: str
    position: dict[str, Any]
    protocol_name: str
    n_tasks: int


# ---------------------------------------------------------------- trials
class TrialOut(BaseModel):
    id: int
    task_id: int | None
    task_kind: str
    subject_id: int | None
    subject_code: str | None = None
    session_id: int | None
    cohort_id: int | None
    source: str
    status: str
    started_at: datetime
    ended_at: datetime | None
    m: float | None
    q: float | None
    dt_real: float | None
    n_samples: int
    params: dict[str, Any]
    quality: dict[str, Any] | None = Field(
        None,
        description="input-quality record of a mouse trial "
        "(backend/runner/input_health.py): input rates, gaps, jumps, loop, flags",
    )
    flagged: bool = Field(
        False, description="the quality record carries a flag: left out of new datasets unless include_flagged"
    )


class TrialDetail(TrialOut):
    task_snapshot: dict[str, Any]
    channels: list[Annotated[list[str], Field(min_length=2, max_length=2)]] = Field(
        description="[name, unit] per column"
    )


class TrialTraceOut(BaseModel):
    """Decimated traces of one trial (SI) and its task geometry from the trial's snapshot."""

    trial_id: int
    step: int = Field(description="every step-th sample of the 1 kHz record")
    n_samples: int
    t: list[float] = Field(description="s")
    f: list[float] = Field(description="|f|, N")
    penetration: list[float] = Field(description="m")
    x: list[float] = Field(description="tip, m")
    y: list[float]
    hx: list[float] = Field(description="hand, m")
    hy: list[float]
    geometry: dict[str, Any] | None = Field(
        description="device/tasks.py task_geometry_dict; null if the snapshot cannot be rebuilt"
    )
    workspace: dict[str, Any]
