"""Task design geometry (device/tasks.py) against closed forms, scipy references and the thesis's rules."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.stats import binom

from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_PROTOCOL, DEFAULT_TARGET_TASKS, DEFAULT_TASK_NAMES
from device.tasks import (
    PATH_SPACING,
    PathTaskSpec,
    TargetTaskSpec,
    TaskValidationError,
    build_path_task,
    build_target_task,
    build_task,
    parse_spec,
    spec_to_dict,
    spec_with,
    task_geometry_dict,
)
from device.workspace import DEFAULT_WORKSPACE, Workspace

MM = 1e-3
PATH = PathTaskSpec(
    start=(-0.07, -0.035, 0.0),
    end=(0.07, -0.03, 0.0),
    n_middle=4,
    scale=0.01,
    n_obstacles=3,
    obstacle_radius=0.005,
    tube_radius=0.001,
    K=500.0,
    D=0.5,
    seed=7,
)
TARGET = TargetTaskSpec(
    centre=(0.0, -0.0325), n_targets=6, radius=0.025, d_helpful=0.004, d_not_helpful=0.006, K=800.0, D=0.5, seed=3
)


def _arc_length(spline, a, b):
    d = spline.derivative()
    return quad(lambda t: float(np.hypot(*d(t))), a, b, limit=200, epsabs=1e-13)[0]


def _polyline_distance(points, c):
    """Exact distance of c from the polyline (projection clamped onto each segment); index of the nearest."""
    a, b = points[:-1], points[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", c - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    d = np.hypot(*(a + t[:, None] * ab - c).T)
    return float(d.min()), int(np.argmin(d))


def _point_line_distance(p, a, b):
    """Distance of p from the infinite line through a and b."""
    (px, py), (ax, ay), (bx, by) = p, a, b
    return abs((bx - ax) * (ay - py) - (ax - px) * (by - ay)) / math.hypot(bx - ax, by - ay)


# ---------------------------------------------------------------- path-following
def test_middle_points_scattered_uniformly_around_equal_spacing():
    task = build_path_task(PATH)
    a, b = np.array(PATH.start[:2]), np.array(PATH.end[:2])
    base = a + (np.arange(1, 5) / 5)[:, None] * (b - a)
    offset = task.control_points[1:-1] - base
    assert np.all(np.abs(offset) <= PATH.scale)
    assert np.allclose(task.control_points[0], a) and np.allclose(task.control_points[-1], b)
    expected = np.random.default_rng(PATH.seed).uniform(-PATH.scale, PATH.scale, size=(4, 2))
    assert np.allclose(offset, expected, rtol=0, atol=1e-15)  # U(−s, +s) per coordinate, from the seed


def test_spline_passes_through_its_points_with_chord_length_parameter():
    task = build_path_task(PATH)
    chords = np.hypot(*np.diff(task.control_points, axis=0).T)
    assert np.allclose(task.knots, np.concatenate([[0], np.cumsum(chords)]), atol=1e-15)
    assert np.max(np.abs(task.spline(task.knots) - task.control_points)) < 1e-12
    # the dense path contains every control point (knots are kept exactly)
    dense = task.path.points
    for p in task.control_points:
        assert np.min(np.hypot(*(dense - p).T)) < 1e-12


def test_dense_path_spacing_and_length_match_the_spline_arc_length():
    task = build_path_task(PATH)
    steps = np.hypot(*np.diff(task.path.points, axis=0).T)
    assert steps.max() <= PATH_SPACING * (1 + 1e-6)
    assert steps.min() > 0.4 * PATH_SPACING
    exact = sum(_arc_length(task.spline, a, b) for a, b in zip(task.knots[:-1], task.knots[1:]))
    assert task.length == pytest.approx(exact, rel=1e-6)
    assert np.allclose(task.arclength, np.concatenate([[0], np.cumsum(steps)]), atol=1e-7)


@pytest.mark.parametrize("n_obstacles", [1, 3, 5])
def test_obstacles_lie_on_the_path_at_equal_arc_lengths(n_obstacles):
    spec = replace(PATH, n_obstacles=n_obstacles, obstacle_radius=0.004)
    task = build_path_task(spec)
    assert task.obstacles.shape == (n_obstacles, 2)
    dense = task.path.points
    for k, c in enumerate(task.obstacles, start=1):
        s_true = k * task.length / (n_obstacles + 1)
        dist, i = _polyline_distance(dense, c)
        assert dist < 1e-7  # on the path (chord sagitta << 1 µm)
        assert task.arclength[i] == pytest.approx(s_true, abs=PATH_SPACING)
        assert task.obstacle_arclength[k - 1] == pytest.approx(s_true, rel=1e-12)
        # independent: arc length integrated on the spline (scipy quad) up to the obstacle's parameter
        ts = np.linspace(0, task.knots[-1], 20001)
        tk = ts[np.argmin(np.hypot(*(task.spline(ts) - c).T))]
        assert _arc_length(task.spline, 0, tk) == pytest.approx(s_true, abs=2 * task.knots[-1] / 20000)


def test_straight_path_without_scatter_is_the_segment():
    spec = replace(PATH, n_middle=3, scale=0.0, n_obstacles=3)
    task = build_path_task(spec)
    a, b = np.array(spec.start[:2]), np.array(spec.end[:2])
    L = float(np.hypot(*(b - a)))
    assert task.length == pytest.approx(L, rel=1e-12)
    assert np.allclose(task.obstacles, a + (np.arange(1, 4) / 4)[:, None] * (b - a), atol=1e-12)
    assert max(_point_line_distance(p, a, b) for p in task.path.points) < 1e-12


def test_same_seed_same_geometry_and_other_seed_differs():
    g1 = task_geometry_dict(build_path_task(PATH))
    g2 = task_geometry_dict(build_path_task(replace(PATH)))
    g3 = task_geometry_dict(build_path_task(replace(PATH, seed=8)))
    assert g1 == g2
    assert g1["control_points"] != g3["control_points"]
    t1 = task_geometry_dict(build_target_task(TARGET))
    assert t1 == task_geometry_dict(build_target_task(replace(TARGET)))


# ---------------------------------------------------------------- target-reaching
@pytest.mark.parametrize("n", [1, 2, 3, 6, 8])
def test_targets_on_the_circle_at_equal_angles(n):
    task = build_target_task(replace(TARGET, n_targets=n))
    rel = task.targets - np.array(TARGET.centre)
    assert np.allclose(np.hypot(*rel.T), TARGET.radius, atol=1e-15)
    alpha = np.arctan2(rel[:, 1], rel[:, 0])
    assert np.allclose(np.mod(np.diff(np.unwrap(alpha)), 2 * math.pi), 2 * math.pi / n if n > 1 else 0, atol=1e-12)
    assert alpha[0] == pytest.approx(0.0, abs=1e-15)


def test_walls_before_or_beyond_the_target_at_the_set_distances():
    task = build_target_task(TARGET)
    centre = np.array(TARGET.centre)
    for tgt, wall, seg, normal, helpful in zip(
        task.targets, task.walls, task.wall_segments, task.normals, task.helpful
    ):
        u = (tgt - centre) / TARGET.radius
        assert np.allclose(normal, u, atol=1e-15)  # away from the centre
        assert abs(np.dot(seg[1] - seg[0], u)) < 1e-15  # perpendicular to centre→target
        d_target = _point_line_distance(tgt, *seg)
        d_centre = _point_line_distance(centre, *seg)
        want = TARGET.d_helpful if helpful else TARGET.d_not_helpful
        assert d_target == pytest.approx(want, abs=1e-12)
        assert d_centre == pytest.approx(TARGET.radius + (want if helpful else -want), abs=1e-12)
        # helpful: target on the safe side; not helpful: target inside the forbidden region; centre always safe
        assert (wall.depth(*tgt) < 0) == bool(helpful)
        assert wall.depth(*centre) < 0
        assert wall.depth(*tgt) == pytest.approx(-want if helpful else want, abs=1e-12)


def test_helpful_share_is_half_over_many_seeds():
    n, seeds = 8, 2000
    helpful = sum(int(build_target_task(replace(TARGET, n_targets=n, seed=s)).helpful.sum()) for s in range(seeds))
    trials = n * seeds
    lo, hi = binom.ppf(0.0005, trials, 0.5), binom.ppf(0.9995, trials, 0.5)
    assert lo <= helpful <= hi
    mixed = [build_target_task(replace(TARGET, n_targets=n, seed=s)).helpful for s in range(20)]
    assert len({tuple(h) for h in mixed}) > 10  # the seed really changes the draw


def test_geometry_dict_shapes():
    g = task_geometry_dict(build_target_task(TARGET))
    assert g["kind"] == "target" and len(g["targets"]) == 6 and len(g["walls"]) == 6
    assert {"a", "b", "normal", "helpful", "target"} <= set(g["walls"][0])
    assert [w["target"] for w in g["walls"]] == list(range(6))
    p = task_geometry_dict(build_path_task(PATH))
    assert set(p) == {
        "kind",
        "control_points",
        "path",
        "obstacles",
        "obstacle_radius",
        "tube_radius",
        "start",
        "end",
        "length",
    }
    for w in g["walls"]:  # drawable segments stay inside the workspace rectangle
        for x, y in (w["a"], w["b"]):
            assert DEFAULT_WORKSPACE.contains(x, y, tol=1e-12)


# ---------------------------------------------------------------- protocol, dicts
def test_default_protocol_validates_and_spans_the_factors():
    assert len(DEFAULT_PROTOCOL) == 20 and len(DEFAULT_TASK_NAMES) == 20
    assert all(isinstance(s, PathTaskSpec) for s in DEFAULT_PROTOCOL[:10])
    assert all(isinstance(s, TargetTaskSpec) for s in DEFAULT_PROTOCOL[10:])
    tasks = [build_task(s, DEFAULT_WORKSPACE) for s in DEFAULT_PROTOCOL]
    paths, targets = tasks[:10], tasks[10:]
    assert len({t.spec.n_obstacles for t in paths}) >= 4 and len({t.obstacle_radius for t in paths}) >= 4
    assert len({t.tube_radius for t in paths}) >= 4
    assert max(t.length for t in paths) > 1.8 * min(t.length for t in paths)
    assert len({t.spec.n_targets for t in targets}) >= 5 and len({t.spec.radius for t in targets}) >= 5
    assert len({t.K for t in targets}) >= 4
    assert len(DEFAULT_PATH_TASKS) == len(DEFAULT_TARGET_TASKS) == 10
    assert all(s.start[2] == DEFAULT_WORKSPACE.z_plane for s in DEFAULT_PATH_TASKS)


@pytest.mark.parametrize("spec", [PATH, TARGET])
def test_spec_dict_round_trip(spec):
    kind = "path" if isinstance(spec, PathTaskSpec) else "target"
    d = spec_to_dict(spec)
    assert parse_spec(kind, d) == spec
    assert task_geometry_dict(build_task(parse_spec(kind, d))) == task_geometry_dict(build_task(spec))


# ---------------------------------------------------------------- validation names the field
BAD_PATH = [
    (dict(end=(0.095, -0.03, 0.0)), "end", "x_max"),
    (dict(start=(-0.07, -0.075, 0.0)), "start", "y_min"),
    (dict(start=(-0.07, -0.03, 0.04)), "start", "z"),
    (dict(end=(0.07, 0.0045, 0.0)), "end", "y_max"),  # point inside, its tube is not
    (dict(scale=0.05, seed=1), "scale", "workspace"),
    (dict(n_middle=-1), "n_middle", "between"),
    (dict(n_middle=2.5), "n_middle", "whole"),
    (dict(scale=-0.001), "scale", "≥"),
    (dict(n_obstacles=30), "n_obstacles", "between"),
    (dict(obstacle_radius=0.0), "obstacle_radius", ">"),
    (dict(obstacle_radius=0.0005), "obstacle_radius", "tube"),
    (dict(n_obstacles=12, obstacle_radius=0.008), "obstacle_radius", "overlap"),
    (
        dict(n_obstacles=1, obstacle_radius=0.025, start=(-0.02, -0.035, 0.0), end=(0.02, -0.035, 0.0), n_middle=0),
        "obstacle_radius",
        "start",
    ),
    (dict(tube_radius=-1.0), "tube_radius", ">"),
    (dict(K=0.0), "K", ">"),
    (dict(K=float("nan")), "K", "finite"),
    (dict(D=-0.1), "D", "≥"),
    (dict(seed=-3), "seed", "between"),
    (dict(start=(0.0, 0.0)), "start", "3"),
    (dict(end=(-0.0699, -0.035, 0.0)), "end", "from the start"),
]
BAD_TARGET = [
    (dict(centre=(0.1, -0.03)), "centre", "x_max"),
    (dict(radius=0.045), "radius", "target"),
    (dict(d_not_helpful=0.025), "d_not_helpful", "smaller than the radius"),
    (dict(n_targets=0), "n_targets", "between"),
    (dict(n_targets=20, radius=0.005, d_not_helpful=0.001), "n_targets", "closer"),
    (dict(radius=-0.01), "radius", ">"),
    (dict(d_helpful=0.0), "d_helpful", ">"),
    (dict(K=1e5), "K", "≤"),
    (dict(seed=1.5), "seed", "whole"),
    (dict(centre=(0.0, "a")), "centre", "numbers"),
]


@pytest.mark.parametrize("change,field,words", BAD_PATH)
def test_path_validation_names_the_field(change, field, words):
    with pytest.raises(TaskValidationError) as e:
        build_path_task(spec_with(PATH, **change))  # a field's own rule is met first, at the copy
    assert e.value.field == field and words in e.value.reason, e.value


@pytest.mark.parametrize("change,field,words", BAD_TARGET)
def test_target_validation_names_the_field(change, field, words):
    with pytest.raises(TaskValidationError) as e:
        build_target_task(spec_with(TARGET, **change))
    assert e.value.field == field and words in e.value.reason, e.value


def test_helpful_wall_outside_the_workspace_names_d_helpful():
    spec = replace(TARGET, n_targets=4, radius=0.03, d_helpful=0.009, seed=0)
    task = build_target_task(replace(spec, d_helpful=0.001))
    assert task.helpful[1] or task.helpful[3]  # a wall on the ±y axis is helpful for this seed
    with pytest.raises(TaskValidationError) as e:
        build_target_task(spec)
    assert e.value.field == "d_helpful" and "wall" in e.value.reason


def test_smaller_workspace_refuses_a_default_task():
    small = Workspace(x_min=-0.05, x_max=0.05)
    with pytest.raises(TaskValidationError) as e:
        build_path_task(DEFAULT_PATH_TASKS[0], small)
    assert e.value.field == "start" and "x_min" in e.value.reason


@pytest.mark.parametrize(
    "kind,d,field",
    [
        ("path", {**spec_to_dict(PATH), "colour": 1}, "colour"),
        ("path", {k: v for k, v in spec_to_dict(PATH).items() if k != "scale"}, "scale"),
        ("path", {**spec_to_dict(PATH), "start": [0, 0]}, "start"),
        ("path", {**spec_to_dict(PATH), "n_middle": "3"}, "n_middle"),
        ("target", {**spec_to_dict(TARGET), "radius": True}, "radius"),
        ("circle", {}, "kind"),
    ],
)
def test_parse_spec_names_the_field(kind, d, field):
    with pytest.raises(TaskValidationError) as e:
        parse_spec(kind, d)
    assert e.value.field == field
