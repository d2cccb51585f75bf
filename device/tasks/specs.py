"""Task settings and built tasks (thesis §2.2.1.1, Fig. 2.7–2.9), SI units (m, N/m, N·s/m).

`PathTaskSpec` / `TargetTaskSpec` are the settings a researcher edits; `PathTask` / `TargetTask` are the
geometry built from them (device/tasks/path.py, device/tasks/target.py).  The MAX_* bounds are the limits
the builders validate the settings against.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from device.contract import TaskKind

if TYPE_CHECKING:  # annotations only: a spec (the store, the API) never needs scipy or numba
    from scipy.interpolate import CubicSpline

    from device.geometry import Polyline

PATH_SPACING = 1e-4  # m, dense path spacing upper bound (0.1 mm)
MAX_COUNT = 20  # middle points, obstacles, targets
MAX_LENGTH = 0.1  # m, upper bound for scale, radii and wall distances
MAX_K = 3000.0  # N/m (3 N/mm; the Omni renders ≈ 1–2 N/mm)
MAX_D = 20.0  # N·s/m


@dataclass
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
    start: tuple[float, float, float] = (-0.070, -0.035, 0.0)
    end: tuple[float, float, float] = (0.070, -0.035, 0.0)
    n_middle: int = 3
    scale: float = 0.010
    n_obstacles: int = 3
    obstacle_radius: float = 0.005
    tube_radius: float = 0.001
    K: float = 500.0
    D: float = 0.5
    seed: int = 0


@dataclass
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
    centre: tuple[float, float] = (0.0, -0.0325)
    n_targets: int = 4
    radius: float = 0.025
    d_helpful: float = 0.004
    d_not_helpful: float = 0.005
    K: float = 500.0
    D: float = 0.5
    seed: int = 0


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
