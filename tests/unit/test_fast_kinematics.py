"""device/fast/kinematics.py against Pinocchio (the model's source): FK, the LOCAL_WORLD_ALIGNED
translational Jacobian and aba equal to 1e-12 at thousands of random configurations inside the joint ranges."""

import numpy as np
import pinocchio as pin
import pytest

from device.fast.kinematics import chain_params, fk_jacobian, forward_dynamics
from device.omni import TIP_FRAME, load_model

N = 3000


@pytest.fixture(scope="module")
def model():
    return load_model()


def _configs(model, rng, n):
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    return rng.uniform(lo, hi, (n, 3))


def test_params_are_read_from_the_model(model):
    P, tip = chain_params(model)
    assert P[:, 15].tolist() == [model.inertias[i].mass for i in (1, 2, 3)]
    assert P[:, 28].tolist() == list(model.armature)
    assert np.allclose(tip[9:], model.frames[model.getFrameId(TIP_FRAME)].placement.translation, atol=0)


def test_fk_and_jacobian_equal_pinocchio(model):
    data = model.createData()
    fid = model.getFrameId(TIP_FRAME)
    P, tip = chain_params(model)
    R, o, J = np.empty((3, 9)), np.empty((3, 3)), np.empty(9)
    rng = np.random.default_rng(16)
    worst_p = worst_j = 0.0
    for q in _configs(model, rng, N):
        Jp = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        pp = pin.updateFramePlacement(model, data, fid).translation
        x, y, z = fk_jacobian(P, tip, q, R, o, J)
        worst_p = max(worst_p, float(np.max(np.abs(np.array([x, y, z]) - pp))))
        worst_j = max(worst_j, float(np.max(np.abs(J.reshape(3, 3) - Jp))))
    assert worst_p < 1e-12 and worst_j < 1e-12, (worst_p, worst_j)


def test_forward_dynamics_equals_aba(model):
    data = model.createData()
    P, _ = chain_params(model)
    R, o, W, S, acc = np.empty((3, 9)), np.empty((3, 3)), np.empty((3, 12)), np.empty((7, 3)), np.empty(3)
    rng = np.random.default_rng(17)
    worst = 0.0
    for q in _configs(model, rng, N):
        v = rng.uniform(-10.0, 10.0, 3)  # rad/s, beyond what a hand moves the arm
        tau = rng.uniform(-0.44, 0.44, 3)  # N·m, up to the motor limit
        ref = pin.aba(model, data, q, v, tau)
        forward_dynamics(P, q, v, tau, R, o, W, S, acc)
        worst = max(worst, float(np.max(np.abs(acc - ref) / np.maximum(1.0, np.abs(ref)))))
    assert worst < 1e-12, worst


def test_forward_dynamics_inverts_rnea_with_velocity(model):
    """Independent of aba: pinocchio's rnea of our q̈ gives back τ (its rnea counts the armature)."""
    data = model.createData()
    P, _ = chain_params(model)
    R, o, W, S, acc = np.empty((3, 9)), np.empty((3, 3)), np.empty((3, 12)), np.empty((7, 3)), np.empty(3)
    rng = np.random.default_rng(18)
    for q in _configs(model, rng, 200):
        v, tau = rng.uniform(-5, 5, 3), rng.uniform(-0.3, 0.3, 3)
        forward_dynamics(P, q, v, tau, R, o, W, S, acc)
        back = pin.rnea(model, data, q, v, acc)  # pinocchio 4 rnea includes the armature
        assert np.allclose(back, tau, rtol=0, atol=1e-12)
