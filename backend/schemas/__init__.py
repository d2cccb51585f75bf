"""Pydantic schemas of the HTTP service (docs/contracts.md "SERVICE CONTRACT"), SI units in every body, split
by area: common (errors, jobs), design (workspace, tasks, protocols, subjects, sessions, trials), runner
(live sessions, demo), analysis (datasets, models, evaluations, reports), sweeps.  Every route declares one of these
as its response model (tests/unit/test_architecture.py)."""

from backend.schemas.analysis import *  # noqa: F401,F403
from backend.schemas.common import *  # noqa: F401,F403
from backend.schemas.common import field_error, loc_of  # noqa: F401
from backend.schemas.design import *  # noqa: F401,F403
from backend.schemas.interchange import *  # noqa: F401,F403
from backend.schemas.runner import *  # noqa: F401,F403
from backend.schemas.sweeps import *  # noqa: F401,F403
