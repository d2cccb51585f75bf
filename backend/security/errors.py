"""Error rendering that cannot fail: 422 bodies without NaN/Infinity (invalid JSON), lone surrogates or
huge echoed inputs; database pool exhaustion → 503 + Retry-After; a write the store refused → 507 (disk
full) or 503 + Retry-After (busy — SQLite's "database is locked", PostgreSQL's lock timeout — or
unreachable); integers the database cannot hold, strings it cannot encode, text with a NUL character and a
body FastAPI cannot parse (nested too deeply, not UTF-8) → 422 instead of a 500 or a 400."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.db.store_errors import MESSAGES, StoreRefused, kind_of
from backend.db.text_guard import NulInText
from backend.security.wording import people_msg

MAX_ECHO = 200  # characters of an offending input a 422 may echo (longer inputs are left out)
RETRY_AFTER_S = 1


def _finite(v: Any) -> Any:
    """JSON-safe copy: non-finite floats become strings, containers are walked (depth-limited)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else repr(v)
    if isinstance(v, dict):
        return {str(k): _finite(x) for k, x in list(v.items())[:50]}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in list(v)[:50]]
    if isinstance(v, (str, int, bool)) or v is None:
        return v
    return str(v)


def _short_input(v: Any) -> tuple[bool, Any]:
    """(keep, value): an input is echoed only when its JSON text is short."""
    try:
        text = json.dumps(_finite(v), ensure_ascii=True, allow_nan=False)
    except (TypeError, ValueError, RecursionError):
        return False, None
    return (len(text) <= MAX_ECHO), _finite(v)


def safe_errors(errors: Sequence[Any]) -> list[dict]:
    out = []
    for e in list(errors)[:50]:
        d: dict[str, Any] = {
            "loc": [p if isinstance(p, int) else str(p) for p in e.get("loc", ())],
            "msg": people_msg(e)[:1000],
            "type": str(e.get("type", "value_error")),
        }
        if "input" in e:
            keep, val = _short_input(e["input"])
            if keep:
                d["input"] = val
        if e.get("ctx"):
            d["ctx"] = {str(k): str(x)[:200] for k, x in e["ctx"].items()}
        out.append(d)
    return out


def json_response(status: int, content: Any, headers: dict | None = None) -> Response:
    """ASCII-escaped JSON (a lone surrogate cannot break the UTF-8 encoding), never NaN."""
    body = json.dumps(_finite(content), ensure_ascii=True, allow_nan=False, separators=(",", ":"))
    return Response(body, status_code=status, media_type="application/json", headers=headers)


# Starlette types a handler as taking any Exception: each narrows to the class it is installed for.
async def _validation(_request: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestValidationError)
    return json_response(422, {"detail": safe_errors(exc.errors())})


async def _pool_timeout(_request: Request, _exc: Exception) -> Response:
    return json_response(
        503,
        {"detail": "the server is busy (no database connection free); retry shortly"},
        headers={"Retry-After": str(RETRY_AFTER_S)},
    )


async def _nul(_request: Request, exc: Exception) -> Response:
    return json_response(422, {"detail": [{"loc": ["request"], "type": "string_nul", "msg": str(exc)}]})


UNPARSABLE = {  # why FastAPI could not parse a body (its 400 "There was an error parsing the body")
    RecursionError: ("json_too_deep", "the JSON body is nested too deeply"),
    UnicodeDecodeError: ("body_not_utf8", "the body is not valid UTF-8 text"),
}


async def _http(request: Request, exc: Exception) -> Response:
    """FastAPI's own answer, except for a body it could not parse (its 400, caused by a too deep JSON
    body, text that is not UTF-8, a broken multipart form): that is a 422 naming the body and the reason."""
    assert isinstance(exc, StarletteHTTPException)
    if exc.status_code == 400 and exc.__cause__ is not None and exc.detail == "There was an error parsing the body":
        kind, msg = next(
            (v for k, v in UNPARSABLE.items() if isinstance(exc.__cause__, k)),
            ("body_unparsable", f"the body could not be parsed ({type(exc.__cause__).__name__})"),
        )
        return json_response(422, {"detail": [{"loc": ["body"], "type": kind, "msg": msg}]})
    return await http_exception_handler(request, exc)


async def _overflow(_request: Request, exc: Exception) -> Response:
    return json_response(
        422,
        {
            "detail": [
                {
                    "loc": ["request"],
                    "type": "int_out_of_range",
                    "msg": f"a number is out of the storable range ({str(exc)[:120]})",
                }
            ]
        },
    )


async def _unencodable(_request: Request, _exc: Exception) -> Response:
    return json_response(
        422,
        {
            "detail": [
                {"loc": ["request"], "type": "string_unicode", "msg": "text must be valid Unicode (no lone surrogates)"}
            ]
        },
    )


async def _store_refused(_request: Request, exc: Exception) -> Response:
    """A write the store refused: 507 when its disk is full, 503 + Retry-After when it is busy or gone
    (backend/db/store_errors.py); anything else stays a 500."""
    kind = kind_of(exc)
    if kind is None:
        return json_response(500, {"detail": "internal error (the store failed; see the server log)"})
    msg = str(exc) if isinstance(exc, StoreRefused) else MESSAGES[kind]
    if kind == "full":
        return json_response(507, {"detail": msg})
    return json_response(503, {"detail": msg}, headers={"Retry-After": str(RETRY_AFTER_S)})


async def _queue_full(_request: Request, exc: Exception) -> Response:
    return json_response(429, {"detail": str(exc)}, headers={"Retry-After": "10"})


def install_handlers(app: FastAPI) -> None:
    from backend.jobs import JobQueueFull

    app.add_exception_handler(JobQueueFull, _queue_full)
    app.add_exception_handler(RequestValidationError, _validation)
    app.add_exception_handler(PoolTimeout, _pool_timeout)
    app.add_exception_handler(StoreRefused, _store_refused)
    app.add_exception_handler(OperationalError, _store_refused)
    app.add_exception_handler(NulInText, _nul)
    app.add_exception_handler(StarletteHTTPException, _http)
    app.add_exception_handler(OverflowError, _overflow)
    app.add_exception_handler(UnicodeEncodeError, _unencodable)
