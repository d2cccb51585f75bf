"""ServoLoop: force balance against a wall, determinism, NaN safety, saturation property, boundary spring,
task-flow channels, real-time runner."""

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from device import task_flow as tf
from device.constraints import RegionalConstraint
from device.geometry import Wall
from device.hand import HAND_STIFFNESS
from device.loop import BOUNDARY_STIFFNESS, ServoLoop
from device.loop_runners import RealTimeRunner, run_fast
from device.loop_state import FixedHand
from device.omni import SimulatedOmni
from device.recorder import COL, Recorder
from device.workspace import DEFAULT_WORKSPACE as W


class Out:
    def __init__(self, fx=0.0, fy=0.0):
        self.fx, self.fy, self.qx, self.qy, self.penetration, self.element = fx, fy, 0.0, 0.0, 0.0, -1


class FixedForce:
    def __init__(self):
        self.out = Out()

    def force(self, x, y, vx, vy):
        return self.out


class ScriptHand:
    """Hand toward a wall and back, deterministic in t; NaN on a window of samples if asked."""

    def __init__(self, nan_window=None):
        self.nan_window = nan_window

    def hand(self, t, state):
        if self.nan_window and self.nan_window[0] <= t < self.nan_window[1]:
            return math.nan, 0.0, 1
        return 0.03 * math.sin(2 * math.pi * 0.7 * t), -0.02 + 0.01 * math.sin(2 * math.pi * 1.3 * t), 1


def wall_loop(K, hand, D=0.0):
    wall = RegionalConstraint([Wall(0.02, 0.0, 1.0, 0.0)], K, D)
    wall.active = 0
    return ServoLoop(SimulatedOmni(), wall, Recorder(), hand, W)


@pytest.mark.parametrize("K", [500.0, 1500.0])
def test_steady_push_settles_at_force_balance(K):
    h, w = 0.025, 0.02
    loop = wall_loop(K, FixedHand(h, -0.01), D=0.5)
    loop.device.place_tip(0.0, -0.01, 0.0)
    run_fast(loop, 3000)
    a = loop.recorder.to_array()[-500:]
    predicted = HAND_STIFFNESS * (h - w) / (HAND_STIFFNESS + K)  # K_h (h − p) = K·penetration
    pen = a[:, COL["penetration"]]
    assert np.ptp(pen) < 1e-4  # settled (≤ ~1 encoder step of chatter)
    assert pen.mean() == pytest.approx(predicted, abs=8e-5)  # within ~1 encoder step at the tip
    f = np.hypot(a[:, COL["fx"]], a[:, COL["fy"]])
    assert f.mean() == pytest.approx(K * predicted, rel=0.06)
    assert a[:, COL["saturated"]].max() == 0
    assert np.all(a[:, COL["fbx"]] == 0)


def test_fast_loop_is_deterministic_bitwise():
    runs = []
    for _ in range(2):
        loop = wall_loop(800.0, ScriptHand(), D=1.0)
        run_fast(loop, 3000)
        runs.append(loop.recorder.to_array())
    cols = [i for i in range(runs[0].shape[1]) if i != COL["t_cpu"]]
    assert np.array_equal(runs[0][:, cols], runs[1][:, cols])
    assert np.abs(runs[0][:, COL["fx"]]).max() > 0.1  # the script does hit the wall


def test_nan_hand_gives_zero_force_and_finite_state():
    loop = wall_loop(800.0, ScriptHand(nan_window=(0.5, 0.8)), D=1.0)
    run_fast(loop, 1500)
    a = loop.recorder.to_array()
    t = a[:, COL["t_sim"]]
    bad = (t >= 0.5) & (t < 0.8)
    force_cols = [COL[c] for c in ("fx", "fy", "fz", "fbx", "fby", "fbz", "tau0", "tau1", "tau2")]
    assert np.all(a[bad][:, force_cols] == 0.0)
    assert np.all(np.isnan(a[bad][:, COL["hx"]]))
    good = a[~bad]
    assert np.all(np.isfinite(good))
    assert np.all(np.isfinite(a[:, COL["x"] : COL["vz"] + 1]))
    assert np.abs(a[t < 0.5][:, COL["fx"]]).max() > 0.0


