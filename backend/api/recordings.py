"""/api/interchange/recording: a recording from a real rig (ROS bag, XDF, CSV) as a trial with source
"device" (docs/interchange.md "Recordings from real rigs"; backend/interchange/rigs/).

GET  /api/interchange/recording/defaults → the default mapping of each format (the page's mapping form).
POST /api/interchange/recording (multipart: `file` — .bag, a ROS 2 bag folder as .zip, .xdf, .csv; `task_id`;
     `mapping` — JSON of rigs/mapping.py RigMapping, defaults for what it leaves out; `subject_code`) → the
     trial stored, or the stored trial with the same samples.  The file is read in a worker thread within
     the caps of ACLAB_IMPORT_MAX_*; a bad file, field or mapping is a 422 naming it (file, topic/stream/
     column and sample), and nothing is stored.
"""

from __future__ import annotations

import json

from fastapi import APIRouter, Depends, Request
from fastapi.concurrency import run_in_threadpool
from pydantic import BaseModel, ValidationError

from backend.api.deps import get_db, get_settings, require_operator
from backend.api.interchange import read_upload
from backend.api.openapi_errors import errors
from backend.config import Settings
from backend.db import Database
from backend.interchange.errors import InterchangeError
from backend.interchange.limits import ImportLimits
from backend.interchange.rigs.mapping import RigMapping, default_mapping
from backend.schemas import field_error

router = APIRouter(prefix="/api/interchange", tags=["interchange"], dependencies=[Depends(require_operator)])

_UPLOAD_DOC = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file", "task_id"],
                    "properties": {
                        "file": {"type": "string", "format": "binary", "description": ".bag, .zip (ROS 2), .xdf, .csv"},
                        "task_id": {"type": "integer", "description": "the aclab task the recording was made on"},
                        "mapping": {"type": "string", "description": "JSON: topics/streams/columns, units, axes"},
                        "subject_code": {"type": "string", "description": "the subject's code (optional)"},
                    },
                }
            }
        },
    }
}


class RecordingOut(BaseModel):
    trial_id: int | None
    samples: int
    derived: list[str]
    skipped: int | None  # the stored trial with the same samples (nothing stored), else null
    provenance: dict


class MappingDefaults(BaseModel):
    bag: RigMapping
    xdf: RigMapping
    csv: RigMapping


@router.get("/recording/defaults", response_model=MappingDefaults)
def defaults() -> dict:
    return {fmt: default_mapping(fmt) for fmt in ("bag", "xdf", "csv")}


def _mapping(raw: str | None, name: str) -> RigMapping:
    from backend.interchange.rigs.store import format_of  # lazy: pyarrow, rosbags, not at server start-up

    fmt = format_of(name)
    try:
        doc = json.loads(raw) if raw else {}
    except (ValueError, RecursionError) as exc:
        raise field_error(["body", "mapping"], f"not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise field_error(["body", "mapping"], "must be a JSON object")
    doc.setdefault("format", fmt)
    if doc["format"] is None:
        raise field_error(["body", "file"], f"{name}: not a recording aclab reads (.bag, .zip, .xdf, .csv)")
    try:
        return RigMapping.model_validate(doc)
    except ValidationError as exc:
        err = exc.errors()[0]
        raise field_error(["body", "mapping", *err["loc"]], err["msg"]) from None


@router.post("/recording", response_model=RecordingOut, openapi_extra=_UPLOAD_DOC, responses=errors(411))
async def recording(
    request: Request, db: Database = Depends(get_db), settings: Settings = Depends(get_settings)
) -> dict:
    from backend.interchange.rigs.store import import_recording  # lazy: pyarrow, rosbags (start-up)

    form, upload = await read_upload(request, settings, max_fields=8)
    try:
        name = upload.filename or "upload"
        task = str(form.get("task_id") or "")
        if not (task.isdigit() and len(task) <= 12):
            raise field_error(["body", "task_id"], "is required: the id of the task the recording was made on")
        code = form.get("subject_code")
        mapping = _mapping(form.get("mapping") if isinstance(form.get("mapping"), str) else None, name)
        limits = ImportLimits.from_settings(settings)
        try:
            out = await run_in_threadpool(
                lambda: import_recording(
                    db, upload.file, name, mapping, task_id=int(task), subject_code=code or None, limits=limits
                )
            )
        except InterchangeError as exc:
            field = "task_id" if exc.column == "task_id" else "file"
            field = "subject_code" if exc.reason.startswith("subject_code") else field
            raise field_error(["body", field], str(exc)) from None
        return out
    finally:
        await upload.close()
