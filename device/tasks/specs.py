"""Task settings and built tasks (thesis §2.2.1.1, Fig. 2.7–2.9), SI units (m, N/m, N·s/m).

`PathTaskSpec` / `TargetTaskSpec` are the settings a researcher edits: pydantic dataclasses, valid by
construction (every field required, no unknown field, each checked by its rule in device/tasks/fields.py),
so a spec met anywhere — in Python, from the store, from the API, from a trial file — has passed the same
rules.  `PathTask` / `TargetTask` are the geometry built from them (device/tasks/path.py,
device/tasks/target.py), which adds the checks against the workspace.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from pydantic import ConfigDict
from pydantic.dataclasses import dataclass as settings

from device.contract import TaskKind
from device.tasks.fields import Damping, Elements, Point2, Point3, Radius, Scatter, Seed, Stiffness, Targets

if TYPE_CHECKING:  # annotations only: a spec (the store, the API) never needs scipy or numba
    from scipy.interpolate import CubicSpline

    from device.geometry import Polyline

PATH_SPACING = 1e-4  # m, dense path spacing upper bound (0.1 mm)
_SETTINGS = ConfigDict(extra="forbid")


@settings(frozen=True, config=_SETTINGS)
class PathTaskSpec:
    """Settings of a path-following task (thesis Fig. 2.7–2.8), SI units.

    Parameters
    ----------
    start, end : tuple of float
        Path end points (x, y, z) (m), inside the workspace.
    n_middle : int
        Middle points equally spaced on start→end (0–20).
    scale : float
        Scatter of each middle-point coordinate, U(−scale, +scale) (m).
    n_obstacles : int
        Circular obstacles centred on the path at s_k = k L / (n_o + 1) (0–20).
    obstacle_radius : float
        Obstacle radius R_o (m); larger than `tube_radius`.
    tube_radius : float
        Guidance tube radius r (m; Eq. 2.3).
    K : float
        Constraint stiffness (N/m).
    D : float
        Constraint damping (N·s/m).
    seed : int
        Seed of the random draws.
    """

    kind: ClassVar[TaskKind] = TaskKind.PATH
    start: Point3
    end: Point3
    n_middle: Elements
    scale: Scatter
    n_obstacles: Elements
    obstacle_radius: Radius
    tube_radius: Radius
    K: Stiffness
    D: Damping
    seed: Seed


@settings(frozen=True, config=_SETTINGS)
class TargetTaskSpec:
    """Settings of a target-reaching task (thesis Fig. 2.9, Eq. 2.6), SI units.

    Parameters
    ----------
    centre : tuple of float
        Centre (x, y) (m).
    n_targets : int
        Targets on the circle at α_k = k·2π/n (1–20).
    radius : float
        Circle radius R (m).
    d_helpful : float
        Distance of a helpful wall beyond its target (m).
    d_not_helpful : float
        Distance of a not-helpful wall before its target (m); smaller than `radius`.
    K : float
        Constraint stiffness (N/m).
    D : float
        Constraint damping (N·s/m).
    seed : int
        Seed of the helpful/not-helpful draw (50 % each).
    """

    kind: ClassVar[TaskKind] = TaskKind.TARGET
    centre: Point2
    n_targets: Targets
    radius: Radius
    d_helpful: Radius
    d_not_helpful: Radius
    K: Stiffness
    D: Damping
    seed: Seed


TaskSpec = PathTaskSpec | TargetTaskSpec


@dataclass
class PathTask:
    """A built path-following task: the spec plus its geometry (see the field comments; m, N/m, N·s/m)."""

    kind: ClassVar[TaskKind] = TaskKind.PATH
    spec: PathTaskSpec
    control_points: np.ndarray  # (n_middle + 2, 2): start, scattered middle points, end
    path: Polyline  # dense, ≤ PATH_SPACING apart
    obstacles: np.ndarray  # (n_o, 2) centres
    obstacle_radius: float
    tube_radius: float
    K: float
    D: float
    length: float  # m, arc length of the spline
    spline: CubicSpline  # chord-length parameter → (x, y)
    knots: np.ndarray  # (n_middle + 2,) cumulative chord length of the control points
    arclength: np.ndarray  # (M,) arc length of each dense point
    obstacle_arclength: np.ndarray  # (n_o,) s_k = k L / (n_o + 1)


@dataclass
class TargetTask:
    """A built target-reaching task: the spec plus targets and walls (see the field comments; m, N/m, N·s/m)."""

    kind: ClassVar[TaskKind] = TaskKind.TARGET
    spec: TargetTaskSpec
    centre: np.ndarray  # (2,)
    targets: np.ndarray  # (n, 2)
    walls: list  # list[Wall], one per target
    helpful: np.ndarray  # (n,) bool
    K: float
    D: float
    wall_points: np.ndarray  # (n, 2) foot of the wall on the centre→target ray
    normals: np.ndarray  # (n, 2) unit, into the forbidden region (away from the centre)
    wall_segments: np.ndarray  # (n, 2, 2) drawable finite segment of each wall line
