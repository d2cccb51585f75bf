"""Shared pieces of the service schemas: `field_error`, which raises FastAPI's own 422 shape
{"detail": [{"loc", "msg", "type"}]} for errors found after parsing (task/workspace validation, unknown ids in
a body), and the strict input base (unknown fields are an error)."""

from __future__ import annotations

from typing import Any, Literal

from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel, ConfigDict, Field


def loc_of(field: str) -> list[str | int]:
    """ "tau_max.0" → ["tau_max", 0]."""
    return [int(p) if p.isascii() and p.isdigit() else p for p in str(field).split(".") if p != ""]


def field_error(loc: list[str | int], msg: str, type_: str = "value_error") -> RequestValidationError:
    """A RequestValidationError (HTTP 422) naming `loc`; raise it from an endpoint."""
    return RequestValidationError([{"loc": tuple(loc), "msg": msg, "type": type_}])


class In(BaseModel):
    model_config = ConfigDict(extra="forbid")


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
    servo: Literal["warm", "warming"] = Field(
        description='"warm": a servo process is ready, a trial starts within milliseconds; "warming": the next '
        "trial waits for one to finish its warm-up (seconds after the server starts)"
    )


class SignedOut(Out):
    signed_out: bool
