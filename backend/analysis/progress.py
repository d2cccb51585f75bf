"""What a job function reports as it goes: `progress(fraction in [0, 1], message)` (backend/jobs.py passes
one that writes the job's row); `no_progress` where nobody listens."""

from __future__ import annotations

from collections.abc import Callable

Progress = Callable[[float, str], None]


def no_progress(fraction: float, message: str = "") -> None:
    pass


def scaled(progress: Progress, base: float, span: float, *, prefix: str = "") -> Progress:
    """`progress` seen from a part of the work: fraction f → base + span·f, messages prefixed with `prefix`."""

    def part(fraction: float, message: str = "") -> None:
        progress(base + span * fraction, prefix + message)

    return part
