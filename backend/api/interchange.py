"""/api/interchange: a study in and out (docs/interchange.md).

GET  /api/interchange/export?protocol=P | cohort=C | trial_ids=1,2,3 → the study folder as a zip download.
POST /api/interchange/import (multipart, field `file`: a study .zip or one .parquet trial file) → what was
stored.  The upload must declare its Content-Length and stay within ACLAB_IMPORT_MAX_MB (else 411/413,
before any of it is parsed); a bad file is a 422 whose message names the file, column and row, and nothing
is stored (backend/interchange/importer.py checks every file before writing any).
"""

from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Query, Request, Response
from fastapi.concurrency import run_in_threadpool

from backend.api.deps import get_db, get_settings, require_operator
from backend.api.openapi_errors import errors
from backend.config import Settings
from backend.db import Database
from backend.interchange.export import study_zip
from backend.interchange.importer import import_items, zip_items
from backend.interchange.trial_file import InterchangeError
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


@router.get("/export", response_class=Response)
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
    try:
        data = study_zip(db, protocol=protocol, cohort=cohort, trial_ids=ids)
    except InterchangeError as exc:
        loc = {"protocol": "protocol", "trial_ids": "trial_ids"}.get(exc.column or "", "selection")
        raise field_error(["query", loc], exc.reason) from None
    return Response(
        data, media_type="application/zip", headers={"Content-Disposition": 'attachment; filename="aclab-study.zip"'}
    )


@router.post("/import", response_model=ImportOut, openapi_extra=_UPLOAD_DOC, responses=errors(411))
async def import_study(
    request: Request, db: Database = Depends(get_db), settings: Settings = Depends(get_settings)
) -> dict:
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
        form = await request.form(max_files=1, max_fields=4)
    except Exception as exc:  # starlette's MultiPartException / a malformed body  # noqa: BLE001
        raise field_error(["body", "file"], f"malformed multipart body ({exc})") from None
    upload = form.get("file")
    if upload is None or isinstance(upload, str):
        raise field_error(["body", "file"], "is required (a .zip study or a .parquet trial file)")
    name = upload.filename or "upload"
    data = await upload.read()
    try:
        if name.endswith(".zip"):
            items, subjects = zip_items(data, name)
        elif name.endswith(".parquet"):
            items, subjects = [(name, lambda: data)], {}
        else:
            raise InterchangeError(name, "must be a .zip study or a .parquet trial file")
        return await run_in_threadpool(import_items, db, items, subjects)
    except InterchangeError as exc:
        raise field_error(["body", "file"], str(exc)) from None
