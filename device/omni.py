"""SimulatedOmni: the Phantom Omni on Pinocchio (implements device/protocol.py HapticDevice).

* Model: device/omni.urdf (sourced geometry, assumed inertias; armature = rotor inertia read from the
  file's <aclab_armature> element).  Pinocchio 4.x gives forward kinematics (`computeFrameJacobian` +
  `updateFramePlacement`), the 3×3 translational Jacobian (`LOCAL_WORLD_ALIGNED`) and forward dynamics
  (`aba`).  Gravity is OFF (assumption: the hand carries the stylus and the real arm is counterbalanced).
* Encoders count ENCODER_RESOLUTION = 4.1e-4 rad steps from the calibration pose (zeroed there, like the
  Omni's inkwell calibration): ≈ 0.054 mm at the tip through the forearm, 0.063–0.065 mm through waist/shoulder
  at the calibration pose.
* Dynamics: M(q) q̈ = τ_motor + J(q)^T F_hand − b q̇ (b = URDF viscous damping; aba ignores it so it is added
  here; Coulomb friction omitted), semi-implicit Euler (v += q̈ dt; q += v dt).  Joint limits are hard
  stops: the angle is clamped and the velocity into the stop zeroed.
* The hand (device/hand.py) pulls the tip through a spring-damper; its force is external and unsaturated.
* Speed: Python floats on the per-sample path, one preallocated pinocchio Data and three preallocated
  vectors, ONE FK+Jacobian call per step (at the read joints).  The physics needs the tip position at
  the unquantised q: taken to first order, p(q) ≈ p(q_read) + J(q_read)(q − q_read) with
  |q − q_read| ≤ 2.05e-4 rad (error ≲ 1e-8 m, checked in tests/unit/test_omni.py); the hand force enters
  through J(q_read)^T (relative error ~2e-4).  Documented approximation.
* Inverse kinematics: closed form (the arm is a yaw joint + a planar 2-link arm), `ik(x, y, z)`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from device.hand import HandCoupling

URDF_PATH = Path(__file__).with_name("omni.urdf")
ENCODER_RESOLUTION = 4.1e-4  # rad per count (ASSUMED to match the 0.055 mm public figure)
CALIBRATION_Q = (0.0, 1.15, -0.30)  # rad: the tip is at the device-frame origin (see omni.urdf)
UPPER_ARM = 0.134  # m, sourced
FOREARM = 0.1325  # m, sourced
TIP_FRAME = "tip"
_LWA = pin.LOCAL_WORLD_ALIGNED


class IKError(ValueError):
    """The requested tip position is not reachable within the joint limits."""


def load_model() -> pin.Model:
    """Load the Pinocchio model of device/omni.urdf with armature set and gravity off.

    Returns
    -------
    pinocchio.Model
        The 3-joint arm (waist, shoulder, elbow); armature (kg·m²) from <aclab_armature>, gravity 0 m/s².

    Raises
    ------
    ValueError
        If the URDF has no <aclab_armature> element.
    """
    model = pin.buildModelFromUrdf(str(URDF_PATH))
    arm = ET.parse(URDF_PATH).getroot().find("aclab_armature")
    if arm is None:
        raise ValueError(f"{URDF_PATH.name}: has no <aclab_armature> element")
    model.armature[:] = [float(arm.attrib[n]) for n in ("waist", "shoulder", "elbow")]
    model.gravity.linear[:] = 0.0
    return model


def _stop(q: float, v: float, lo: float, hi: float) -> tuple[float, float]:
    """Hard joint stop: clamp the angle, zero the velocity into the stop."""
    if q < lo:
        return lo, max(v, 0.0)
    if q > hi:
        return hi, min(v, 0.0)
    return q, v


class SimulatedOmni:
    """Simulated Omni: encoders, FK/Jacobian, torque input, hand spring-damper, aba + semi-implicit Euler.

    Parameters
    ----------
    q0 : tuple of float, optional
        Initial joint angles (rad); default the calibration pose CALIBRATION_Q.
    hand : HandCoupling, optional
        Hand spring-damper (K in N/m, D in N·s/m); default `HandCoupling()`.
    encoder_resolution : float, optional
        Encoder step (rad per count); default 4.1e-4.
    """

    def __init__(
        self,
        q0: tuple[float, float, float] = CALIBRATION_Q,
        hand: HandCoupling | None = None,
        encoder_resolution: float = ENCODER_RESOLUTION,
    ):
        self.model = load_model()
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(TIP_FRAME)
        self.res = encoder_resolution
        self.hand_coupling = hand or HandCoupling()
        self.lower = tuple(float(v) for v in self.model.lowerPositionLimit)
        self.upper = tuple(float(v) for v in self.model.upperPositionLimit)
        self.damping = tuple(float(v) for v in self.model.damping)
        # waist joint position in the device frame (for the closed-form IK)
        self._waist = tuple(float(v) for v in self.model.jointPlacements[1].translation)
        self._shoulder_h = float(self.model.jointPlacements[2].translation[1])
        self._qa = np.zeros(3)
        self._va = np.zeros(3)
        self._ta = np.zeros(3)
        self.reset(q0)

    # ---- state -------------------------------------------------------------------------------------------
    def reset(self, q: tuple[float, float, float] = CALIBRATION_Q, v=(0.0, 0.0, 0.0)) -> None:
        """Set the joint state, zero torque and time, release the hand.

        Parameters
        ----------
        q : tuple of float, optional
            Joint angles (rad); default CALIBRATION_Q.
        v : tuple of float, optional
            Joint velocities (rad/s); default zero.
        """
        self.q = [float(q[0]), float(q[1]), float(q[2])]
        self.v = [float(v[0]), float(v[1]), float(v[2])]
        self.tau = (0.0, 0.0, 0.0)
        self.hand_pos: tuple[float, float, float] | None = None
        self.t = 0.0
        self._stamp = -1  # kinematics cache valid for state number _stamp
        self._state_no = 0

    def place_tip(self, x: float, y: float, z: float) -> None:
        """Put the tip at (x, y, z) at rest (start of a trial).

        Parameters
        ----------
        x, y, z : float
            Tip position in the device frame (m).

        Raises
        ------
        IKError
            If the position is not reachable within the joint limits.
        """
        self.reset(self.ik(x, y, z))

    def set_hand(self, hx: float, hy: float, hz: float) -> None:
        """Set the hand position for the following advance() calls.

        Parameters
        ----------
        hx, hy, hz : float
            Hand position (m); NaN/inf releases the hand (no hand force).
        """
        if math.isfinite(hx) and math.isfinite(hy) and math.isfinite(hz):
            self.hand_pos = (hx, hy, hz)
        else:
            self.hand_pos = None

    # ---- HapticDevice ----------------------------------------------------------------------------------------
    def _kinematics(self) -> None:
        if self._stamp == self._state_no:
            return
        r, (c0, c1, c2) = self.res, CALIBRATION_Q
        q = self.q
        qr = (c0 + round((q[0] - c0) / r) * r, c1 + round((q[1] - c1) / r) * r, c2 + round((q[2] - c2) / r) * r)
        qa = self._qa
        qa[0], qa[1], qa[2] = qr
        model, data, fid = self.model, self.data, self.fid
        self._J = pin.computeFrameJacobian(model, data, qa, fid, _LWA)[:3].ravel().tolist()
        self._tip = tuple(pin.updateFramePlacement(model, data, fid).translation.tolist())
        self._q_read = qr
        self._stamp = self._state_no

    def sample(self) -> tuple[tuple[float, float, float], tuple[float, float, float], list[float]]:
        """Return the read joints, read tip and Jacobian in one call: the loop's fast path.

        Returns
        -------
        tuple
            (q_read in rad, tip in m, J as 9 floats row-major in m/rad).
        """
        if self._stamp != self._state_no:
            self._kinematics()
        return self._q_read, self._tip, self._J

    def read_joints(self) -> tuple[float, float, float]:
        """Return the encoder-quantised joint angles (rad)."""
        self._kinematics()
        return self._q_read

    def read_tip(self) -> tuple[float, float, float]:
        """Return the tip position (m) at the read joint angles."""
        self._kinematics()
        return self._tip

    def jacobian(self) -> tuple[tuple[float, ...], ...]:
        """Return the 3×3 translational Jacobian (m/rad) at the read joints, as three rows."""
        self._kinematics()
        J = self._J
        return (J[0:3], J[3:6], J[6:9])

    def jacobian_flat(self) -> tuple[float, ...]:
        """Return the Jacobian as 9 floats, row-major (m/rad; no tuple-of-tuples on the 1 kHz path)."""
        self._kinematics()
        return self._J

    def command_torques(self, tau) -> None:
        """Set the motor torques for the next advance().

        Parameters
        ----------
        tau : sequence of float
            Joint torques (N·m); any NaN/inf commands zero torque.
        """
        t0, t1, t2 = float(tau[0]), float(tau[1]), float(tau[2])
        if math.isfinite(t0) and math.isfinite(t1) and math.isfinite(t2):
            self.tau = (t0, t1, t2)
        else:
            self.tau = (0.0, 0.0, 0.0)

    def command_force(self, f) -> None:
        """Command a tip force through τ = Jᵀ F (Eq. 2.24), unsaturated.

        Parameters
        ----------
        f : sequence of float
            Tip force (fx, fy, fz) (N).
        """
        J = self.jacobian_flat()
        fx, fy, fz = f
        self.command_torques(
            (J[0] * fx + J[3] * fy + J[6] * fz, J[1] * fx + J[4] * fy + J[7] * fz, J[2] * fx + J[5] * fy + J[8] * fz)
        )

    def true_tip_and_velocity(self) -> tuple[float, float, float, float, float, float]:
        """Return the unquantised tip position and the tip velocity J q̇.

        The position is taken to first order from the read pose.

        Returns
        -------
        tuple of float
            (x, y, z) in m, then (vx, vy, vz) in m/s.
        """
        if self._stamp != self._state_no:
            self._kinematics()
        J, qr, q, v = self._J, self._q_read, self.q, self.v
        d0, d1, d2 = q[0] - qr[0], q[1] - qr[1], q[2] - qr[2]
        t = self._tip
        return (
            t[0] + J[0] * d0 + J[1] * d1 + J[2] * d2,
            t[1] + J[3] * d0 + J[4] * d1 + J[5] * d2,
            t[2] + J[6] * d0 + J[7] * d1 + J[8] * d2,
            J[0] * v[0] + J[1] * v[1] + J[2] * v[2],
            J[3] * v[0] + J[4] * v[1] + J[5] * v[2],
            J[6] * v[0] + J[7] * v[1] + J[8] * v[2],
        )

    def advance(self, dt: float) -> None:
        """Integrate M(q) q̈ = τ + Jᵀ F_hand − b q̇ over one step (aba, semi-implicit Euler, hard stops).

        Parameters
        ----------
        dt : float
            Time step (s).
        """
        if self._stamp != self._state_no:
            self._kinematics()
        J = self._J
        q, v, b = self.q, self.v, self.damping
        v0, v1, v2 = v
        t0, t1, t2 = self.tau
        t0 -= b[0] * v0
        t1 -= b[1] * v1
        t2 -= b[2] * v2
        if self.hand_pos is not None:  # hand spring-damper F_h = K_h (h − p) − D_h ṗ, external J^T F_h
            px, py, pz, pvx, pvy, pvz = self.true_tip_and_velocity()
            hx, hy, hz = self.hand_pos
            K, D = self.hand_coupling.K, self.hand_coupling.D
            fx = K * (hx - px) - D * pvx
            fy = K * (hy - py) - D * pvy
            fz = K * (hz - pz) - D * pvz
            t0 += J[0] * fx + J[3] * fy + J[6] * fz
            t1 += J[1] * fx + J[4] * fy + J[7] * fz
            t2 += J[2] * fx + J[5] * fy + J[8] * fz
        qa, va, ta = self._qa, self._va, self._ta
        qa[0], qa[1], qa[2] = q
        va[0], va[1], va[2] = v0, v1, v2
        ta[0], ta[1], ta[2] = t0, t1, t2
        a0, a1, a2 = pin.aba(self.model, self.data, qa, va, ta).tolist()
        v0 += a0 * dt
        v1 += a1 * dt
        v2 += a2 * dt
        q0, q1, q2 = q[0] + v0 * dt, q[1] + v1 * dt, q[2] + v2 * dt
        lo, hi = self.lower, self.upper
        if not (lo[0] <= q0 <= hi[0] and lo[1] <= q1 <= hi[1] and lo[2] <= q2 <= hi[2]):
            q0, v0 = _stop(q0, v0, lo[0], hi[0])
            q1, v1 = _stop(q1, v1, lo[1], hi[1])
            q2, v2 = _stop(q2, v2, lo[2], hi[2])
        q[0], q[1], q[2] = q0, q1, q2
        v[0], v[1], v[2] = v0, v1, v2
        self.t += dt
        self._state_no += 1

    # ---- kinematics helpers ------------------------------------------------------------------------------------
    def fk(self, q) -> tuple[float, float, float]:
        """Return the tip position of joint angles q (no quantisation), via pinocchio.

        Parameters
        ----------
        q : sequence of float
            Joint angles (rad).

        Returns
        -------
        tuple of float
            Tip position (x, y, z) (m).
        """
        qa = np.asarray(q, dtype=float)
        pin.framesForwardKinematics(self.model, self.data, qa)
        self._stamp = -1
        x, y, z = self.data.oMf[self.fid].translation
        return float(x), float(y), float(z)

    def jacobian_at(self, q) -> np.ndarray:
        """Return the 3×3 translational Jacobian (LOCAL_WORLD_ALIGNED) at q, via pinocchio.

        Parameters
        ----------
        q : sequence of float
            Joint angles (rad).

        Returns
        -------
        numpy.ndarray
            Shape (3, 3), m/rad.
        """
        J = pin.computeFrameJacobian(self.model, self.data, np.asarray(q, dtype=float), self.fid, _LWA)
        self._stamp = -1
        return np.array(J[:3])

    def ik(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """Closed-form inverse kinematics (yaw + planar 2-link arm).

        Parameters
        ----------
        x, y, z : float
            Tip position in the device frame (m).

        Returns
        -------
        tuple of float
            Joint angles (waist, shoulder, elbow) (rad).

        Raises
        ------
        IKError
            If the position is out of reach or needs a joint outside its limits.
        """
        wx, wy, wz = self._waist
        xb, yb, zb = x - wx, y - wy - self._shoulder_h, z - wz
        q0 = math.atan2(xb, zb)
        rho = math.hypot(xb, zb)
        l1, l2 = UPPER_ARM, FOREARM
        s2 = (rho * rho + yb * yb - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        if not -1.0 <= s2 <= 1.0:
            raise IKError(f"tip ({x:.4f}, {y:.4f}, {z:.4f}) m is out of the arm's reach")
        q2 = math.asin(s2)
        q1 = math.atan2(yb, rho) - math.atan2(-l2 * math.cos(q2), l1 + l2 * s2)
        q = (q0, q1, q2)
        for i, name in enumerate(("waist", "shoulder", "elbow")):
            if not self.lower[i] <= q[i] <= self.upper[i]:
                raise IKError(
                    f"tip ({x:.4f}, {y:.4f}, {z:.4f}) m needs {name} = {q[i]:.3f} rad, outside "
                    f"[{self.lower[i]}, {self.upper[i]}]"
                )
        return q
