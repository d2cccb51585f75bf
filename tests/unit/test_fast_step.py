"""The compiled servo step (device/fast) against the reference Python loop (device/loop.py ServoLoop):
whole trials of both task kinds equal to 1e-9, and the loop's safety properties (saturation keeps the
direction, NaN hand releases it, boundary spring recorded apart) hold on the compiled step too."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from device import task_flow as tf
from device.constraints import GuidanceConstraint, RegionalConstraint
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_TARGET_TASKS
from device.fast.runner import FastLoop, HandPlan
from device.geometry import Wall
from device.loop import BOUNDARY_STIFFNESS, ServoLoop
from device.loop_runners import run_fast
from device.omni import SimulatedOmni
from device.recorder import COL, Recorder
from device.tasks import build_task
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects, trial_seed
from device.workspace import DEFAULT_WORKSPACE as W
from tests.same_samples import STABLE, assert_same_samples


class Replay:
    """A Python HandInput replaying recorded hand positions (the reference side of a replayed trial)."""

    def __init__(self, hx, hy, intent):
        self.hx, self.hy, self.intent = list(hx), list(hy), list(intent)

    def hand(self, t, state):
        k = min(int(t * 1000.0 + 0.5), len(self.hx) - 1)
        return self.hx[k], self.hy[k], int(self.intent[k])


@pytest.fixture(scope="module")
def subject():
    return draw_subjects(2, 16)[1]


@pytest.mark.parametrize("j", [0, 3])
def test_path_trial_with_the_virtual_subject_equals_the_reference(subject, j):
    fast, meta_f = simulate_trial(subject, DEFAULT_PATH_TASKS[j], 16, j, engine="fast")
    ref, meta_r = simulate_trial(subject, DEFAULT_PATH_TASKS[j], 16, j, engine="reference")
    assert meta_f["engine"] == "compiled" and meta_r["engine"] == "python"
    assert meta_f["completed"] == meta_r["completed"] is True
    assert_same_samples(fast, ref)
    assert np.any(fast[:, COL["penetration"]] > 0) and np.any(fast[:, COL["intent"]] == 1)  # detours happen
    again, _ = simulate_trial(subject, DEFAULT_PATH_TASKS[j], 16, j, engine="fast")
    assert np.array_equal(again[:, STABLE], fast[:, STABLE])  # deterministic


def _target_trial(hx, hy, intent, spec, start, fast):
    ws = W
    task = build_task(spec, ws)
    dev = SimulatedOmni()
    dev.place_tip(start[0], start[1], ws.z_plane)
    con = RegionalConstraint(list(task.walls), task.K, task.D)
    flow = tf.TargetFlow(task, con)
    if fast:
        return FastLoop(dev, con, flow, HandPlan.replay(hx, hy, intent), ws).run(len(hx))
    rec = Recorder()
    loop = ServoLoop(dev, con, rec, Replay(hx, hy, intent), ws, flow=flow)
    run_fast(loop, until=lambda s: s.done, max_steps=len(hx))
    return rec.to_array()


def test_target_trial_replayed_equals_the_reference(subject):
    """A whole target-reaching trial: the virtual subject's hand (recorded by the reference run) replayed
    through both steps gives the same samples, and the same samples as the original trial."""
    spec = DEFAULT_TARGET_TASKS[1]
    orig, meta = simulate_trial(subject, spec, 16, 11, engine="reference")
    assert meta["completed"]
    hx, hy, it = orig[:, COL["hx"]], orig[:, COL["hy"]], orig[:, COL["intent"]]
    # the trial's start: centre + the first draw of the trial's stream (device/virtual/cohort.py)
    offset = np.random.default_rng(trial_seed(16, subject.index, 11)).normal(0.0, 3e-3, 2)
    centre = build_task(spec, W).centre
    start = (float(centre[0] + offset[0]), float(centre[1] + offset[1]))
    fast = _target_trial(hx, hy, it, spec, start, True)
    ref = _target_trial(hx, hy, it, spec, start, False)
    assert_same_samples(fast, ref)
    assert_same_samples(fast, orig)
    phases = set(fast[:, COL["phase"]].astype(int).tolist())
    assert {tf.REACH, tf.HOLD, tf.RETURN, tf.DONE} <= phases  # (CENTRE is left at the first sample)
    assert np.any(fast[:, COL["penetration"]] > 0)


def _wall_fast(hx, hy, n, K=800.0, D=1.0, place=None):
    wall = RegionalConstraint([Wall(0.02, 0.0, 1.0, 0.0)], K, D)
    flow = tf.TargetFlow(centre=(0.0, -0.01), targets=[(0.03, -0.01)], hold_time=1e9)
    dev = SimulatedOmni()
    if place is not None:
        dev.place_tip(*place)
    return FastLoop(dev, wall, flow, HandPlan.replay(hx, hy, np.ones(n)), W).run(n)


def test_nan_hand_releases_and_zeroes_force_on_the_compiled_step():
    n = 1500
    t = np.arange(n) * 1e-3
    hx = 0.03 * np.sin(2 * np.pi * 0.7 * t)
    hy = -0.02 + 0.01 * np.sin(2 * np.pi * 1.3 * t)
    bad = (t >= 0.5) & (t < 0.8)
    hx[bad] = math.nan
    a = _wall_fast(hx, hy, n)
    force_cols = [COL[c] for c in ("fx", "fy", "fz", "fbx", "fby", "fbz", "tau0", "tau1", "tau2")]
    assert np.all(a[bad][:, force_cols] == 0.0)
    assert np.all(np.isnan(a[bad][:, COL["hx"]]))
    assert np.all(np.isfinite(a[~bad]))
    assert np.abs(a[t < 0.5][:, COL["fx"]]).max() > 0.0  # the wall was hit before the NaN window


def test_boundary_spring_on_the_compiled_step():
    n = 1500
    a = _wall_fast(np.full(n, W.x_max), np.zeros(n), n, place=(W.x_max + 0.004, 0.0, 0.0))
    row = a[0]
    assert row[COL["x"]] > W.x_max
    assert row[COL["fbx"]] == pytest.approx(-BOUNDARY_STIFFNESS * (row[COL["x"]] - W.x_max), rel=1e-12)
    assert row[COL["fx"]] == 0.0 and row[COL["fby"]] == 0.0
    assert a[-1, COL["x"]] <= W.x_max + 2e-4


finite = st.floats(-1e3, 1e3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(ix=st.floats(0, 1), iy=st.floats(0, 1), dx=finite, dy=finite)
def test_saturation_keeps_direction_on_the_compiled_step(ix, iy, dx, dy):
    """A stiff guidance tube, the tip placed off it: the step's J^T F is scaled as a whole to the limit."""
    x = W.x_min + ix * (W.x_max - W.x_min)
    y = W.y_min + iy * (W.y_max - W.y_min)
    task = build_task(DEFAULT_PATH_TASKS[0], W)
    con = GuidanceConstraint(task.path, 0.0, 5e4, 0.0)
    flow = tf.PathFlow(task, start_end=0)
    flow.phase, flow.enforce = tf.FOLLOW, True
    dev = SimulatedOmni()
    dev.place_tip(x, y, W.z_plane)
    row = FastLoop(dev, con, flow, HandPlan.replay([x + 1e-3 * dx / 1e3], [y + 1e-3 * dy / 1e3]), W).run(1)[0]
    cmd, tau = row[COL["tau_cmd0"] : COL["tau_cmd2"] + 1], row[COL["tau0"] : COL["tau2"] + 1]
    lim = np.array(W.tau_max)
    assert np.all(np.abs(tau) <= lim * (1 + 1e-12))
    J = dev.jacobian_at(row[COL["q0"] : COL["q2"] + 1])
    F = np.array([row[COL["fx"]] + row[COL["fbx"]], row[COL["fy"]] + row[COL["fby"]], row[COL["fbz"]]])
    assert np.allclose(cmd, J.T @ F, rtol=1e-9, atol=1e-12)
    s = np.max(np.abs(cmd) / lim)
    if s > 1:
        assert row[COL["saturated"]] == 1 and np.allclose(tau, cmd / s, rtol=1e-12, atol=0)
    else:
        assert row[COL["saturated"]] == 0 and np.array_equal(tau, cmd)


def test_unknown_engine_is_refused_by_name(subject):
    with pytest.raises(ValueError, match="engine"):
        simulate_trial(subject, DEFAULT_PATH_TASKS[0], 16, 0, engine="turbo")
