"""Schemas of /api/interchange (study import; the export is a zip download)."""

from __future__ import annotations

from backend.schemas.common import Out

__all__ = ["ImportOut"]


class ImportOut(Out):
    """What an import stored: one trial per file, source "imported"."""

    trials: int
    trial_ids: list[int]
    samples: int
    derived: list[str]
