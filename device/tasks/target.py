"""Target-reaching task (thesis Fig. 2.9, Eq. 2.6): targets on a circle, one straight wall per target.

Targets on the circle of radius R at α_k = k·2π/n; one straight wall per target, perpendicular to
centre→target, helpful (beyond the target by d_helpful) or not helpful (before it by d_not_helpful, the
target inside the forbidden region) with probability 50 %.  The wall normal points into the forbidden
region, away from the centre.
"""

from __future__ import annotations

import math

import numpy as np

from device.task_validation import TaskValidationError, check_inside, mm
from device.tasks.specs import TargetTask, TargetTaskSpec
from device.workspace import DEFAULT_WORKSPACE, Workspace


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
    centre = np.array(spec.centre)
    check_inside(ws, "centre", "the centre", centre)
    n, R, d_h, d_nh, K, D = spec.n_targets, spec.radius, spec.d_helpful, spec.d_not_helpful, spec.K, spec.D
    seed = spec.seed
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
        check_inside(ws, "radius", f"target {k + 1}", targets[k])
        field = "d_helpful" if helpful[k] else "d_not_helpful"
        check_inside(ws, field, f"the {'helpful' if helpful[k] else 'not-helpful'} wall of target {k + 1}", feet[k])
    from device.geometry import Wall  # lazy: numba, not at server start-up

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
