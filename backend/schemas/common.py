"""Shared pieces of the service schemas: `field_error`, which raises FastAPI's own 422 shape
{"detail": [{"loc", "msg", "type"}]} for errors found after parsing (task/workspace validation, unknown ids in
a body); `Body`, the base of every request body (no NUL character in any text, at any depth: SQLite would
store it and PostgreSQL refuses it, so it is a 422 naming the field on every backend), and `In`, the strict
one (unknown fields are an error too); `IdList`, a bounded list of ids that names each id once."""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

from fastapi.exceptions import RequestValidationError
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError, ValidationError

from backend.limits import duplicate

NUL_MESSAGE = "text must not contain a NUL character (\\u0000)"


def loc_of(field: str) -> list[str | int]:
    """ "tau_max.0" → ["tau_max", 0]."""
    return [int(p) if p.isascii() and p.isdigit() else p for p in str(field).split(".") if p != ""]


def field_error(loc: list[str | int], msg: str, type_: str = "value_error") -> RequestValidationError:
    """A RequestValidationError (HTTP 422) naming `loc`; raise it from an endpoint."""
    return RequestValidationError([{"loc": tuple(loc), "msg": msg, "type": type_}])


def nul_path(value: Any) -> tuple | None:
    """The location of the first text (a string, or a key of an object) holding a NUL in a parsed JSON
    value, or None.  The C encoder answers "none" for a whole body at once (a NUL is written "\\u0000"; a
    literal backslash-u0000 only costs the walk); the walk is iterative, so nesting cannot overflow it."""
    try:
        if "\\u0000" not in json.dumps(value, default=repr, check_circular=False):
            return None
    except (TypeError, ValueError, RecursionError):
        pass
    stack: list[tuple[tuple, Any]] = [((), value)]
    while stack:
        loc, v = stack.pop()
        if isinstance(v, str):
            if "\x00" in v:
                return loc
        elif isinstance(v, dict):
            for k, x in v.items():
                if isinstance(k, str) and "\x00" in k:
                    return (*loc, k)
                stack.append(((*loc, k), x))
        elif isinstance(v, (list, tuple)):
            stack.extend(((*loc, i), x) for i, x in enumerate(v))
    return None


def _fail(loc: tuple, type_: str, message: str, input_: Any, ctx: dict | None = None) -> ValidationError:
    """A ValidationError at `loc` (raised inside a validator, pydantic prefixes the field's own location)."""
    err = PydanticCustomError(type_, message, ctx) if ctx else PydanticCustomError(type_, message)
    return ValidationError.from_exception_data("body", [InitErrorDetails(type=err, loc=loc, input=input_)])


class Body(BaseModel):
    """Base of every request body (tests/unit/test_architecture.py checks the routes): a NUL character in
    any text of the body is a 422 naming where it is, before any field is looked at."""

    @model_validator(mode="before")
    @classmethod
    def _no_nul(cls, data: Any) -> Any:
        loc = nul_path(data)
        if loc is not None:
            raise _fail(loc, "string_nul", NUL_MESSAGE, "…")
        return data


class In(Body):
    model_config = ConfigDict(extra="forbid")


def _unique(what: str):
    def check(values: list) -> list:
        dup = duplicate(values)
        if dup is not None:
            first, again = dup
            raise _fail(
                (again,),
                "duplicate_id",
                "{what} {value} is listed twice (items {first} and {again}); name each once",
                values[again],
                {"what": what, "value": values[again], "first": first, "again": again},
            )
        return values

    return check


def IdList(max_items: int, what: str = "id", item: Any = int, min_items: int = 0) -> Any:
    """list[item] of at most `max_items` entries, each listed once (`uniqueItems` in the schema); a repeat
    is a 422 at its index ("model 3 is listed twice (items 0 and 2)")."""
    return Annotated[
        list[item],
        Field(min_length=min_items, max_length=max_items, json_schema_extra={"uniqueItems": True}),
        AfterValidator(_unique(what)),
    ]


class Out(BaseModel):
    """Base of the response bodies built from plain dicts (routes declare `response_model_exclude_unset`, so
    a key the dict leaves out stays out of the JSON)."""

    model_config = ConfigDict(protected_namespaces=())


class JobOut(Out):
    """A background job of any station of the lab (backend/jobs.py Job, table `jobs`: backend/job_store.py)."""

    id: str
    kind: str
    status: Literal["queued", "running", "done", "failed", "cancelled", "interrupted"] = Field(
        description="interrupted: the station running it stopped (restarted, or no heartbeat for 15 s)"
    )
    progress: float
    message: str
    result: Any = None
    error: str | None = None
    created: float = Field(description="s since the epoch, on the database's clock")
    finished: float | None = None
    error_message: str | None = Field(None, description="first line of `error` (analysis jobs)")
    station: str | None = Field(None, description="the station (server) that runs the job (ACLAB_STATION)")
    owner: str | None = Field(None, description="the server process that runs it")
    target: dict[str, Any] = Field({}, description="what it works on: ids and settings (cohort_id, sweep_id, …)")
    cancel_requested: bool = Field(False, description="a cancel was asked at another station; its owner ends it")


class HealthOut(Out):
    status: str
    service: str
    servo: Literal["warm", "warming", "cold"] = Field(
        description='"warm": a servo process is ready, a trial starts within milliseconds; "warming": the next '
        'trial waits for one to finish its warm-up (seconds after the server starts); "cold": none is warming '
        "(ACLAB_SERVO_PREWARM=0 and no trial yet): the next trial starts one and waits for its warm-up"
    )


class SignedOut(Out):
    signed_out: bool
