"""A report's files in the store (issue 29 §2), so every station serves every report: the report job writes
them into its folder as before (models.report.write_report), then `store_files` copies each file — index.html,
report.pdf, report.zip, the CSV tables, the figures and scripts the HTML links to — into `report_files` (name →
sha256) and `report_blobs` (the bytes, once however many reports share them: the plotting library's script is
the same in every report).  `read_file` serves them; a report built before this (files only in one station's
folder) is still served from that folder where it exists."""

from __future__ import annotations

import hashlib
import mimetypes
from pathlib import Path
from typing import cast

from sqlalchemy import CursorResult, delete, select
from sqlalchemy.orm import Session

from backend.db.engine import Store
from backend.db.models import ReportBlob, ReportFile

MEDIA_TYPES = {".csv": "text/csv", ".json": "application/json", ".js": "text/javascript", ".svg": "image/svg+xml"}


def media_type(name: str) -> str:
    suffix = Path(name).suffix.lower()
    return MEDIA_TYPES.get(suffix) or mimetypes.guess_type(name)[0] or "application/octet-stream"


def store_files(store: Store, report_id: int, folder: str | Path) -> list[str]:
    """Copy every file under `folder` into the store as report `report_id`'s (replacing what it had);
    returns the names, relative to the folder (posix)."""
    folder = Path(folder)
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    names = []
    with store.session() as s, s.begin():
        s.execute(delete(ReportFile).where(ReportFile.report_id == int(report_id)))
        for path in files:
            data = path.read_bytes()
            digest = hashlib.sha256(data).hexdigest()
            if s.get(ReportBlob, digest) is None:
                s.add(ReportBlob(sha256=digest, size=len(data), data=data))
                s.flush()
            name = path.relative_to(folder).as_posix()
            s.add(ReportFile(report_id=int(report_id), name=name, media_type=media_type(name), sha256=digest))
            names.append(name)
    return names


def read_file(s: Session, report_id: int, name: str) -> tuple[bytes, str] | None:
    """(bytes, media type) of a report's file from the store, or None if it has no such file there."""
    row = s.execute(
        select(ReportBlob.data, ReportFile.media_type)
        .join(ReportFile, ReportFile.sha256 == ReportBlob.sha256)
        .where(ReportFile.report_id == int(report_id), ReportFile.name == name)
    ).first()
    return None if row is None else (bytes(row[0]), row[1])


def has_files(s: Session, report_id: int) -> bool:
    return s.scalar(select(ReportFile.id).where(ReportFile.report_id == int(report_id)).limit(1)) is not None


def drop_unused_blobs(s: Session) -> int:
    """Delete the blobs no report holds any more (after a report is deleted)."""
    used = select(ReportFile.sha256)
    res = cast(CursorResult, s.execute(delete(ReportBlob).where(ReportBlob.sha256.not_in(used))))
    return res.rowcount or 0  # a DML statement's result is a CursorResult
