"""Every channel the servo step records lands in the column device/contract.py COL names.

The compiled kernel (device/fast/kernel.py) and the Python loop (device/loop.py) write one row per sample;
test_fast_step.py shows the two rows equal, column for column.  Here each column is checked by what it
*means*, against an independent reference (pinocchio's kinematics, the constraint's law, the clock), so a
row written in the wrong order fails on both engines even where the two agree with each other.
"""

from __future__ import annotations

import numpy as np
import pytest

from device.contract import CHANNEL_NAMES, COL, N_CHANNELS, Phase, T
from device.default_protocol import DEFAULT_PATH_TASKS
from device.omni import SimulatedOmni
from device.virtual.cohort import simulate_trial
from device.virtual.params import draw_subjects
from device.workspace import DEFAULT_WORKSPACE as W

ENGINES = {"fast": "compiled", "reference": "python"}


@pytest.fixture(scope="module", params=list(ENGINES))
def trial(request):
    subject = draw_subjects(2, 16)[1]
    rows, meta = simulate_trial(subject, DEFAULT_PATH_TASKS[0], 16, 0, engine=request.param)
    assert meta["engine"] == ENGINES[request.param] and meta["completed"]
    assert rows.shape[1] == N_CHANNELS == len(CHANNEL_NAMES)
    return rows


def _cols(rows, *names):
    return rows[:, [COL[n] for n in names]]


def test_clock_columns(trial):
    n = len(trial)
    assert np.array_equal(trial[:, COL["t_sim"]], np.arange(n) * T)
    t_cpu = trial[:, COL["t_cpu"]]
    assert np.all(np.diff(t_cpu) >= 0) and t_cpu[-1] > 0  # a wall clock: not t_sim's values, never back


def test_tip_is_the_kinematics_of_the_joints_and_torque_is_jt_f(trial):
    """x, y, z = FK(q0, q1, q2); tau_cmd = J(q)^T (f + fb); tau = tau_cmd where not saturated (pinocchio)."""
    omni = SimulatedOmni()
    q, tip = _cols(trial, "q0", "q1", "q2"), _cols(trial, "x", "y", "z")
    force = _cols(trial, "fx", "fy", "fz") + _cols(trial, "fbx", "fby", "fbz")
    cmd, tau = _cols(trial, "tau_cmd0", "tau_cmd1", "tau_cmd2"), _cols(trial, "tau0", "tau1", "tau2")
    assert np.ptp(q, axis=0).min() > 1e-3 and np.abs(cmd).max() > 1e-3  # the joints move, torque is commanded
    for k in np.linspace(0, len(trial) - 1, 60).astype(int):
        assert np.allclose(omni.fk(q[k]), tip[k], rtol=0, atol=1e-12)
        assert np.allclose(omni.jacobian_at(q[k]).T @ force[k], cmd[k], rtol=0, atol=1e-12)
    free = trial[:, COL["saturated"]] == 0
    assert free.any() and np.array_equal(tau[free], cmd[free])
    assert set(np.unique(trial[:, COL["saturated"]])) <= {0.0, 1.0}


def test_constraint_columns_follow_the_guidance_law(trial):
    """penetration = |tip − x_eq| − r (Eq. 2.16–2.18, r = 1 mm in the default path tasks); the force pulls
    the tip towards x_eq; fz = 0; no boundary force inside the box (default tasks stay inside it)."""
    x, y, qx, qy = _cols(trial, "x", "y", "xeq_x", "xeq_y").T
    pen, fx, fy = _cols(trial, "penetration", "fx", "fy").T
    follow = trial[:, COL["phase"]] == Phase.FOLLOW
    d = np.hypot(x - qx, y - qy)
    assert follow.any() and np.allclose((d - pen)[follow], 1e-3, rtol=0, atol=1e-12)
    pushed = np.hypot(fx, fy) > 0
    assert pushed.sum() > 100 and np.all(pen[pushed] > 0)
    assert np.all(fx[pushed] * (qx - x)[pushed] + fy[pushed] * (qy - y)[pushed] > 0)
    assert np.all(trial[:, COL["fz"]] == 0)
    inside = (W.x_min <= x) & (x <= W.x_max) & (W.y_min <= y) & (y <= W.y_max)
    assert inside.all() and np.all(_cols(trial, "fbx", "fby", "fbz") == 0)


def test_hand_velocity_and_label_columns(trial):
    """hx, hy, hz track the tip (the hand drives it through a spring); vx and vy are the tip's velocity
    (FOAW, Eq. 2.13: each correlates with its own axis' central difference more than with the other's);
    intent is ±1, element an index or −1, phase a Phase code running START/FOLLOW … DONE."""
    hand, tip = _cols(trial, "hx", "hy", "hz"), _cols(trial, "x", "y", "z")
    assert np.median(np.abs(hand - tip), axis=0).max() < 2e-3
    L = 25
    diff = (tip[2 * L :] - tip[: -2 * L]) / (2 * L * T)
    vel = _cols(trial, "vx", "vy")[L:-L]
    corr = np.corrcoef(np.hstack([vel, diff[:, :2]]).T)[:2, 2:]  # rows vx, vy; columns dx, dy
    assert corr[0, 0] > corr[1, 0] and corr[1, 1] > corr[0, 1] and min(corr[0, 0], corr[1, 1]) > 0.3
    assert set(np.unique(trial[:, COL["intent"]])) == {-1.0, 1.0}
    element = trial[:, COL["element"]]
    assert np.array_equal(element, np.round(element)) and element.min() >= -1 and element.max() >= 0
    phase = trial[:, COL["phase"]]
    assert set(np.unique(phase)) <= {float(p) for p in Phase} and phase[-1] == Phase.DONE
    assert phase[0] in (Phase.START, Phase.FOLLOW)
