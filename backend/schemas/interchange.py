"""Schemas of /api/interchange (study import; the export is a zip download)."""

from __future__ import annotations

from pydantic import Field

from backend.schemas.common import Out

__all__ = ["ImportOut", "SkippedFile"]


class SkippedFile(Out):
    """A file not imported because its samples are already stored (same content hash)."""

    file: str
    trial_id: int | None  # the stored trial it duplicates (None: a duplicate within the same upload)
    reason: str


class ImportOut(Out):
    """What an import stored: one trial per file, source "imported"."""

    trials: int
    trial_ids: list[int]
    samples: int
    derived: list[str]
    skipped: list[SkippedFile] = []
    warnings: list[str] = Field(
        default_factory=list, description="files of the study not imported (outside the manifest), one line each"
    )
