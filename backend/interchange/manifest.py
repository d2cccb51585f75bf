"""The study manifest (docs/interchange.md "A study folder"): one pydantic model, which both checks a manifest
on import and is its JSON Schema (`manifest_schema`, written beside every export as manifest.schema.json and
committed as docs/manifest.schema.json).

Every file of the study is listed with its sha256 and size and its `role`; a trial file also carries what a
reader needs without opening it: the trial id, samples, subject code, the task (id, name, kind), status,
source, recording times (ISO 8601, UTC) and the sample dtype.  Manifests written before these fields existed
(only path and sha256) still import.
"""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from backend.db.models import ENDED_TRIAL_STATUSES, TRIAL_SOURCES
from backend.interchange.errors import InterchangeError

STUDY_FORMAT = "aclab-study"
MANIFEST_VERSION = 1

Role = Literal[
    "trial",  # aclab trial file (Parquet, backend/interchange/trial_file.py)
    "tasks",
    "subjects",
    "schema",  # manifest.schema.json
    "bids",  # a file of the BIDS-Motion-style layout (bids/…)
]


class TaskRef(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: int | None = Field(None, description="the task's id in the exporting store (null: none)")
    name: str | None = Field(None, max_length=200)
    kind: Literal["path", "target"]


class FileEntry(BaseModel):
    model_config = ConfigDict(extra="ignore")  # newer writers may add fields

    path: str = Field(min_length=1, max_length=1000, description="relative path inside the study, '/'-separated")
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    bytes: int | None = Field(None, ge=0)
    role: Role | None = None
    trial_id: int | None = None
    samples: int | None = Field(None, ge=0)
    subject_code: str | None = Field(None, max_length=64)
    task: TaskRef | None = None
    kind: Literal["path", "target"] | None = Field(None, description="the trial's task kind")
    status: Literal[ENDED_TRIAL_STATUSES] | None = None  # type: ignore[valid-type]  # an ended TrialStatus
    source: Literal[TRIAL_SOURCES] | None = None  # type: ignore[valid-type]  # one of TrialSource
    started_at: datetime | None = None
    ended_at: datetime | None = None
    dtype: Literal["float64"] | None = Field(None, description="every sample column's type (trial files)")


class Manifest(BaseModel):
    """manifest.json of an aclab study folder."""

    model_config = ConfigDict(extra="ignore", title="aclab study manifest")

    format: Literal["aclab-study"]
    format_version: int = Field(ge=1, le=MANIFEST_VERSION)
    created_at: datetime | None = None
    selection: dict[str, object] | None = None
    protocol: str | None = None
    n_trials: int | None = Field(None, ge=0)
    files: list[FileEntry] = Field(max_length=100_000)


def manifest_schema() -> dict:
    """The manifest's JSON Schema (draft 2020-12, as pydantic writes it)."""
    schema = Manifest.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": "aclab-study-manifest", **schema}


def check_manifest(doc: object, where: str) -> dict:
    """The manifest as a plain dict, or an InterchangeError naming the first bad field."""
    try:
        m = Manifest.model_validate(doc)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "manifest"
        raise InterchangeError(where, f"{loc}: {err['msg']} (not an {STUDY_FORMAT} manifest of version ≤ 1?)") from None
    return m.model_dump(mode="json", exclude_none=True)


if __name__ == "__main__":  # python -m backend.interchange.manifest > docs/manifest.schema.json
    import json

    print(json.dumps(manifest_schema(), indent=1))
