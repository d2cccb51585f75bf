"""schemathesis over the whole OpenAPI document of a real server, the operator signed in (issue 14: 13 585
requests gave 28 × 5xx on 7 operations; issue 24: ~25 operations answered statuses they did not document).

Checks: not_a_server_error (no 5xx), the conformance checks — status_code_conformance (every status is
documented), content_type_conformance, response_headers_conformance (documented headers such as
Retry-After are sent), response_schema_conformance (bodies match their documented schema) — and
negative_data_rejection (data the schema forbids is refused with a 4xx).  Both positive data (fits the
schema) and negative data (does not) are generated for every operation.

The operations that start background work (cohorts, sweeps, datasets, training, evaluations, reports, the
demo's servo process) are included with small bounds: their positive cases come from a copy of the document
whose numbers are capped at 2 (or their minimum) and lists at 2 items (their negative cases from the real
document), the server queues at most one job
(ACLAB_MAX_QUEUED_JOBS=1: a second is the documented 429) and every job a case starts is cancelled at once,
so the run stays quick.  Left out: POST /api/auth/logout only (it would end the signed-in run).
Bounded: a fixed seed, MAX_EXAMPLES per operation and mode, no shrinking."""

from __future__ import annotations

import json
import re
from types import SimpleNamespace

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, seed, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.checks import (
    content_type_conformance,
    negative_data_rejection,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from tests.support import live_server, operator_client

MAX_EXAMPLES = 8
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    negative_data_rejection,
]
STARTS_WORK = re.compile(r"^/api/(simulate|sweeps|datasets|training|evaluations|reports|demo/start)$")
SMALL = 2  # the largest number / list length a job-starting body may ask for in this run

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """The module's own server: at most one queued job, so a second job-starting case gets the 429."""
    with live_server(tmp_path_factory.mktemp("st"), extra_env={"ACLAB_MAX_QUEUED_JOBS": "1"}, wait_servo=False) as p:
        yield p


def _small(schema, comps: dict, seen: set) -> None:
    """Cap the numbers at SMALL (or their minimum) and the lists at SMALL items, in place, refs followed."""
    if isinstance(schema, list):
        for s in schema:
            _small(s, comps, seen)
        return
    if not isinstance(schema, dict):
        return
    ref = schema.get("$ref")
    if ref and ref not in seen:
        seen.add(ref)
        _small(comps[ref.rsplit("/", 1)[-1]], comps, seen)
    if "maximum" in schema:
        lo = schema.get("minimum", schema.get("exclusiveMinimum", 0))
        cap = max(lo, SMALL) if "exclusiveMinimum" not in schema else max(lo + 1, SMALL)
        schema["maximum"] = min(schema["maximum"], cap)
    if "maxItems" in schema:
        schema["maxItems"] = min(schema["maxItems"], max(schema.get("minItems", 0), SMALL))
    for v in schema.values():
        _small(v, comps, seen)


def _cancel_jobs(client: httpx.Client) -> None:
    for job in client.get("/api/jobs", params={"active": True, "limit": 200}).json():
        client.post(f"/api/jobs/{job['id']}/cancel")


def _load(raw: dict, base_url: str):
    schema = schemathesis.openapi.from_dict(raw).exclude(path="/api/auth/logout")
    schema.config.update(base_url=base_url)
    return schema


@pytest.fixture(scope="module")
def api(server):
    """The server's document as it is (`full`), and the job-starting operations of a copy whose numbers and
    lists are capped (`small`: their positive cases; negative data comes from the real document, so a
    value above a test-only cap is never taken for one the server should refuse)."""
    client = operator_client(server.base_url)
    raw = client.get("/openapi.json").json()
    capped = json.loads(json.dumps(raw))
    for path, ops in capped["paths"].items():
        if STARTS_WORK.match(path) and "post" in ops:
            _small(ops["post"].get("requestBody", {}), capped["components"]["schemas"], set())
    small = {r.ok().label: r.ok() for r in _load(capped, server.base_url).get_all_operations()}
    yield SimpleNamespace(
        full=_load(raw, server.base_url),
        small=small,
        cookie="; ".join(f"{k}={v}" for k, v in client.cookies.items()),
        client=client,
    )
    _cancel_jobs(client)
    client.post("/api/demo/stop")
    client.close()


def test_api_conforms_and_never_answers_5xx(api):
    """One bounded hypothesis run per operation and generation mode (schemathesis' pytest plugin does not
    support pytest 9); every failure is collected and reported together."""
    failures, n_ops, n_cases, n_jobs = [], 0, [0], [0]
    for result in api.full.get_all_operations():
        full = result.ok()
        n_ops += 1
        starts_work = full.method.upper() == "POST" and bool(STARTS_WORK.match(full.path))
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
            op = api.small[full.label] if starts_work and mode == GenerationMode.POSITIVE else full

            @given(case=op.as_strategy(generation_mode=mode))
            @seed(24)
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
                try:
                    response = case.call(headers={"Cookie": api.cookie}, timeout=60)
                finally:
                    if starts_work:  # noqa: B023 (run() is called in this iteration) — the case's job ends now
                        n_jobs[0] += 1
                        _cancel_jobs(api.client)
                case.validate_response(response, checks=CHECKS)

            try:
                run()
            except Unsatisfiable:  # nothing in the operation can be made invalid (no parameters, no body)
                assert mode == GenerationMode.NEGATIVE, full.label
            except (KeyboardInterrupt, SystemExit):
                raise
            except BaseException as exc:  # collected (schemathesis' FailureGroup too): one report in all
                failures.append(f"{full.label} [{mode.value}]: {str(exc)[:1500]}")
    print(f"schemathesis: {n_ops} operations, {n_cases[0]} cases ({n_jobs[0]} job-starting), {len(failures)} failing")
    assert n_ops > 80
    assert n_jobs[0] >= 7 * MAX_EXAMPLES  # the job-starting operations ran too
    assert not failures, "\n\n".join(failures)
