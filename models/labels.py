"""Automatic labelling of segments from the tip position and the task geometry — never from the force
(thesis §2.4 "Automatic labelling"; docs/method.md §5).

Path-following: +1 (intentional) iff during the segment the tip comes within R_o + `margin` of an obstacle
centre — the subject is circumventing that obstacle, pushing against the guidance tube.  Default margin
4 mm, measured: intent starts as the subject heads for the detour, when the tip leaves the 0.8–1 mm tube a
few millimetres before the circle, while accidental exits happen on the path between obstacles.  Cohen's
κ against the recorded intent of virtual cohorts (default path tasks) for margins 2 / 3 / 4 / 5 / 6 mm:
  first subject model, seed 3, 2 subjects:   0.86 / 0.95 / 0.88 / 0.82 / 0.75
  revised model, seed 3, 2 subjects:         0.79 / 0.85 / 0.90 / 0.88 / 0.84
  revised model, seed 0, 3 subjects:         0.79 / 0.79 / 0.81 / 0.84 / 0.87
Larger margins trade missed approaches for false intentional labels (2 of ~100 unintentional segments at
4 mm, 8 at 6 mm).  The margin is a setting (`LabelSettings.margin`) recorded with the segments; reports
show the agreement so it can be checked on every cohort.

Target-reaching: +1 iff the active target (majority of the `element` channel over the segment) has a
not-helpful wall (the target lies inside the forbidden region) and the tip goes toward it: its depth past
the wall reaches at least `reach_fraction` (default 0.1) of the target's own depth.  Everything else
(helpful walls, no active target, grazes of a not-helpful wall) is −1.  Why 0.1: subjects push only part
of the way (the thesis's target-reaching APP is 0.75 mm against wall–target distances of several mm;
virtual subjects reach 23–60 % of the 3–5 mm), so "goes toward" is 10 % of the depth (0.3–0.5 mm with
the default tasks) — beyond a graze, below any real push.

Ground truth (virtual subjects) is the majority of the `intent` channel (models.segments); `agreement`
compares it with the automatic label (accuracy, confusion, Cohen's κ via scikit-learn).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from device.contract import TaskKind
from device.json_fields import JsonFields
from device.tasks import DEFAULT_WORKSPACE, build_task, parse_spec
from device.workspace import Workspace
from models.segments import Segment, segments_from_trial


@dataclass(frozen=True)
class LabelSettings(JsonFields):  # frozen: a default instance in a signature is shared safely
    """Settings of the automatic labeller (docs/method.md §5).

    Parameters
    ----------
    margin : float, optional
        Path-following: intentional iff the tip comes within R_o + margin of an obstacle centre (m, ≥ 0);
        default 4e-3.
    reach_fraction : float, optional
        Target-reaching: fraction of the wall→target depth the tip must reach, in (0, 1]; default 0.1.

    Raises
    ------
    ValueError
        If a setting is out of range.
    """

    margin: float = 4e-3  # m, path-following: obstacle radius + margin
    reach_fraction: float = 0.1  # target-reaching: fraction of the wall→target depth the tip must reach

    def __post_init__(self):
        if not (self.margin >= 0):
            raise ValueError("margin: must be ≥ 0 m")
        if not (0 < self.reach_fraction <= 1):
            raise ValueError("reach_fraction: must be in (0, 1]")


@dataclass
class TaskGeometry:
    """What the labeller needs of a task (duck-typed from device.tasks.PathTask / TargetTask)."""

    kind: str  # "path" | "target"
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (n_o, 2) m
    obstacle_radius: float = 0.0  # m
    targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (n, 2) m
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # (n, 4): px, py, nx, ny
    helpful: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))  # (n,)

    @classmethod
    def from_task(cls, task: Any) -> TaskGeometry:
        """Extract the labeller's geometry from a built task.

        Parameters
        ----------
        task : PathTask or TargetTask
            Any object with their attributes (kind, obstacles, obstacle_radius / targets, walls, helpful).

        Returns
        -------
        TaskGeometry
        """
        if TaskKind(task.kind) is TaskKind.PATH:
            return cls(
                "path",
                obstacles=np.asarray(task.obstacles, float).reshape(-1, 2),
                obstacle_radius=float(task.obstacle_radius),
            )
        walls = np.array([[w.px, w.py, w.nx, w.ny] for w in task.walls], float).reshape(-1, 4)
        return cls(
            "target",
            targets=np.asarray(task.targets, float).reshape(-1, 2),
            walls=walls,
            helpful=np.asarray(task.helpful, bool),
        )


def geometry_from_meta(meta: dict) -> TaskGeometry:
    """Return the task geometry of a stored trial.

    Taken from `meta["task"]` (a built task) or the spec dict rebuilt through device.tasks (its build
    functions are pure and seeded, so the same spec gives the same geometry), in the workspace stored with
    the trial's task snapshot when there is one.

    Parameters
    ----------
    meta : dict
        Trial metadata: "task", or "task_spec"/"task_snapshot" with "task_kind"/"kind" (and "workspace").

    Returns
    -------
    TaskGeometry

    Raises
    ------
    ValueError
        If the metadata has no task spec or no task kind.
    """
    if meta.get("task") is not None:
        return TaskGeometry.from_task(meta["task"])
    kind = meta.get("task_kind") or meta.get("kind")
    spec_dict = meta.get("task_spec") or (meta.get("task_snapshot") or {}).get("spec")
    if spec_dict is None:
        raise ValueError("meta.task_spec: the trial has no task spec to label against")
    if kind is None:
        raise ValueError("meta.task_kind: the trial has no task kind to label against")
    ws = meta.get("workspace") or (meta.get("task_snapshot") or {}).get("workspace")
    workspace = Workspace.from_dict(ws) if isinstance(ws, dict) else (ws or DEFAULT_WORKSPACE)
    return TaskGeometry.from_task(build_task(parse_spec(kind, spec_dict), workspace))


def label_path(tip: np.ndarray | None, geometry: TaskGeometry, settings: LabelSettings = LabelSettings()) -> int:
    """Label a path-following segment: +1 iff the tip comes within R_o + margin of an obstacle centre.

    Parameters
    ----------
    tip : numpy.ndarray or None
        Shape (N, 2), tip positions over the segment (m).
    geometry : TaskGeometry
        Obstacles (m) and their radius R_o (m).
    settings : LabelSettings, optional
        The margin (m).

    Returns
    -------
    int
        +1 intentional, −1 unintentional (also for no tip or no obstacles).
    """
    if len(geometry.obstacles) == 0 or tip is None or len(tip) == 0:
        return -1
    d = np.linalg.norm(tip[:, None, :] - geometry.obstacles[None, :, :], axis=2)
    return 1 if float(d.min()) <= geometry.obstacle_radius + settings.margin else -1


def active_target(element: np.ndarray | None) -> int:
    """Return the most frequent non-negative element index over the segment.

    Parameters
    ----------
    element : numpy.ndarray or None
        The `element` channel over the segment.

    Returns
    -------
    int
        The active target, −1 if none.
    """
    if element is None:
        return -1
    e = np.asarray(element)
    e = e[e >= 0].astype(int)
    return int(np.bincount(e).argmax()) if len(e) else -1


def label_target(
    tip: np.ndarray | None,
    element: np.ndarray | None,
    geometry: TaskGeometry,
    settings: LabelSettings = LabelSettings(),
) -> int:
    """Label a target-reaching segment: +1 iff the active target has a not-helpful wall and the tip goes toward it.

    "Goes toward": its depth past the wall reaches `reach_fraction` of the target's own depth.

    Parameters
    ----------
    tip : numpy.ndarray or None
        Shape (N, 2), tip positions over the segment (m).
    element : numpy.ndarray or None
        The `element` channel over the segment (active target index, −1 none).
    geometry : TaskGeometry
        Targets, walls (px, py, nx, ny in m) and helpful flags.
    settings : LabelSettings, optional
        The reach fraction.

    Returns
    -------
    int
        +1 intentional, −1 otherwise.
    """
    k = active_target(element)
    if k < 0 or k >= len(geometry.targets) or bool(geometry.helpful[k]) or tip is None or len(tip) == 0:
        return -1
    px, py, nx, ny = geometry.walls[k]
    target_depth = (geometry.targets[k, 0] - px) * nx + (geometry.targets[k, 1] - py) * ny
    tip_depth = (tip[:, 0] - px) * nx + (tip[:, 1] - py) * ny
    if target_depth <= 0:  # inconsistent geometry: a "not helpful" wall must have the target inside
        return -1
    return 1 if float(tip_depth.max()) >= settings.reach_fraction * target_depth else -1


def label_segment(seg: Segment, geometry: TaskGeometry, settings: LabelSettings = LabelSettings()) -> int:
    """Label one segment by its task kind (`label_path` or `label_target`).

    Parameters
    ----------
    seg : Segment
        The segment (its tip and element channels).
    geometry : TaskGeometry
        The task's geometry.
    settings : LabelSettings, optional
        Labeller settings.

    Returns
    -------
    int
        +1 intentional, −1 unintentional.
    """
    if seg.task_kind == TaskKind.PATH:
        return label_path(seg.tip, geometry, settings)
    return label_target(seg.tip, seg.element, geometry, settings)


def label_segments(
    segments: Sequence[Segment], geometry: TaskGeometry, settings: LabelSettings = LabelSettings()
) -> list[Segment]:
    """Set `label` on every segment (in place) and return them.

    Parameters
    ----------
    segments : sequence of Segment
        Segments of one trial.
    geometry : TaskGeometry
        The task's geometry.
    settings : LabelSettings, optional
        Labeller settings.

    Returns
    -------
    list of Segment
        The same segment objects, labelled.
    """
    for seg in segments:
        seg.label = label_segment(seg, geometry, settings)
    return list(segments)


def agreement(segments: Sequence[Segment]) -> dict:
    """Compare the automatic label with the ground truth over segments that have a truth.

    Parameters
    ----------
    segments : sequence of Segment
        Labelled segments; those with `truth` None are skipped.

    Returns
    -------
    dict
        n, accuracy, kappa (Cohen's κ; NaN with one class or no pairs) and confusion, where
        confusion[i][j] counts truth i, label j with order (−1, +1) (rows observations, columns
        predictions, as thesis Table 2.2).
    """
    pairs = [(s.truth, s.label) for s in segments if s.truth is not None]
    if not pairs:
        return {"n": 0, "accuracy": float("nan"), "kappa": float("nan"), "confusion": [[0, 0], [0, 0]]}
    from sklearn.metrics import accuracy_score, cohen_kappa_score, confusion_matrix  # lazy: not at server start-up

    truth, label = np.array(pairs).T
    cm = confusion_matrix(truth, label, labels=[-1, 1])
    one_class = len(set(truth.tolist()) | set(label.tolist())) < 2
    kappa = float("nan") if one_class else float(cohen_kappa_score(truth, label))
    return {
        "n": int(len(pairs)),
        "accuracy": float(accuracy_score(truth, label)),
        "kappa": kappa,
        "confusion": cm.tolist(),
    }


def labelled_segments(
    samples: np.ndarray, meta: dict, task: Any = None, settings: LabelSettings = LabelSettings()
) -> list[Segment]:
    """Return the segments of one trial with automatic labels (and truth where recorded).

    Parameters
    ----------
    samples : numpy.ndarray
        The trial's samples, shape (N, N_CHANNELS).
    meta : dict
        Trial metadata (see `geometry_from_meta`).
    task : PathTask or TargetTask, optional
        The built task; else rebuilt from `meta["task_spec"]`.
    settings : LabelSettings, optional
        Labeller settings.

    Returns
    -------
    list of Segment
    """
    geometry = TaskGeometry.from_task(task) if task is not None else geometry_from_meta(meta)
    return label_segments(segments_from_trial(samples, meta), geometry, settings)
