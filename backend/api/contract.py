"""GET /api/contract: the recording contract (device/contract.py), the subject camera's parameters
(backend/runner/projection.py) and the input-quality flags in words (backend/runner/input_health.py) as JSON, so the pages take these facts from the code, never a hand copy.

Public (the subject page has no operator session) and constant for the life of the server.
"""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel, Field

from backend.runner.input_health import FLAG_LABELS, FLAG_RULES
from backend.runner.projection import CAMERA_DISTANCE, START_PICK_RADIUS, VIEW_MARGIN
from device.contract import contract_dict

router = APIRouter(tags=["contract"])


class Channel(BaseModel):
    name: str
    unit: str = Field(description="SI unit ('1': dimensionless)")


class CameraParameters(BaseModel):
    distance: float = Field(description="m from the task plane to the camera")
    margin: float = Field(description="fraction of the workspace half-extent added on each side of the view")
    start_pick_radius: float = Field(description="m: how close a click must be to a path end to start there")


class QualityFlag(BaseModel):
    label: str = Field(description="the flag in a few plain words (lists, tables)")
    rule: str = Field(description="the rule that sets it")


class Contract(BaseModel):
    T: float = Field(description="s, servo sample period")
    fs: float = Field(description="Hz, sampling rate")
    chunk_samples: int
    default_protocol: str
    channels: list[Channel]
    task_kinds: dict[str, str]
    phases: dict[str, int] = Field(description="task-flow phase name → code recorded in the phase channel")
    session_states: dict[str, str]
    camera: CameraParameters
    quality_flags: dict[str, QualityFlag] = Field(description="flags of a trial's input-quality record")


CONTRACT = Contract(
    **contract_dict(),
    camera=CameraParameters(distance=CAMERA_DISTANCE, margin=VIEW_MARGIN, start_pick_radius=START_PICK_RADIUS),
    quality_flags={k: QualityFlag(label=FLAG_LABELS[k], rule=rule) for k, rule in FLAG_RULES.items()},
)


@router.get("/api/contract", response_model=Contract)
def get_contract() -> Contract:
    return CONTRACT
