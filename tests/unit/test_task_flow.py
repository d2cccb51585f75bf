"""Task flows on scripted tip paths: phases, element, active wall, timings."""

import numpy as np
import pytest

from device import task_flow as tf


class ActiveHolder:
    active = 99


def drive(flow, tips, t0=0.0, dt=1e-3):
    """Feed scripted tip positions; return the phase and element per sample."""
    phases, elements = [], []
    for k, (x, y) in enumerate(tips):
        flow.update(t0 + k * dt, x, y)
        phases.append(flow.phase)
        elements.append(flow.element)
    return np.array(phases), np.array(elements)


def line(a, b, n):
    return [tuple(p) for p in np.linspace(a, b, n)]


def test_phase_codes_unique_and_named():
    codes = [tf.NONE, tf.START, tf.FOLLOW, tf.CENTRE, tf.REACH, tf.HOLD, tf.RETURN, tf.DONE]
    assert len(set(codes)) == len(codes)
    assert set(tf.PHASE_LABELS) == set(codes)


@pytest.mark.parametrize("start_end", [0, 1, None])
def test_path_flow_start_follow_done(start_end):
    pts = np.column_stack([np.linspace(-0.05, 0.05, 1001), np.zeros(1001)])
    flow = tf.PathFlow(points=pts, obstacles=[(0.0, 0.0)], obstacle_radius=0.005, start_end=start_end)
    first = pts[-1] if start_end == 1 else pts[0]
    last = pts[0] if start_end == 1 else pts[-1]
    # approach from 20 mm away, then along the path to the opposite end
    tips = line(first + (0, 0.02), first, 200) + line(first, last, 1000)
    ph, el = drive(flow, tips)
    k_follow = int(np.argmax(ph == tf.FOLLOW))
    # FOLLOW starts exactly when the tip comes within 3 mm of the start end
    d = np.hypot(*(np.array(tips) - first).T)
    assert k_follow == int(np.argmax(d <= tf.DEFAULT_TOL))
    assert np.all(ph[:k_follow] == tf.START)
    k_done = int(np.argmax(ph == tf.DONE))
    d_end = np.hypot(*(np.array(tips) - last).T)
    assert k_done == int(np.argmax(d_end <= tf.DEFAULT_TOL)) and flow.done and not flow.enforce
    assert flow.start_end == (1 if start_end == 1 else 0)
    # element: the obstacle while within 5 + 10 mm of its centre, else -1
    d_obs = np.hypot(*np.array(tips).T)
    assert np.array_equal(el, np.where(d_obs <= 0.015, 0, -1))


def test_path_flow_start_end_none_picks_the_end_reached():
    pts = [(-0.05, 0.0), (0.05, 0.0)]
    flow = tf.PathFlow(points=pts, start_end=None)
    drive(flow, line((0.05, 0.01), (0.05, 0.0), 50))
    assert flow.phase == tf.FOLLOW and flow.start_end == 1
    drive(flow, line((0.05, 0.0), (-0.0485, 0.0), 100))
    assert flow.done


def test_path_flow_nearest_of_several_obstacles():
    flow = tf.PathFlow(points=[(0, 0), (1, 0)], obstacles=[(0, 0), (0.01, 0)], obstacle_radius=0.002)
    assert flow.nearest_obstacle(0.004, 0.0) == 0
    assert flow.nearest_obstacle(0.006, 0.0) == 1
    assert flow.nearest_obstacle(0.5, 0.0) == -1


def test_target_flow_full_cycle():
    centre = (0.0, -0.03)
    targets = [(0.04, -0.03), (0.0, 0.0)]
    c = ActiveHolder()
    flow = tf.TargetFlow(centre=centre, targets=targets, constraint=c, hold_time=0.5)
    assert c.active == -1 and flow.phase == tf.CENTRE
    tips = [(0.0, -0.02)] * 10 + [centre] * 5  # reach the centre: REACH target 0
    ph, el = drive(flow, tips)
    assert ph[9] == tf.CENTRE and ph[10] == tf.REACH and c.active == 0 and el[-1] == 0
    t = 0.015
    flow.update(t, 0.0395, -0.03)  # within the hold tolerance: HOLD
    assert flow.phase == tf.HOLD
    flow.update(t + 0.3, 0.0395, -0.03)
    assert flow.phase == tf.HOLD
    flow.update(t + 0.31, 0.045, -0.03)  # left the tolerance: back to REACH
    assert flow.phase == tf.REACH
    flow.update(t + 0.32, 0.04, -0.03)
    flow.update(t + 0.81, 0.04, -0.03)  # 0.49 s < 0.5 s: still HOLD
    assert flow.phase == tf.HOLD
    flow.update(t + 0.83, 0.04, -0.03)  # ≥ 0.5 s: RETURN, wall still active
    assert flow.phase == tf.RETURN and c.active == 0
    flow.update(t + 0.9, *centre)  # back at centre: next target
    assert flow.phase == tf.REACH and c.active == 1 and flow.active_target == 1
    flow.update(1.0, 0.0, 0.0)
    flow.update(1.6, 0.0, 0.0)
    flow.update(1.7, *centre)
    assert flow.done and flow.phase == tf.DONE and c.active == -1 and flow.element == -1
    assert len(flow.reached) == 2