def test_absurd_hand_is_clamped_or_released():
    loop = ServoLoop(SimulatedOmni(), FixedForce(), Recorder(), FixedHand(0.5, -0.5), W)
    run_fast(loop, 1)
    row = loop.recorder.to_array()[0]
    assert (row[COL["hx"]], row[COL["hy"]], row[COL["hz"]]) == (W.x_max, W.y_min, W.z_plane)
    loop = ServoLoop(SimulatedOmni(), FixedForce(), Recorder(), FixedHand(1e9, math.inf), W)
    run_fast(loop, 50)
    a = loop.recorder.to_array()
    assert np.all(a[:, COL["tau0"] : COL["tau2"] + 1] == 0) and np.all(np.isfinite(a[:, COL["x"]]))


_sat_loop = ServoLoop(SimulatedOmni(), FixedForce(), Recorder(chunk_samples=64), FixedHand(0.0, 0.0), W)
finite = st.floats(-1e6, 1e6, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(fx=finite, fy=finite, ix=st.floats(0, 1), iy=st.floats(0, 1))
def test_commanded_torque_never_exceeds_limit_and_keeps_direction(fx, fy, ix, iy):
    loop = _sat_loop
    x = W.x_min + ix * (W.x_max - W.x_min)
    y = W.y_min + iy * (W.y_max - W.y_min)
    loop.device.place_tip(x, y, W.z_plane)
    loop.constraint.out = Out(fx, fy)
    loop.hand.x, loop.hand.y = x, y
    loop.step()
    row = loop.recorder.last()
    cmd = row[COL["tau_cmd0"] : COL["tau_cmd2"] + 1]
    tau = row[COL["tau0"] : COL["tau2"] + 1]
    lim = np.array(W.tau_max)
    assert np.all(np.abs(tau) <= lim * (1 + 1e-12))
    # J^T F before saturation, from the device's Jacobian at the read joints
    J = np.array(loop.device.jacobian_at(row[COL["q0"] : COL["q2"] + 1]))
    F = np.array([row[COL["fx"]] + row[COL["fbx"]], row[COL["fy"]] + row[COL["fby"]], row[COL["fbz"]]])
    assert np.allclose(cmd, J.T @ F, rtol=1e-9, atol=1e-12)
    s = np.max(np.abs(cmd) / lim)
    if s > 1:
        assert row[COL["saturated"]] == 1
        assert np.allclose(tau, cmd / s, rtol=1e-12, atol=0)  # same direction, scaled
        assert np.max(np.abs(tau) / lim) == pytest.approx(1.0, rel=1e-12)
    else:
        assert row[COL["saturated"]] == 0 and np.array_equal(tau, cmd)


def test_boundary_spring_recorded_apart_from_constraint_force():
    loop = ServoLoop(SimulatedOmni(), FixedForce(), Recorder(), FixedHand(W.x_max, 0.0), W)
    loop.device.place_tip(W.x_max + 0.004, 0.0, 0.0)
    run_fast(loop, 1)
    row = loop.recorder.last()
    assert row[COL["x"]] > W.x_max
    assert row[COL["fbx"]] == pytest.approx(-BOUNDARY_STIFFNESS * (row[COL["x"]] - W.x_max), rel=1e-12)
    assert row[COL["fx"]] == 0.0 and row[COL["fby"]] == 0.0
    run_fast(loop, 1500)  # pushed back inside by spring + hand
    assert loop.state.x <= W.x_max + 2e-4


def test_flow_sets_phase_element_and_enforcement():
    pts = np.column_stack([np.linspace(-0.05, 0.05, 101), np.full(101, -0.03)])
    flow = tf.PathFlow(points=pts, obstacles=[(0.0, -0.03)], obstacle_radius=0.005, start_end=0)
    wall = RegionalConstraint([Wall(0.0, 0.0, 0.0, 1.0)], 500.0, 0.0)  # y > 0 forbidden
    wall.active = 0
    loop = ServoLoop(SimulatedOmni(), wall, Recorder(), FixedHand(-0.05, -0.03), W, flow=flow)
    loop.device.place_tip(-0.05, 0.01, 0.0)  # start inside the forbidden side, far from start
    run_fast(loop, 1)
    assert loop.state.phase == tf.START and loop.state.fy == 0.0  # START: no constraint force
    n = run_fast(loop, until=lambda s: s.phase == tf.FOLLOW, max_steps=3000)
    assert n < 3000
    loop.hand.x = 0.06
    run_fast(loop, until=lambda s: s.done, max_steps=20000)
    a = loop.recorder.to_array()
    assert a[-1, COL["phase"]] == tf.DONE and loop.state.done
    near = np.hypot(a[:, COL["x"]], a[:, COL["y"]] + 0.03) <= 0.015
    assert np.array_equal(a[:, COL["element"]], np.where(near, 0.0, -1.0))


def test_realtime_runner_keeps_real_time():
    loop = wall_loop(500.0, FixedHand(0.0, -0.01))
    runner = RealTimeRunner(loop)
    runner.start()
    time.sleep(0.6)
    runner.stop()
    fig = runner.figures()
    assert fig["error"] is None
    assert 500 <= fig["samples"] <= 700
    assert abs(fig["m"] - 1) < 0.02 and fig["dt_real"] == pytest.approx(1e-3, rel=0.02)
    a = loop.recorder.to_array()
    assert np.allclose(np.diff(a[:, COL["t_sim"]]), 1e-3, atol=1e-12)
    # catch-up: the last step's CPU time is within a few ms of its simulated time
    assert abs(a[-1, COL["t_cpu"]] - a[-1, COL["t_sim"]]) < 0.02
    # the incremental figures equal the batch fit and the exact lag statistics of the recorded run
    from device.realtime import fit_realtime

    m, q = fit_realtime(a[:, COL["t_sim"]], a[:, COL["t_cpu"]])
    assert fig["m"] == pytest.approx(m, rel=1e-9) and fig["q"] == pytest.approx(q, abs=1e-9)
    assert fig["lag_max"] >= fig["lag_p99"] >= 0 and fig["misses"] <= fig["samples"]
    assert fig["step_max"] >= fig["step_p99"] >= fig["step_p50"] > 0  # every step took some time
    assert int(runner.step_hist.sum()) == fig["samples"]


def test_realtime_figures_from_known_lags():
    """Book synthetic samples: m, q recovered, lag max exact, p99 within one 10 µs bin, misses counted."""
    runner = RealTimeRunner(wall_loop(500.0, FixedHand(0.0, -0.01)))
    rng = np.random.default_rng(5)
    n = 20000
    lags = rng.exponential(2e-4, n)
    lags[::500] = 0.004  # 40 late steps (> 1 ms)
    t_sim = np.arange(n) * 1e-3
    t_cpu = 1.0002 * t_sim + 0.003 + lags
    for a, b, c in zip(t_sim, t_cpu, lags):
        runner._account(a, b, c)
    fig = runner.figures()
    m, q = np.polyfit(t_sim, t_cpu, 1)
    assert fig["m"] == pytest.approx(m, rel=1e-10) and fig["q"] == pytest.approx(q, rel=1e-8)
    assert fig["lag_max"] == lags.max()
    assert abs(fig["lag_p99"] - np.percentile(lags, 99)) <= RealTimeRunner.LAG_BIN
    assert fig["misses"] == int(np.sum(lags > 1e-3)) and fig["samples"] == n
    assert fig["step_p50"] is None  # no step was timed


def test_step_duration_figures_from_known_durations():
    """Book synthetic step durations: p50 and p99 within one 1 µs bin, max exact, beyond the histogram too."""
    runner = RealTimeRunner(wall_loop(500.0, FixedHand(0.0, -0.01)))
    rng = np.random.default_rng(6)
    steps = 20e-6 + rng.exponential(15e-6, 20000)
    steps[::1000] = 0.003  # 20 steps longer than the histogram's 2 ms range
    for k, d in enumerate(steps):
        runner._account(k * 1e-3, k * 1e-3 + 1e-4, 1e-4)
        runner._account_step(d)
    fig = runner.figures()
    assert fig["step_max"] == steps.max() == 0.003
    for key, q in (("step_p50", 50), ("step_p99", 99)):
        assert 0 <= fig[key] - np.percentile(steps, q) <= RealTimeRunner.STEP_BIN, key


class ProtocolOnlyDevice:
    """Only the six HapticDevice methods (what a real Omni driver would offer), over a SimulatedOmni."""

    def __init__(self):
        self._o = SimulatedOmni()

    def read_joints(self):
        return self._o.read_joints()

    def read_tip(self):
        return self._o.read_tip()

    def jacobian(self):
        return self._o.jacobian()

    def command_torques(self, tau):
        self._o.command_torques(tau)

    def command_force(self, f):
        self._o.command_force(f)

    def advance(self, dt):
        self._o.advance(dt)


def test_loop_runs_on_any_haptic_device():
    from device.protocol import HapticDevice

    dev = ProtocolOnlyDevice()
    assert isinstance(dev, HapticDevice)
    ff = FixedForce()
    ff.out = Out(0.5, -0.2)
    loop = ServoLoop(dev, ff, Recorder(), FixedHand(0.0, 0.0), W)
    run_fast(loop, 20)
    row = loop.recorder.last()
    J = dev._o.jacobian_at(row[COL["q0"] : COL["q2"] + 1])  # at the joints read for that sample
    assert np.allclose(row[COL["tau0"] : COL["tau2"] + 1], J.T @ np.array([0.5, -0.2, 0.0]), rtol=1e-12)
    assert dev._o.hand_pos is None  # no hand spring on a device without set_hand


def test_saturated_push_balances_the_unsaturated_hand():
    """Hand 30 mm past a stiff wall: the wall's command exceeds the motors, so the torques saturate and the
    tip settles where the hand spring equals the *applied* motor force, J^-T τ (the hand is not limited)."""
    h, hy = 0.05, -0.01
    loop = wall_loop(1500.0, FixedHand(h, hy), D=0.5)
    loop.device.place_tip(0.0, hy, 0.0)
    run_fast(loop, 4000)
    row = loop.recorder.last()
    assert row[COL["saturated"]] == 1
    J = loop.device.jacobian_at(row[COL["q0"] : COL["q2"] + 1])
    f_motor = np.linalg.solve(J.T, row[COL["tau0"] : COL["tau2"] + 1])
    p = np.array(loop.device.fk(loop.device.q))
    f_hand = HAND_STIFFNESS * (np.array([h, hy, W.z_plane]) - p)
    assert np.allclose(f_hand + f_motor, 0.0, atol=0.05)  # N; static balance
    assert abs(f_motor[0]) < 1500.0 * row[COL["penetration"]] * 0.9  # applied < commanded: saturated
    unsaturated = HAND_STIFFNESS * (h - 0.02) / (HAND_STIFFNESS + 1500.0)
    assert row[COL["penetration"]] > unsaturated + 1e-3  # so the tip goes deeper than K alone allows


def test_nan_tip_reading_gives_zero_force_and_does_not_poison_the_velocity():
    class GlitchyDevice(ProtocolOnlyDevice):
        def __init__(self):
            super().__init__()
            self.k = 0

        def read_tip(self):
            self.k += 1
            return (math.nan, 0.0, 0.0) if 300 <= self.k < 310 else self._o.read_tip()

    dev = GlitchyDevice()
    loop = ServoLoop(
        dev, RegionalConstraint([Wall(-0.001, 0.0, 1.0, 0.0)], 500.0, 1.0), Recorder(), FixedHand(0.0, 0.0), W
    )
    loop.constraint.active = 0
    dev._o.command_torques((0.0, 0.0, 0.0))
    run_fast(loop, 600)
    a = loop.recorder.to_array()
    bad = np.isnan(a[:, COL["x"]])
    assert bad.sum() == 10
    assert np.all(a[bad][:, COL["tau0"] : COL["tau2"] + 1] == 0) and np.all(a[bad][:, COL["fx"]] == 0)
    assert np.all(np.isfinite(a[~bad][:, COL["vx"] : COL["vz"] + 1]))  # FOAW history stayed clean
    assert np.abs(a[~bad][:, COL["fx"]]).max() > 0.4  # the wall still acts (tip 1 mm in)


def test_realtime_runner_restores_the_switch_interval_and_stops_on_its_hook():
    import sys

    before = sys.getswitchinterval()
    assert before > 5e-4  # the interpreter's default (5 ms) unless something leaked
    calls = []

    def on_step(runner):
        calls.append(runner.n)
        return runner.n >= 50  # stop after 50 booked samples

    runner = RealTimeRunner(wall_loop(500.0, FixedHand(0.0, -0.01)), on_step=on_step)
    runner.start()
    assert sys.getswitchinterval() == 5e-4  # lowered while the loop runs
    runner.join(5.0)
    assert not runner.running and calls == list(range(1, 51)) and runner.n == 50
    runner.stop()
    assert sys.getswitchinterval() == before and runner.figures()["error"] is None
