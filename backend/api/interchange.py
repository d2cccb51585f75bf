"""/api/interchange: a study in and out (docs/interchange.md).

GET  /api/interchange/export?protocol=P | cohort=C | trial_ids=1,2,3 → the study folder as a zip download.
POST /api/interchange/import (multipart, field `file`: a study .zip or one .parquet trial file) → what was
stored.  The upload must declare its Content-Length and stay within ACLAB_IMPORT_MAX_MB (else 411/413,
before any of it is parsed); a bad file is a 422 whose message names the file, column and row, and nothing
is stored (backend/interchange/importer.py checks every file before writing any).  The upload is parsed,
unpacked and checked in a worker thread, never on the event loop, within the caps of ACLAB_IMPORT_MAX_*
(backend/interchange/limits.py).
"""

from __future__ import annotations

import tempfile

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import StreamingResponse
from starlette.background import BackgroundTask

from backend.api.deps import get_db, get_settings, require_operator
from backend.api.openapi_errors import errors
from backend.config import Settings
from backend.db import Database
from backend.interchange.errors import InterchangeError
from backend.interchange.limits import ImportLimits
from backend.schemas import ImportOut, field_error

router = APIRouter(prefix="/api/interchange", tags=["interchange"], dependencies=[Depends(require_operator)])

_UPLOAD_DOC = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "required": ["file"],
                    "properties": {
                        "file": {
                            "type": "string",
                            "format": "binary",
                            "description": "a study .zip (aclab export) or one .parquet trial file",
                        }
                    },
                }
            }
        },
    }
}


@router.get("/export", response_class=StreamingResponse)
def export(
    protocol: str | None = Query(None, max_length=200, description="protocol name or id"),
    cohort: int | None = Query(None, ge=1),
    # ≤ 8000 characters: the whole request line stays within uvicorn's 16 KiB (a longer one is dropped unanswered)
    trial_ids: str | None = Query(None, max_length=8000, description="comma-separated ids"),
    db: Database = Depends(get_db),
):
    ids = None
    if trial_ids is not None:
        try:
            ids = [int(x) for x in trial_ids.split(",") if x.strip()]
        except ValueError:
            raise field_error(["query", "trial_ids"], "must be comma-separated whole numbers") from None
    from backend.interchange.export import write_study_zip  # lazy: pyarrow, not at server start-up

    out = tempfile.SpooledTemporaryFile(max_size=64 << 20)  # a large study goes to disk, not memory
    try:
        write_study_zip(out, database=db, protocol=protocol, cohort=cohort, trial_ids=ids)
    except BaseException as exc:
        out.close()
        if not isinstance(exc, InterchangeError):
            raise
        loc = {"protocol": "protocol", "trial_ids": "trial_ids"}.get(exc.column or "", "selection")
        raise field_error(["query", loc], exc.reason) from None
    size = out.tell()
    out.seek(0)
    return StreamingResponse(
        iter(lambda: out.read(1 << 20), b""),
        media_type="application/zip",
        headers={"Content-Disposition": 'attachment; filename="aclab-study.zip"', "Content-Length": str(size)},
        background=BackgroundTask(out.close),
    )


async def read_upload(request: Request, settings: Settings, max_fields: int = 4):
    """The multipart form of an upload (its Content-Length declared and within ACLAB_IMPORT_MAX_MB, else
    411/413 before any of it is parsed) and its `file` part."""
    limit = int(settings.import_max_mb * 1e6)
    length = request.headers.get("content-length")
    if length is None or not length.isdigit():
        raise HTTPException(411, "the upload must declare its Content-Length")
    if int(length) > limit:
        raise HTTPException(
            413, f"upload of {int(length)} bytes exceeds ACLAB_IMPORT_MAX_MB ({settings.import_max_mb:g} MB)"
        )
    if not request.headers.get("content-type", "").startswith("multipart/form-data"):
        raise field_error(["body", "file"], "send the file as multipart/form-data (field 'file')")
    try:
        form = await request.form(max_files=1, max_fields=max_fields)
    except Exception as exc:  # starlette's MultiPartException / a malformed body  # noqa: BLE001
        raise field_error(["body", "file"], f"malformed multipart body ({exc})") from None
    upload = form.get("file")
    if upload is None or isinstance(upload, str):
        raise field_error(["body", "file"], "is required (the file to import)")
    return form, upload


@router.post("/import", response_model=ImportOut, openapi_extra=_UPLOAD_DOC, responses=errors(411))
async def import_study(
    request: Request, db: Database = Depends(get_db), settings: Settings = Depends(get_settings)
) -> dict:
    from backend.interchange.importer import import_upload  # lazy: pyarrow, not at server start-up

    _, upload = await read_upload(request, settings)
    name = upload.filename or "upload"
    try:
        return await run_in_threadpool(import_upload, db, upload.file, name, ImportLimits.from_settings(settings))
    except InterchangeError as exc:
        raise field_error(["body", "file"], str(exc)) from None
    finally:
        await upload.close()
