"""Schemas of /api/sweeps (backend/sweeps.py): the grid in SI units (tube radius m, stiffness N/m), the
stored sweep with its points and report rows."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field

from backend.schemas.common import In, Out
from device.tasks.fields import MAX_K
from device.virtual.params import PRESETS
from models.evaluation.bootstrap import B_MAX, B_MIN
from models.registry import DEFAULT_CLASSIFIERS

__all__ = ["SweepIn", "SweepStarted", "SweepSummary", "SweepPointOut", "SweepOut"]

# a sweep's bounds, declared here (the schema refuses first; backend/sweeps.py checks the same for the CLI)
MAX_POINTS = 48  # grid points per sweep (each is a whole cohort plus its analysis)
MAX_SUBJECTS = 50  # subjects per point
TUBE_RADIUS_M = (1e-4, 0.01)  # m: the tube radii a sweep may ask for (0.1–10 mm)
STIFFNESS_N_PER_M = (10.0, MAX_K)  # N/m
SWEEP_CLASSIFIERS = ("baseline", "contact_time", "hmm")  # default: the two simple rules and the HMM
SWEEPABLE = (*DEFAULT_CLASSIFIERS, "pboost", "hmm_sprt")  # TEASER left out: ~40 s of fits per point and kind

Radius = Annotated[float, Field(ge=TUBE_RADIUS_M[0], le=TUBE_RADIUS_M[1], allow_inf_nan=False)]
Stiffness = Annotated[float, Field(ge=STIFFNESS_N_PER_M[0], le=STIFFNESS_N_PER_M[1], allow_inf_nan=False)]
Seed = Annotated[int, Field(ge=0, le=2**63 - 1)]


class SweepIn(In):
    """A grid: every combination tube_radius × stiffness × preset × seeds is one point (at most MAX_POINTS);
    a parameter left out (null) keeps the protocol's own values; a given list must not be empty."""

    name: str = Field("sweep", min_length=1, max_length=200)
    tube_radius: list[Radius] | None = Field(
        None, min_length=1, max_length=MAX_POINTS, description="tube radii of the path tasks, m"
    )
    stiffness: list[Stiffness] | None = Field(
        None, min_length=1, max_length=MAX_POINTS, description="constraint stiffness K of every task, N/m"
    )
    preset: list[Literal[tuple(PRESETS)]] = Field(  # type: ignore[valid-type]  # one of PRESETS
        ["novice"], min_length=1, max_length=len(PRESETS), description="population presets"
    )
    seeds: list[Seed] = Field([1], min_length=1, max_length=MAX_POINTS, description="cohort seeds")
    subjects: int = Field(6, ge=2, le=MAX_SUBJECTS, description="virtual subjects per point")
    protocol_id: int | None = Field(None, ge=1, description="protocol id (default: thesis-default)")
    classifiers: list[Literal[tuple(SWEEPABLE)]] = Field(  # type: ignore[valid-type]
        list(SWEEP_CLASSIFIERS), min_length=1, max_length=len(SWEEPABLE)
    )
    method: Literal["random", "subject"] = "random"
    n_boot: int = Field(200, ge=B_MIN, le=B_MAX, description="cluster-bootstrap resamples over subjects")
    boot_seed: int = Field(0, ge=0, le=2**32 - 1)


class SweepStarted(Out):
    job: str
    status: str
    sweep_id: int
    points: int


class SweepSummary(Out):
    id: int
    name: str
    status: str | None = None
    job: str | None = Field(None, description="the background job running it (GET /api/jobs/{job})")
    error: str | None = Field(None, description="why the sweep, or some of its points, failed")
    points: int
    done: int
    created_at: str | None = None


class SweepPointOut(Out):
    position: int
    params: dict[str, Any]
    cohort_id: int | None = None
    status: str
    results: dict[str, Any] = {}


class SweepOut(Out):
    id: int
    name: str
    params: dict[str, Any]
    meta: dict[str, Any]
    points: list[SweepPointOut]
    rows: list[dict[str, Any]]
