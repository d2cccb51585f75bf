"""SimulatedOmni: kinematics against finite differences / virtual work, encoders, IK, dynamics sanity."""

import math

import numpy as np
import pinocchio as pin
import pytest

from device.omni import CALIBRATION_Q, ENCODER_RESOLUTION, FOREARM, IKError, SimulatedOmni
from device.protocol import HapticDevice
from device.workspace import DEFAULT_WORKSPACE as W


@pytest.fixture(scope="module")
def omni():
    return SimulatedOmni()


def box_points(n=7):
    xs, ys, zs = np.linspace(W.x_min, W.x_max, n), np.linspace(W.y_min, W.y_max, n), np.linspace(W.z_min, W.z_max, 5)
    return [(x, y, z) for x in xs for y in ys for z in zs]


def test_implements_protocol(omni):
    assert isinstance(omni, HapticDevice)


def test_fk_at_calibration_is_origin(omni):
    assert np.allclose(omni.fk(CALIBRATION_Q), 0.0, atol=1e-12)
    omni.reset()
    assert np.allclose(omni.read_tip(), 0.0, atol=1e-12)


def test_jacobian_matches_central_differences(omni):
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(20):
        q = np.array(omni.ik(*box_points()[rng.integers(len(box_points()))])) + rng.uniform(-0.05, 0.05, 3)
        J = omni.jacobian_at(q)
        Jfd = np.empty((3, 3))
        for i in range(3):
            dq = np.zeros(3)
            dq[i] = h
            Jfd[:, i] = (np.array(omni.fk(q + dq)) - np.array(omni.fk(q - dq))) / (2 * h)
        assert np.allclose(J, Jfd, atol=1e-6)


def test_jt_f_matches_virtual_work(omni):
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = np.array(CALIBRATION_Q) + rng.uniform(-0.3, 0.3, 3)
        F = rng.uniform(-2, 2, 3)
        tau = omni.jacobian_at(q).T @ F
        dq = rng.uniform(-1, 1, 3) * 1e-7
        dx = np.array(omni.fk(q + dq)) - np.array(omni.fk(q))
        assert tau @ dq == pytest.approx(F @ dx, rel=1e-5, abs=1e-14)


def test_workspace_box_reachable_without_singularity(omni):
    for p in box_points():
        q = omni.ik(*p)
        assert np.allclose(omni.fk(q), p, atol=1e-12)
        margin = min(min(q[i] - omni.lower[i], omni.upper[i] - q[i]) for i in range(3))
        assert margin > 0.2, (p, q)
        sv = np.linalg.svd(omni.jacobian_at(q), compute_uv=False)
        assert sv.min() > 0.07, (p, sv)  # m/rad: far from singular


def test_ik_rejects_unreachable(omni):
    with pytest.raises(IKError):
        omni.ik(0.0, 0.5, 0.0)
    with pytest.raises(IKError, match="waist"):
        omni.ik(0.2, 0.0, -0.15)


def test_encoder_resolution_at_tip(omni):
    omni.reset()
    J = omni.jacobian_at(CALIBRATION_Q)
    step = np.linalg.norm(J, axis=0) * ENCODER_RESOLUTION
    assert step[2] == pytest.approx(FOREARM * ENCODER_RESOLUTION, rel=1e-9)  # forearm radius
    assert step[2] == pytest.approx(0.055e-3, rel=0.05)
    # a half count below one step reads unchanged, a bit past half a count reads one count
    omni.reset((CALIBRATION_Q[0], CALIBRATION_Q[1], CALIBRATION_Q[2] + 0.49 * ENCODER_RESOLUTION))
    assert omni.read_joints()[2] == pytest.approx(CALIBRATION_Q[2], abs=1e-15)
    omni.reset((CALIBRATION_Q[0], CALIBRATION_Q[1], CALIBRATION_Q[2] + 0.51 * ENCODER_RESOLUTION))
    assert omni.read_joints()[2] == pytest.approx(CALIBRATION_Q[2] + ENCODER_RESOLUTION, abs=1e-15)
    assert np.linalg.norm(omni.read_tip()) == pytest.approx(step[2], rel=1e-6)


def test_first_order_true_tip_matches_fk(omni):
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = np.array(omni.ik(*box_points()[rng.integers(len(box_points()))])) + rng.uniform(-0.01, 0.01, 3)
        omni.reset(tuple(q))
        approx = np.array(omni.true_tip_and_velocity()[:3])
        assert np.allclose(approx, omni.fk(q), atol=2e-8)


def test_apparent_tip_mass_about_45_g(omni):
    d = omni.model.createData()
    q = np.array(CALIBRATION_Q)
    M = pin.crba(omni.model, d, q)
    M = np.triu(M) + np.triu(M, 1).T
    J = omni.jacobian_at(q)
    lam = np.linalg.inv(J @ np.linalg.inv(M) @ J.T)
    assert 0.035 < np.trace(lam) / 3 < 0.060


def test_free_push_accelerates_as_f_over_apparent_mass():
    """A constant tip force from rest: q̈ = M^-1 J^T F exactly (aba), so ẍ = J M^-1 J^T F at t = 0."""
    o = SimulatedOmni()
    F = (0.5, -0.3, 0.0)
    o.command_force(F)
    dt = 1e-5
    o.advance(dt)
    d = o.model.createData()
    q = np.array(CALIBRATION_Q)
    M = pin.crba(o.model, d, q)
    M = np.triu(M) + np.triu(M, 1).T
    J = o.jacobian_at(q)
    xdd = J @ np.linalg.solve(M, J.T @ np.array(F))
    v_tip = J @ np.array(o.v)
    assert np.allclose(v_tip, xdd * dt, rtol=1e-3, atol=1e-12)


def test_nan_torque_and_hand_are_ignored():
    o = SimulatedOmni()
    o.command_torques((math.nan, 0.1, 0.0))
    assert o.tau == (0.0, 0.0, 0.0)
    o.set_hand(math.inf, 0.0, 0.0)
    for _ in range(100):
        o.advance(1e-3)
    assert all(math.isfinite(c) for c in o.q + o.v)
    assert np.allclose(o.v, 0.0)


def test_joint_limits_are_hard_stops():
    o = SimulatedOmni()
    for _ in range(3000):
        o.command_torques((0.3, 0.0, 0.0))
        o.advance(1e-3)
    assert o.q[0] == pytest.approx(o.upper[0])
    assert o.v[0] == 0.0


def test_urdf_carries_the_sourced_geometry_and_ranges(omni):
    m = omni.model
    assert np.allclose(m.lowerPositionLimit, [-0.98, 0.0, -0.81]) and np.allclose(
        m.upperPositionLimit, [0.98, 1.75, 1.25]
    )
    assert m.jointPlacements[2].translation[1] == pytest.approx(0.125)  # shoulder above the base
    assert np.linalg.norm(m.jointPlacements[3].translation) == pytest.approx(0.134)  # upper arm
    tip = m.frames[omni.fid].placement.translation
    assert np.linalg.norm(tip) == pytest.approx(0.1325)  # forearm to gimbal centre
    assert np.allclose(m.effortLimit, 0.44) and np.all(m.armature > 0) and np.allclose(m.gravity.linear, 0)
