"""Issue 31: the faster report writes the same figures as the report before it.  tests/unit/report_digest.py
builds a small report on a real SQLite store; its digest (SHA-256 of every CSV and of study.json, the run's
names left out) must equal tests/unit/reference/report_digest.json, written by main's report code before the
speed-ups — with the report job's process pool and with everything in one process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.unit.report_digest import build, digest

pytestmark = pytest.mark.slow  # a 6-subject store, one StNN fit per task and two reports (≈ 15 s)

REFERENCE = json.loads((Path(__file__).parent / "reference" / "report_digest.json").read_text())


def _differing(got: dict) -> list[str]:
    return sorted(k for k in set(got) | set(REFERENCE) if got.get(k) != REFERENCE.get(k))


@pytest.mark.parametrize("workers", [2, 1])
def test_report_figures_equal_the_reference(tmp_path, workers):
    folder = build(tmp_path, workers=workers)
    assert _differing(digest(folder)) == []
    html = (folder / "index.html").read_text(encoding="utf-8")
    assert "cdn." not in html and "https://" not in html  # every asset from the report's own folder
