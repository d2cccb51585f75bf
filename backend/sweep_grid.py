"""The grid of a sweep (backend/sweeps.py runs it): the parameters, their checks before anything is stored
(SweepError(field, reason), fields named as the API's: "tube_radius.1", "preset.0", "points", …), and each
point's task specs.  Units SI: tube radius in m, stiffness in N/m."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from backend.schemas.sweeps import (  # the bounds' home: the API's schema
    MAX_POINTS,
    MAX_SUBJECTS,
    STIFFNESS_N_PER_M,
    SWEEP_CLASSIFIERS,
    SWEEPABLE,
    TUBE_RADIUS_M,
)
from device.tasks import PathTaskSpec, TaskValidationError, build_task, spec_with
from device.virtual.params import PRESETS
from models.evaluation.bootstrap import B_MAX, B_MIN

MM = 1e3


class SweepError(ValueError):
    """A grid that cannot run; `field` names the input ("tube_radius.1", "preset.0", "points", …)."""

    def __init__(self, field: str, reason: str):
        super().__init__(f"{field}: {reason}")
        self.field, self.reason = field, reason


@dataclass
class SweepGrid:
    tube_radius: list[float] | None = None  # m
    stiffness: list[float] | None = None  # N/m
    preset: list[str] = field(default_factory=lambda: ["novice"])
    seeds: list[int] = field(default_factory=lambda: [1])
    subjects: int = 6
    protocol: int | str | None = None  # id or name; default thesis-default
    classifiers: list[str] = field(default_factory=lambda: list(SWEEP_CLASSIFIERS))
    method: str = "random"
    n_boot: int = 200
    boot_seed: int = 0

    def points(self) -> list[dict]:
        """Every grid point as {tube_radius, stiffness, preset, seed} (None = the protocol's own value)."""
        axes: tuple[Sequence[Any], ...] = (
            self.tube_radius or [None],
            self.stiffness or [None],
            self.preset,
            self.seeds,
        )
        return [dict(tube_radius=r, stiffness=k, preset=p, seed=s) for r, k, p, s in itertools.product(*axes)]

    def to_dict(self) -> dict:
        return asdict(self)


def _check_list(name: str, values, ok: Callable, reason: str) -> None:
    if values is None:
        return
    if not isinstance(values, list) or not values:
        raise SweepError(name, "must be a non-empty list (leave it out to keep the protocol's values)")
    for i, v in enumerate(values):
        if not ok(v):
            raise SweepError(f"{name}.{i}", f"{reason}, got {v!r}")
    if len(set(values)) != len(values):
        raise SweepError(name, "values must be distinct")


def _number_in(lo: float, hi: float) -> Callable:
    return lambda v: isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi


def check_grid(grid: SweepGrid) -> None:
    """Raise SweepError naming the first bad field (task geometry is checked by `point_specs`)."""
    lo, hi = TUBE_RADIUS_M
    _check_list("tube_radius", grid.tube_radius, _number_in(lo, hi), f"must be a radius from {lo} to {hi} m")
    lo, hi = STIFFNESS_N_PER_M
    _check_list("stiffness", grid.stiffness, _number_in(lo, hi), f"must be a stiffness from {lo:g} to {hi:g} N/m")
    _check_list("preset", grid.preset, lambda v: v in PRESETS, f"must be one of {', '.join(PRESETS)}")
    if grid.preset is None:
        raise SweepError("preset", "must be a non-empty list")
    ok_seed = lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**63  # noqa: E731
    _check_list("seeds", grid.seeds, ok_seed, "must be a whole number ≥ 0 (and not too large)")
    if grid.seeds is None:
        raise SweepError("seeds", "must be a non-empty list")
    if not isinstance(grid.subjects, int) or not 2 <= grid.subjects <= MAX_SUBJECTS:
        raise SweepError("subjects", f"must be an integer from 2 to {MAX_SUBJECTS} (intervals are over subjects)")
    unknown = [c for c in grid.classifiers if c not in SWEEPABLE]
    if not grid.classifiers or unknown:
        raise SweepError(
            "classifiers",
            f"unknown {', '.join(unknown) or '(none given)'}; choose from {', '.join(SWEEPABLE)}",
        )
    if grid.method not in ("random", "subject"):
        raise SweepError("method", "must be random or subject")
    if not isinstance(grid.n_boot, int) or not B_MIN <= grid.n_boot <= B_MAX:
        raise SweepError("n_boot", f"must be a whole number from {B_MIN} to {B_MAX}")
    n = len(grid.points())
    if n > MAX_POINTS:
        raise SweepError("points", f"the grid has {n} points; at most {MAX_POINTS} per sweep")


def point_specs(specs: Sequence, tube_radius: float | None, stiffness: float | None) -> list:
    """The protocol's specs with the point's tube radius (path tasks) and stiffness (all tasks)."""
    out = []
    for sp in specs:
        if tube_radius is not None and isinstance(sp, PathTaskSpec):
            sp = spec_with(sp, tube_radius=float(tube_radius))
        if stiffness is not None:
            sp = spec_with(sp, K=float(stiffness))
        out.append(sp)
    return out


def check_geometry(grid: SweepGrid, specs: Sequence, names: Sequence[str]) -> None:
    """Every radius and every stiffness must build every task of the protocol (else SweepError naming it)."""
    for axis, values in (("tube_radius", grid.tube_radius), ("stiffness", grid.stiffness)):
        for i, v in enumerate(values or []):
            args = (v, None) if axis == "tube_radius" else (None, v)
            for sp, name in zip(specs, names):
                try:
                    build_task(point_specs([sp], *args)[0])  # the field's own rule (spec_with), then the build
                except TaskValidationError as exc:
                    raise SweepError(f"{axis}.{i}", f"task {name!r}: {exc.field}: {exc.reason}") from None


def point_label(r: float | None, k: float | None) -> str:
    """A point's task parameters in words: "r 1 mm, K 800 N/m" ("own r", "own K" when unchanged)."""
    rr = "own r" if r is None else f"r {r * MM:g} mm"
    kk = "own K" if k is None else f"K {k:g} N/m"
    return f"{rr}, {kk}"
