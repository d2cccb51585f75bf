"""The error of an analysis request that cannot be served, naming the offending input: raised by the
analysis chain (backend/analysis/) and by the runner's adaptive setting checks (backend/runner/adaptive_link.py),
answered as a 422 naming `field` by the API and as a CLI message.  A leaf: the runner reports it without
importing backend.analysis."""

from __future__ import annotations


class AnalysisError(ValueError):
    """A request that cannot be served; `field` names the offending input."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field, self.reason = field, reason
