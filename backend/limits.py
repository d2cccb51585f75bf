"""Bounds on the work one request may ask for (issue 24; docs/security.md "Bounds on work").

Every list in a request body has a largest length (the OpenAPI document says `maxItems`; a longer list is a
422 naming the field before anything is looked up or stored), lists of ids name each id once, and no
request or command may ask for more worker processes than this machine has CPUs.  A leaf module: it
imports nothing of aclab, so the schemas, the CLI and the job functions can all use it.
"""

from __future__ import annotations

import os

MAX_PROTOCOL_ITEMS = 500  # tasks in one protocol (the thesis protocol has 20)
MAX_MODEL_IDS = 64  # models one evaluation request scores
MAX_SPEC_KEYS = 64  # keys of a task spec (a path spec has 10, a target spec 8)
MAX_TAU = 16  # entries of workspace.tau_max (the Omni has 3 actuated joints)
MAX_POLICY_PARAMS = 16  # keys of an adaptive item's policy_params (device.adaptation has ≤ 5)
MAX_POLICY_LIST = 1000  # numbers in one policy parameter (e.g. "hard" element ids)
MAX_SUBJECT_CODES = 10_000  # subject codes in one dataset selection
MAX_COHORT_SUBJECTS = 200  # virtual subjects in one cohort (the API, the CLI and run_cohort refuse more)
PAGE = 100  # rows of one page of a list endpoint (GET /api/trials, /api/tasks, /api/jobs, …) when no `limit` is given
MAX_PAGE = 1000  # rows one page of a list endpoint returns at most (`limit`); backend/api/paging.py
MAX_TRIAL_IDS = 10_000  # trial ids in one dataset selection (with the codes, one IN list stays below SQLite's 32,766 bound parameters)


def max_workers() -> int:
    """Worker processes one job or command may start: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def workers_problem(n: int) -> str | None:
    """Why `n` worker processes cannot be started here (None: they can)."""
    if n < 1:
        return "must be at least 1"
    if n > max_workers():
        return f"must be at most {max_workers()} (the CPUs of this machine)"
    return None


def duplicate(values) -> tuple[int, int] | None:
    """(first index, repeated index) of the first value listed twice, or None."""
    seen: dict = {}
    for i, v in enumerate(values):
        if v in seen:
            return seen[v], i
        seen[v] = i
    return None
