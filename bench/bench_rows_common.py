"""What docs/benchmarks.md's bench rows share (bench/render_bench_rows.py): the goals, the parse helpers and the
error a changed bench output raises."""

from __future__ import annotations

import re

GOAL_FAST_X, GOAL_E2E_X, GOAL_LAG_MS, GOAL_COHORT_S = 500.0, 200.0, 10.0, 20.0


class ShapeError(ValueError):
    """A committed bench output no longer has a figure the row needs."""


def _num(pattern: str, text: str, source: str) -> float:
    m = re.search(pattern, text)
    if m is None:
        raise ShapeError(f"{source}: no match for {pattern!r} (re-run the bench)")
    return float(m.group(1).replace(",", ""))


def _yes(ok: bool) -> str:
    return "yes" if ok else "**no**"
