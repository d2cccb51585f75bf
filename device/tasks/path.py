"""Path-following task (thesis Fig. 2.7–2.8): a seeded spline path with its tube and obstacles.

``n_middle`` points equally spaced on start→end, each coordinate scattered by U(−scale, +scale); an
interpolating cubic spline (scipy ``CubicSpline``, not-a-knot like MATLAB's ``spline``) through start, middle
points and end, parametrised by cumulative chord length; a dense discretisation (≤ 0.1 mm, evenly in arc
length within each spline piece, knots kept exactly) wrapped in ``device.geometry.Polyline``;
``n_obstacles`` circles of radius R_o centred on the path at arc lengths s_k = k L / (n_o + 1), k = 1..n_o
(end points excluded).

Hand-written here: only the checks against the workspace (the single-field rules are the spec's,
device/tasks/fields.py) and the arc-length inversion (a dense cumulative-chord table read
with ``np.interp``); interpolation is scipy's.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from device.task_validation import TaskValidationError, check_inside, mm, outside_bound
from device.tasks.specs import PATH_SPACING, PathTask, PathTaskSpec
from device.workspace import DEFAULT_WORKSPACE, Workspace

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline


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
    from scipy.interpolate import CubicSpline  # lazy: not at server start-up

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
    start, end = np.array(spec.start), np.array(spec.end)
    for name, p in (("start", start), ("end", end)):
        check_inside(ws, name, f"the {name} point", p[:2])
        if not ws.z_min <= p[2] <= ws.z_max:
            raise TaskValidationError(
                name, f"z = {mm(p[2])} is outside the workspace z bounds [{mm(ws.z_min)}, {mm(ws.z_max)}]"
            )
    n_middle, scale, seed = spec.n_middle, spec.scale, spec.seed
    n_obst, r_obst, r_tube, K, D = spec.n_obstacles, spec.obstacle_radius, spec.tube_radius, spec.K, spec.D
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
        check_inside(ws, "obstacle_radius", f"obstacle {k + 1} (radius {mm(r_obst)})", (cx, cy), margin=r_obst)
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
    from device.geometry import Polyline  # lazy: numba, not at server start-up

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
