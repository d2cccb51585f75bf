"""The field rules of the task settings (device/tasks/specs.py), declared once as pydantic field types.

Each type checks one setting wherever a spec is met — built in Python, read from the store, posted to the
API (which documents them in its OpenAPI schema), imported from a trial file — and names it: a number (not
a truth value, not text), finite, within its bounds, quoted in the unit the settings pages show (mm, N/mm);
a whole number within its bounds; a point of 2 or 3 finite numbers (m).  The error type is `task_setting`
with the reason as its message (device/task_validation.py `from_validation` turns it into
TaskValidationError(field, reason)).  Only these checks of a single value live here; what depends on the
workspace or on several fields (inside the box, obstacles apart) is the builders' (path.py, target.py).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated, Any

from annotated_types import GroupedMetadata
from pydantic import AfterValidator, BeforeValidator, Field
from pydantic.json_schema import JsonDict
from pydantic_core import PydanticCustomError

MAX_COUNT = 20  # middle points, obstacles, targets
MAX_LENGTH = 0.1  # m, upper bound for scale, radii and wall distances
MAX_K = 3000.0  # N/m (3 N/mm; the Omni renders ≈ 1–2 N/mm)
MAX_D = 20.0  # N·s/m
MAX_SEED = 2**32 - 1
ERROR_TYPE = "task_setting"

# how a bound is quoted: the SI unit of the spec → (factor, the unit the settings pages show)
SHOWN_AS = {"m": (1e3, "mm"), "N/m": (1e-3, "N/mm"), "N·s/m": (1.0, "N·s/m")}


def _fail(reason: str) -> PydanticCustomError:
    return PydanticCustomError(ERROR_TYPE, reason)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(v: Any) -> Any:
    if not _is_number(v):
        raise _fail("must be a number")
    return v


def _whole(v: Any) -> int:
    if not _is_number(v) or not math.isfinite(v) or v != int(v):
        raise _fail("must be a whole number")
    return int(v)


def _within(lo: float, hi: float, lo_open: bool, unit: str):
    def check(v: float) -> float:
        if not math.isfinite(v):
            raise _fail("must be a finite number")
        if (v <= lo if lo_open else v < lo) or v > hi:
            k, shown = SHOWN_AS[unit]
            raise _fail(f"must be {'>' if lo_open else '≥'} {lo * k:g} and ≤ {hi * k:g} {shown}")
        return float(v)

    return check


def _between(lo: int, hi: int):
    def check(v: int) -> int:
        if not lo <= v <= hi:
            raise _fail(f"must be between {lo} and {hi}")
        return v

    return check


def _point(dims: int):
    def check(v: Any) -> tuple[float, ...]:
        if not isinstance(v, (list, tuple)) or len(v) != dims or not all(_is_number(c) for c in v):
            raise _fail(f"must be a list of {dims} numbers (m)")
        if not all(math.isfinite(c) for c in v):
            raise _fail(f"must be {dims} finite numbers (m)")
        return tuple(float(c) for c in v)

    return check


@dataclass(frozen=True)
class Quantity(GroupedMetadata):
    """A finite number in (lo, hi] (or [lo, hi] with lo_open=False), SI `unit` (metadata of `Annotated[float, …]`)."""

    lo: float
    hi: float
    lo_open: bool = True
    unit: str = "m"
    doc: str = ""

    def __iter__(self) -> Iterator[Any]:
        yield BeforeValidator(_number)
        yield AfterValidator(_within(self.lo, self.hi, self.lo_open, self.unit))
        bound: JsonDict = {"exclusiveMinimum" if self.lo_open else "minimum": self.lo, "maximum": self.hi}
        yield Field(description=f"{self.doc} ({self.unit})", json_schema_extra=bound)


@dataclass(frozen=True)
class Count(GroupedMetadata):
    """A whole number in [lo, hi] (a float such as 3.0 is taken as 3; metadata of `Annotated[int, …]`)."""

    lo: int
    hi: int
    doc: str = ""

    def __iter__(self) -> Iterator[Any]:
        yield BeforeValidator(_whole)
        yield AfterValidator(_between(self.lo, self.hi))
        yield Field(description=self.doc, json_schema_extra={"minimum": self.lo, "maximum": self.hi})


@dataclass(frozen=True)
class Point(GroupedMetadata):
    """`dims` finite numbers, m (metadata of `Annotated[tuple[float, ...], …]`)."""

    dims: int

    def __iter__(self) -> Iterator[Any]:
        yield BeforeValidator(_point(self.dims))
        yield Field(description=f"{'(x, y, z)' if self.dims == 3 else '(x, y)'} (m), inside the workspace")


Point3 = Annotated[tuple[float, float, float], Point(3)]
Point2 = Annotated[tuple[float, float], Point(2)]
Radius = Annotated[float, Quantity(0.0, MAX_LENGTH, doc="radius or distance")]
Scatter = Annotated[float, Quantity(0.0, MAX_LENGTH, lo_open=False, doc="scatter of each middle-point coordinate")]
Stiffness = Annotated[float, Quantity(0.0, MAX_K, unit="N/m", doc="constraint stiffness K")]
Damping = Annotated[float, Quantity(0.0, MAX_D, lo_open=False, unit="N·s/m", doc="constraint damping D")]
Elements = Annotated[int, Count(0, MAX_COUNT, doc="how many (middle points, obstacles)")]
Targets = Annotated[int, Count(1, MAX_COUNT, doc="targets on the circle")]
Seed = Annotated[int, Count(0, MAX_SEED, doc="seed of the random draws")]
