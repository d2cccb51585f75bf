"""Task design (thesis §2.2.1.1, Fig. 2.7–2.9): path-following and target-reaching geometry from settings.

Pure functions, SI units (m, N/m, N·s/m), every random draw from a seeded ``numpy.random.Generator`` so the
same spec is the same geometry forever.

Path-following (Fig. 2.8): ``n_middle`` points equally spaced on start→end, each coordinate scattered by
U(−scale, +scale); an interpolating cubic spline (scipy ``CubicSpline``, not-a-knot like MATLAB's
``spline``) through start, middle points and end, parametrised by cumulative chord length; a dense
discretisation (≤ 0.1 mm, evenly in arc length within each spline piece, knots kept exactly) wrapped in
``device.geometry.Polyline``; ``n_obstacles`` circles of radius R_o centred on the path at arc lengths
s_k = k L / (n_o + 1), k = 1..n_o (end points excluded).

Target-reaching (Eq. 2.6): targets on the circle of radius R at α_k = k·2π/n; one straight wall per target,
perpendicular to centre→target, helpful (beyond the target by d_helpful) or not helpful (before it by
d_not_helpful, the target inside the forbidden region) with probability 50 %.  The wall normal points into
the forbidden region, away from the centre.

Hand-written here: only the validation and the arc-length inversion (a dense cumulative-chord table read
with ``np.interp``); interpolation is scipy's.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import ClassVar

import numpy as np
from scipy.interpolate import CubicSpline

from device.contract import TaskKind
from device.geometry import Polyline, Wall
from device.task_validation import (
    TaskValidationError,
    check_count,
    check_inside,
    check_number,
    check_point,
    check_seed,
    mm,
    outside_bound,
)
from device.workspace import DEFAULT_WORKSPACE, Workspace

__all__ = [
    "PathTaskSpec",
    "TargetTaskSpec",
    "PathTask",
    "TargetTask",
    "TaskValidationError",
    "build_path_task",
    "build_target_task",
    "build_task",
    "path_spline",
    "task_geometry_dict",
    "spec_to_dict",
    "spec_from_dict",
    "spec_kind",
    "DEFAULT_WORKSPACE",
    "PATH_SPACING",
]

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


# ---------------------------------------------------------------- path-following
def path_spline(control_points: np.ndarray) -> tuple[CubicSpline, np.ndarray]:
    """Interpolating cubic spline through the control points, cumulative chord-length parameter (Fig. 2.8).

    Parameters
    ----------
    control_points : numpy.ndarray
        Shape (P, 2), points (m) in path order.

    Returns
    -------
    spline : scipy.interpolate.CubicSpline
        Not-a-knot spline, chord-length parameter (m) → (x, y) (m).
    knots : numpy.ndarray
        Shape (P,), cumulative chord length of the control points (m).
    """
    chords = np.hypot(*np.diff(control_points, axis=0).T)
    knots = np.concatenate([[0.0], np.cumsum(chords)])
    return CubicSpline(knots, control_points, axis=0), knots


def _discretise(spline: CubicSpline, knots: np.ndarray, spacing: float):
    """Dense points evenly in arc length within each spline piece (knots kept exactly).

    Returns dense points (M, 2), their arc lengths (M,), and a fine (parameter, arc length) table.
    """
    pts, arcs, t_tab, s_tab = [], [], [], []
    s0 = 0.0
    for i in range(len(knots) - 1):
        a, b = knots[i], knots[i + 1]
        n_fine = max(64, int(40 * (b - a) / spacing))
        tt = np.linspace(a, b, n_fine + 1)
        xy = spline(tt)
        ss = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        li = ss[-1]
        m = max(1, math.ceil(li / spacing))
        s_even = np.linspace(0.0, li, m + 1)
        t_even = np.interp(s_even, ss, tt)
        t_even[0], t_even[-1] = a, b
        piece = spline(t_even)
        first = 0 if i == 0 else 1
        pts.append(piece[first:])
        arcs.append(s0 + s_even[first:])
        t_tab.append(tt[first:])
        s_tab.append(s0 + ss[first:])
        s0 += li
    return np.vstack(pts), np.concatenate(arcs), np.concatenate(t_tab), np.concatenate(s_tab)


def build_path_task(spec: PathTaskSpec, workspace: Workspace = DEFAULT_WORKSPACE) -> PathTask:
    """Build a path-following task from its settings (Fig. 2.7–2.8).

    Parameters
    ----------
    spec : PathTaskSpec
        The settings.
    workspace : Workspace, optional
        The box the path, tube and obstacles must fit in; default DEFAULT_WORKSPACE.

    Returns
    -------
    PathTask
        Control points, dense polyline (≤ PATH_SPACING = 0.1 mm apart), obstacles, length (m).

    Raises
    ------
    TaskValidationError
        With `field` and `reason` for an invalid or unplaceable setting.
    """
    ws = workspace
    start, end = check_point(spec, "start", 3), check_point(spec, "end", 3)
    for name, p in (("start", start), ("end", end)):
        check_inside(ws, name, f"the {name} point", p[0], p[1])
        if not ws.z_min <= p[2] <= ws.z_max:
            raise TaskValidationError(
                name, f"z = {mm(p[2])} is outside the workspace z bounds [{mm(ws.z_min)}, {mm(ws.z_max)}]"
            )
    n_middle = check_count(spec, "n_middle", 0, MAX_COUNT)
    scale = check_number(spec, "scale", 0.0, MAX_LENGTH, lo_open=False)
    n_obst = check_count(spec, "n_obstacles", 0, MAX_COUNT)
    r_obst = check_number(spec, "obstacle_radius", 0.0, MAX_LENGTH)
    r_tube = check_number(spec, "tube_radius", 0.0, MAX_LENGTH)
    K = check_number(spec, "K", 0.0, MAX_K, unit="N/m")
    D = check_number(spec, "D", 0.0, MAX_D, lo_open=False, unit="N·s/m")
    seed = check_seed(spec)
    a, b = start[:2], end[:2]
    if np.hypot(*(b - a)) < 10 * PATH_SPACING + 2 * r_tube:
        raise TaskValidationError("end", f"must be at least {mm(10 * PATH_SPACING + 2 * r_tube)} from the start")
    if n_obst and r_obst <= r_tube:
        raise TaskValidationError(
            "obstacle_radius",
            f"must be larger than the tube radius ({mm(r_tube)}), else an obstacle can be passed inside the tube",
        )

    rng = np.random.default_rng(seed)
    frac = np.arange(1, n_middle + 1) / (n_middle + 1)
    middle = a + frac[:, None] * (b - a) + rng.uniform(-scale, scale, size=(n_middle, 2))
    control = np.vstack([a, middle, b])
    chords = np.hypot(*np.diff(control, axis=0).T)
    if np.any(chords < PATH_SPACING):
        raise TaskValidationError("seed", "two consecutive path points coincide; choose another seed or scale")
    spline, knots = path_spline(control)
    dense, arcs, t_tab, s_tab = _discretise(spline, knots, PATH_SPACING)
    length = float(arcs[-1])

    # the path with its tube inside the workspace (names the end point, else the scattered shape)
    x, y = dense[:, 0], dense[:, 1]
    bad = np.flatnonzero(
        (x - r_tube < ws.x_min) | (x + r_tube > ws.x_max) | (y - r_tube < ws.y_min) | (y + r_tube > ws.y_max)
    )
    if bad.size:
        i = len(dense) - 1 if bad[-1] == len(dense) - 1 and bad[0] != 0 else int(bad[0])
        field = "start" if i == 0 else "end" if i == len(dense) - 1 else "scale"
        what = f"the {field} point" if field != "scale" else "the scattered path"
        raise TaskValidationError(
            field,
            f"{what} at ({mm(x[i])}, {mm(y[i])}) with the {mm(r_tube)} tube "
            f"leaves the workspace: {outside_bound(ws, x[i], y[i], r_tube)}"
            + ("; lower the scale or change the seed" if field == "scale" else ""),
        )

    s_obst = np.arange(1, n_obst + 1) * length / (n_obst + 1)
    centres = spline(np.interp(s_obst, s_tab, t_tab)).reshape(n_obst, 2)
    for k, (cx, cy) in enumerate(centres):
        check_inside(ws, "obstacle_radius", f"obstacle {k + 1} (radius {mm(r_obst)})", cx, cy, r_obst)
        for name, p in (("start", a), ("end", b)):
            gap = math.hypot(cx - p[0], cy - p[1])
            if gap < r_obst + r_tube:
                raise TaskValidationError(
                    "obstacle_radius",
                    f"obstacle {k + 1} covers the {name} point "
                    f"({mm(gap)} away, radius {mm(r_obst)} + tube {mm(r_tube)}); "
                    "use fewer or smaller obstacles",
                )
        for j in range(k):
            gap = math.hypot(cx - centres[j, 0], cy - centres[j, 1])
            if gap < 2 * r_obst:
                raise TaskValidationError(
                    "obstacle_radius",
                    f"obstacles {j + 1} and {k + 1} overlap (centres "
                    f"{mm(gap)} apart < 2 R_o = {mm(2 * r_obst)}); "
                    "use fewer or smaller obstacles",
                )
    return PathTask(
        spec=spec,
        control_points=control,
        path=Polyline(dense),
        obstacles=centres,
        obstacle_radius=r_obst,
        tube_radius=r_tube,
        K=K,
        D=D,
        length=length,
        spline=spline,
        knots=knots,
        arclength=arcs,
        obstacle_arclength=s_obst,
    )


# ---------------------------------------------------------------- target-reaching
def build_target_task(spec: TargetTaskSpec, workspace: Workspace = DEFAULT_WORKSPACE) -> TargetTask:
    """Build a target-reaching task from its settings (Fig. 2.9, Eq. 2.6).

    Parameters
    ----------
    spec : TargetTaskSpec
        The settings.
    workspace : Workspace, optional
        The box targets and walls must fit in; default DEFAULT_WORKSPACE.

    Returns
    -------
    TargetTask
        Targets, walls (normals into the forbidden region), helpful flags, drawable wall segments (m).

    Raises
    ------
    TaskValidationError
        With `field` and `reason` for an invalid or unplaceable setting.
    """
    ws = workspace
    centre = check_point(spec, "centre", 2)
    check_inside(ws, "centre", "the centre", *centre)
    n = check_count(spec, "n_targets", 1, MAX_COUNT)
    R = check_number(spec, "radius", 0.0, MAX_LENGTH)
    d_h = check_number(spec, "d_helpful", 0.0, MAX_LENGTH)
    d_nh = check_number(spec, "d_not_helpful", 0.0, MAX_LENGTH)
    K = check_number(spec, "K", 0.0, MAX_K, unit="N/m")
    D = check_number(spec, "D", 0.0, MAX_D, lo_open=False, unit="N·s/m")
    seed = check_seed(spec)
    if d_nh >= R:
        raise TaskValidationError(
            "d_not_helpful",
            f"must be smaller than the radius ({mm(R)}) so the centre stays outside the forbidden region",
        )
    if n > 1 and 2 * R * math.sin(math.pi / n) < 2e-3:
        raise TaskValidationError("n_targets", "targets closer than 2 mm to each other; use fewer or a larger radius")

    alpha = np.arange(n) * 2 * math.pi / n
    u = np.column_stack([np.cos(alpha), np.sin(alpha)])
    targets = centre + R * u
    helpful = np.random.default_rng(seed).random(n) < 0.5
    rho = np.where(helpful, R + d_h, R - d_nh)
    feet = centre + rho[:, None] * u
    half = np.minimum(R, rho * math.tan(math.pi / n)) if n >= 3 else np.full(n, R)
    tangent = np.column_stack([-u[:, 1], u[:, 0]])
    lo, hi = _clip_interval(ws, feet, tangent, half)
    segments = np.stack([feet + lo[:, None] * tangent, feet + hi[:, None] * tangent], axis=1)
    for k in range(n):
        check_inside(ws, "radius", f"target {k + 1}", *targets[k])
        field = "d_helpful" if helpful[k] else "d_not_helpful"
        check_inside(ws, field, f"the {'helpful' if helpful[k] else 'not-helpful'} wall of target {k + 1}", *feet[k])
    walls = [Wall(float(p[0]), float(p[1]), float(v[0]), float(v[1])) for p, v in zip(feet, u)]
    return TargetTask(
        spec=spec,
        centre=centre,
        targets=targets,
        walls=walls,
        helpful=helpful,
        K=K,
        D=D,
        wall_points=feet,
        normals=u,
        wall_segments=segments,
    )


def _clip_interval(ws: Workspace, p: np.ndarray, t: np.ndarray, half: np.ndarray):
    """Parameter interval [lo, hi] ⊂ [−half, half] of p + λ t inside the workspace rectangle (drawing only)."""
    lo, hi = -half.copy(), half.copy()
    for axis, (a, b) in enumerate(((ws.x_min, ws.x_max), (ws.y_min, ws.y_max))):
        with np.errstate(divide="ignore", invalid="ignore"):
            l1, l2 = (a - p[:, axis]) / t[:, axis], (b - p[:, axis]) / t[:, axis]
        moving = np.abs(t[:, axis]) > 1e-12
        lo = np.where(moving, np.maximum(lo, np.minimum(l1, l2)), lo)
        hi = np.where(moving, np.minimum(hi, np.maximum(l1, l2)), hi)
    return lo, np.maximum(hi, lo)


# ---------------------------------------------------------------- dispatch, dicts
def spec_kind(spec) -> TaskKind:
    """Return the task kind of a spec (its class's `kind`).

    Parameters
    ----------
    spec : PathTaskSpec or TargetTaskSpec
        The spec.

    Returns
    -------
    TaskKind
        PATH or TARGET.

    Raises
    ------
    TypeError
        For anything that is not a spec.
    """
    if isinstance(spec, (PathTaskSpec, TargetTaskSpec)):
        return spec.kind
    raise TypeError(f"not a task spec: {type(spec).__name__}")


def build_task(spec, workspace: Workspace = DEFAULT_WORKSPACE):
    """Build the task of either kind (`build_path_task` or `build_target_task`).

    Parameters
    ----------
    spec : PathTaskSpec or TargetTaskSpec
        The settings.
    workspace : Workspace, optional
        Default DEFAULT_WORKSPACE.

    Returns
    -------
    PathTask or TargetTask
        The built task.

    Raises
    ------
    TaskValidationError
        For invalid settings.
    TypeError
        For anything that is not a spec.
    """
    if isinstance(spec, PathTaskSpec):
        return build_path_task(spec, workspace)
    if isinstance(spec, TargetTaskSpec):
        return build_target_task(spec, workspace)
    raise TypeError(f"not a task spec: {type(spec).__name__}")


_SPECS = {TaskKind.PATH: PathTaskSpec, TaskKind.TARGET: TargetTaskSpec}
_POINTS = {"start": 3, "end": 3, "centre": 2}
_INTS = {"n_middle", "n_obstacles", "n_targets", "seed"}


def spec_to_dict(spec) -> dict:
    """Return a spec as a JSON-ready dict.

    Parameters
    ----------
    spec : PathTaskSpec or TargetTaskSpec
        The spec.

    Returns
    -------
    dict
        Every field, SI units, points as lists.
    """
    d = asdict(spec)
    for k in _POINTS:
        if k in d:
            d[k] = [float(v) for v in d[k]]
    return d


def spec_from_dict(kind: str, d: dict):
    """Build a spec from a JSON dict; every field required, unknown fields refused.

    Parameters
    ----------
    kind : str
        "path" or "target".
    d : dict
        Field values, SI units (points as lists of numbers in m).

    Returns
    -------
    PathTaskSpec or TargetTaskSpec
        The spec (not yet validated against a workspace; see `build_task`).

    Raises
    ------
    TaskValidationError
        For an unknown kind, a missing or unknown field, or a value of the wrong type.
    """
    if kind not in _SPECS:
        raise TaskValidationError("kind", 'must be "path" or "target"')
    if not isinstance(d, dict):
        raise TaskValidationError("spec", "must be an object")
    cls = _SPECS[TaskKind(kind)]
    names = [f.name for f in fields(cls)]
    for key in d:
        if key not in names:
            raise TaskValidationError(str(key), f"unknown field for a {kind} task")
    values = {}
    for name in names:
        if name not in d:
            raise TaskValidationError(name, "is required")
        v = d[name]
        if name in _POINTS:
            if (
                not isinstance(v, (list, tuple))
                or len(v) != _POINTS[name]
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
            ):
                raise TaskValidationError(name, f"must be a list of {_POINTS[name]} numbers (m)")
            v = tuple(float(c) for c in v)
        elif name in _INTS:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v != int(v):
                raise TaskValidationError(name, "must be a whole number")
            v = int(v)
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise TaskValidationError(name, "must be a number")
        values[name] = v
    return cls(**values)


def task_geometry_dict(task) -> dict:
    """Return the drawable geometry for the API and the pages (docs/contracts.md).

    Parameters
    ----------
    task : PathTask or TargetTask
        A built task.

    Returns
    -------
    dict
        "kind" plus the geometry as lists, SI units (m).

    Raises
    ------
    TypeError
        For anything that is not a task.
    """
    if isinstance(task, PathTask):
        s = task.spec
        return {
            "kind": TaskKind.PATH.value,
            "control_points": task.control_points.tolist(),
            "path": task.path.points.tolist(),
            "obstacles": task.obstacles.tolist(),
            "obstacle_radius": task.obstacle_radius,
            "tube_radius": task.tube_radius,
            "start": [float(v) for v in s.start],
            "end": [float(v) for v in s.end],
            "length": task.length,
        }
    if isinstance(task, TargetTask):
        walls = [
            {"a": seg[0].tolist(), "b": seg[1].tolist(), "normal": nrm.tolist(), "helpful": bool(h), "target": k}
            for k, (seg, nrm, h) in enumerate(zip(task.wall_segments, task.normals, task.helpful))
        ]
        return {
            "kind": TaskKind.TARGET.value,
            "centre": task.centre.tolist(),
            "targets": task.targets.tolist(),
            "walls": walls,
            "radius": float(task.spec.radius),
        }
    raise TypeError(f"not a task: {type(task).__name__}")
