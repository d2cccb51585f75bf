"""schemathesis over the whole OpenAPI document of a real server, the operator signed in (issue 14: 13 585
requests gave 28 × 5xx on 7 operations).  Checks enabled: not_a_server_error (no 5xx),
status_code_conformance (every status is documented), content_type_conformance and
response_schema_conformance (bodies match their documented schema).  Bounded: a fixed seed,
MAX_EXAMPLES per operation, no shrinking.  Left out: POST /api/auth/logout (it would end the signed-in
run) and the operations that start background work (cohorts, sweeps, datasets, training, evaluations, reports,
the demo's servo process) — their validation is covered by tests/hardening/test_jobs.py."""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, seed, settings
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
)

from tests.support import operator_client

MAX_EXAMPLES = 12
CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance, response_schema_conformance]
STARTS_WORK = r"^/api/(simulate|sweeps|datasets|training|evaluations|reports|demo/start)$"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def api(server):
    with operator_client(server.base_url) as c:
        cookie = "; ".join(f"{k}={v}" for k, v in c.cookies.items())
    schema = schemathesis.openapi.from_url(server.base_url + "/openapi.json")
    schema = schema.exclude(path="/api/auth/logout").exclude(method="POST", path_regex=STARTS_WORK)
    schema.cookie = cookie  # type: ignore[attr-defined]
    return schema


def test_api_conforms_and_never_answers_5xx(api):
    """One bounded hypothesis run per operation (schemathesis' pytest plugin does not support pytest 9);
    every failure is collected and reported together."""
    failures, n_ops, n_cases = [], 0, [0]
    for result in api.get_all_operations():
        op = result.ok()
        n_ops += 1

        @given(case=op.as_strategy())
        @seed(14)
        @settings(
            max_examples=MAX_EXAMPLES,
            deadline=None,
            derandomize=True,
            database=None,
            phases=[Phase.explicit, Phase.generate],
            suppress_health_check=list(HealthCheck),
        )
        def run(case):
            n_cases[0] += 1
            case.call_and_validate(headers={"Cookie": api.cookie}, checks=CHECKS, timeout=60)

        try:
            run()
        except Exception as exc:  # collected: one report for every operation
            failures.append(f"{op.label}: {str(exc)[:1500]}")
    print(f"schemathesis: {n_ops} operations, {n_cases[0]} cases, {len(failures)} failing operations")
    assert n_ops > 40
    assert not failures, "\n\n".join(failures)