def test_target_flow_hold_tolerance_is_tight_and_the_centre_tolerance_is_not():
    """On a target = within DEFAULT_TARGET_TOL (1.2 mm) of it; back at the centre = within DEFAULT_TOL (3 mm)."""
    assert tf.DEFAULT_TARGET_TOL < tf.DEFAULT_TOL
    target = (0.02, 0.0)
    flow = tf.TargetFlow(centre=(0, 0), targets=[target], hold_time=0.1)
    flow.update(0.0, 0.0029, 0.0)  # 2.9 mm from the centre: reached it
    assert flow.phase == tf.REACH
    for d in (2.0e-3, 1.3e-3, 1.21e-3):  # outside the hold tolerance (but within 3 mm)
        flow.update(0.01, target[0] - d, 0.0)
        assert flow.phase == tf.REACH
    flow.update(0.02, target[0] - 0.8e-3, 0.8e-3)  # 1.13 mm away: on the target
    assert flow.phase == tf.HOLD
    flow.update(0.03, target[0] + 1.25e-3, 0.0)  # out again: the hold clock restarts
    assert flow.phase == tf.REACH
    flow.update(0.04, target[0] + 1.19e-3, 0.0)
    flow.update(0.13, target[0] + 1.19e-3, 0.0)  # 0.09 s < 0.1 s
    assert flow.phase == tf.HOLD
    flow.update(0.14, *target)
    assert flow.phase == tf.RETURN
    custom = tf.TargetFlow(centre=(0, 0), targets=[target], hold_tol=0.003)
    custom.update(0.0, 0.0, 0.0)
    custom.update(0.01, target[0] - 2.9e-3, 0.0)  # an explicit hold_tol still applies
    assert custom.phase == tf.HOLD
    with pytest.raises(ValueError, match="hold_tol"):
        tf.TargetFlow(centre=(0, 0), targets=[target], hold_tol=0.0)


def test_target_flow_order_and_errors():
    flow = tf.TargetFlow(centre=(0, 0), targets=[(0.01, 0), (0, 0.01)], order=[1, 0], hold_time=0)
    flow.update(0, 0, 0)
    assert flow.active_target == 1
    with pytest.raises(ValueError, match="order"):
        tf.TargetFlow(centre=(0, 0), targets=[(0.01, 0)], order=[1])
    with pytest.raises(ValueError, match="targets"):
        tf.TargetFlow(centre=(0, 0), targets=np.zeros((0, 2)))
    with pytest.raises(ValueError, match="start_end"):
        tf.PathFlow(points=[(0, 0), (1, 0)], start_end=2)


def test_flows_accept_task_objects():
    from device.default_protocol import DEFAULT_PROTOCOL
    from device.tasks import DEFAULT_WORKSPACE, PathTaskSpec, TargetTaskSpec, build_task

    path_spec = next(s for s in DEFAULT_PROTOCOL if isinstance(s, PathTaskSpec))
    target_spec = next(s for s in DEFAULT_PROTOCOL if isinstance(s, TargetTaskSpec))
    pt = build_task(path_spec, DEFAULT_WORKSPACE)
    flow = tf.PathFlow(pt, start_end=1)
    assert flow.ends[0] == tuple(pt.path.points[0]) and len(flow._obstacles) == len(pt.obstacles)
    tt = build_task(target_spec, DEFAULT_WORKSPACE)
    c = ActiveHolder()
    flow = tf.TargetFlow(tt, c)
    flow.update(0.0, *tt.centre)
    assert c.active == 0 and flow.targets[0] == tuple(tt.targets[0])
