"""The error answers in the OpenAPI document (issue 14): every operation lists the 4xx/5xx it can give,
each with the body {"detail": …}: 401/403 on operator routes (require_operator), 404 where the path names
a resource, 409 on state-changing operations (a conflict with what is stored), 413 where a body is
taken, 422 everywhere (validation, with FastAPI's HTTPValidationError shape), 429 on sign-in and on the
operations that queue a job, 503 + Retry-After where the store is used (no free connection)."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi.routing import APIRoute

from backend.api.deps import get_db_session, require_operator

ERROR = {"$ref": "#/components/schemas/ErrorOut"}
QUEUES_A_JOB = {
    ("post", "/api/simulate"),
    ("post", "/api/datasets"),
    ("post", "/api/training"),
    ("post", "/api/evaluations"),
    ("post", "/api/reports"),
    ("post", "/api/auth/login"),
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
        for method in route.methods:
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
                r.setdefault("429", _resp("too many jobs waiting / too many wrong passwords (Retry-After)"))
            if get_db_session in calls:
                r.setdefault("503", _resp("no database connection free (Retry-After)"))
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

    app.openapi = openapi
