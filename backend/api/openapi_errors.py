"""The error answers in the OpenAPI document (issue 14): every operation lists the 4xx/5xx it can give,
each with the body {"detail": …}: 401/403 on operator routes (require_operator), 404 where the path names
a resource, 409 on state-changing operations (a conflict with what is stored), 413 where a body is
taken, 422 everywhere (validation, with FastAPI's HTTPValidationError shape), 429 on sign-in and on the
operations that queue a job, 503 + Retry-After where the store is used (no free connection)."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi.routing import APIRoute

from backend.api.deps import get_db, get_db_session, get_session_manager, require_operator

ERROR = {"$ref": "#/components/schemas/ErrorOut"}
QUEUES_A_JOB = {
    ("post", "/api/simulate"),
    ("post", "/api/datasets"),
    ("post", "/api/training"),
    ("post", "/api/evaluations"),
    ("post", "/api/reports"),
    ("post", "/api/auth/login"),
    ("post", "/api/sweeps"),
}


def _calls(dependant) -> set:
    out = set()
    for d in dependant.dependencies:
        out.add(d.call)
        out |= _calls(d)
    return out


def _routes(routes, prefix: str = ""):
    """Every route, also inside included routers (FastAPI includes them lazily)."""
    for r in routes:
        inner = getattr(r, "original_router", None)
        if inner is not None:
            yield from _routes(inner.routes, prefix + inner.prefix)
        else:
            yield prefix, r


def _resp(description: str) -> dict:
    return {"description": description, "content": {"application/json": {"schema": ERROR}}}


RETRY_AFTER = {"Retry-After": {"description": "seconds to wait before retrying", "schema": {"type": "integer"}}}
WHY = {
    404: "a stored row the request names (in the path or the body) does not exist",
    409: "conflicts with the stored or live state",
    411: "the upload does not declare its Content-Length",
    429: "too many waiting jobs or wrong passwords: retry after Retry-After s",
}


def errors(*codes: int) -> dict:
    """`responses=` for a route that can answer these statuses beyond the generic rules below (e.g. 404 for
    an id in the body, 409 from a GET); the one place their descriptions are written."""
    out = {}
    for code in codes:
        r = _resp(WHY[code])
        if code == 429:
            r["headers"] = RETRY_AFTER
        out[code] = r
    return out


def document_errors(app: FastAPI, spec: dict) -> dict:
    spec.setdefault("components", {}).setdefault("schemas", {})["ErrorOut"] = {
        "title": "ErrorOut",
        "type": "object",
        "required": ["detail"],
        "properties": {"detail": {"description": "a message, or a list of {loc, msg, type} (422)"}},
    }
    for prefix, route in _routes(app.routes):
        if not isinstance(route, APIRoute) or not route.include_in_schema:
            continue
        calls, path = _calls(route.dependant), prefix + route.path_format
        if path not in spec["paths"]:
            path = route.path_format
        for method in route.methods or ():
            op = spec["paths"].get(path, {}).get(method.lower())
            if op is None:
                continue
            r = op.setdefault("responses", {})
            if require_operator in calls:
                r.setdefault("401", _resp("operator sign-in required"))
                r.setdefault("403", _resp("this browser holds a subject session, not the operator's"))
            if "{" in path:
                r.setdefault("404", _resp("no such resource"))
            if method in ("POST", "PUT", "PATCH", "DELETE"):
                r.setdefault("409", _resp("conflicts with the stored state"))
            if "requestBody" in op:
                r.setdefault("413", _resp("request body too large"))
            r.setdefault(
                "422",
                {
                    "description": "Validation Error",
                    "content": {"application/json": {"schema": {"$ref": "#/components/schemas/HTTPValidationError"}}},
                },
            )
            if (method.lower(), path) in QUEUES_A_JOB:
                r.setdefault("429", errors(429)[429])
            if calls & {get_db_session, get_db, get_session_manager}:  # it reaches the store
                r.setdefault(
                    "503",
                    {**_resp("the store is busy: no connection free, or a lock held too long"), "headers": RETRY_AFTER},
                )
    spec["components"]["schemas"].setdefault(
        "HTTPValidationError",
        {
            "title": "HTTPValidationError",
            "type": "object",
            "properties": {
                "detail": {
                    "title": "Detail",
                    "type": "array",
                    "items": {"$ref": "#/components/schemas/ValidationError"},
                }
            },
        },
    )
    spec["components"]["schemas"].setdefault(
        "ValidationError",
        {
            "title": "ValidationError",
            "type": "object",
            "required": ["loc", "msg", "type"],
            "properties": {
                "loc": {"type": "array", "items": {"anyOf": [{"type": "string"}, {"type": "integer"}]}},
                "msg": {"type": "string"},
                "type": {"type": "string"},
            },
        },
    )
    return spec


def install(app: FastAPI) -> None:
    def openapi() -> dict:
        if app.openapi_schema is None:
            spec = get_openapi(title=app.title, version=app.version, routes=app.routes, description=app.description)
            app.openapi_schema = document_errors(app, spec)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]  # FastAPI's documented way to customise the schema
