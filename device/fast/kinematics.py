"""The Omni's three-joint chain in closed form, for the compiled servo step (device/fast/kernel.py).

Parameters are READ FROM THE PINOCCHIO MODEL of device/omni.urdf (`chain_params`): joint placements,
joint axes, link masses, centres of mass, inertias, armature and damping, joint limits, the tip frame.
Pinocchio stays the source of the model and the reference the tests compare with (FK, the
LOCAL_WORLD_ALIGNED translational Jacobian and `aba` equal to 1e-12 at thousands of random
configurations, tests/unit/test_fast_kinematics.py).

Hand-written because Pinocchio cannot be called from a numba kernel: an explicit recursive Newton–Euler
pass over the three bodies (Featherstone, Rigid Body Dynamics Algorithms, §5.3, in world coordinates):
    forward:  ω_i = ω_{i−1} + z_i q̇_i,  α_i = α_{i−1} + z_i q̈_i + ω_{i−1} × z_i q̇_i,
              a_{o,i} = a_{o,i−1} + α_{i−1} × r_i + ω_{i−1} × (ω_{i−1} × r_i),   a_{c,i} likewise;
    backward: f_i = m_i a_{c,i} + f_{i+1},  n_i = I_i α_i + ω_i × I_i ω_i + c_i × m_i a_{c,i} + n_{i+1} + r_{i+1} × f_{i+1},
              τ_i = z_i · n_i (+ armature_i q̈_i).
Forward dynamics (what `aba` returns, gravity off):  M(q) q̈ = τ − b(q, q̇), b from the pass with q̈ = 0,
M from the bodies' Jacobians (`_mass_matrix`); the 3×3 SPD system solved by Cholesky.
Layout of `P` (float64, 3 × NP, one row per joint): see the _R.. offsets below; `TIP` (12,): R (9), p (3).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# offsets in a joint row of P
_RP, _PP, _AX, _MASS, _COM, _INER, _ARM, _DAMP, _LO, _HI = 0, 9, 12, 15, 16, 19, 28, 29, 30, 31
NP = 32


def chain_params(model) -> tuple[np.ndarray, np.ndarray]:
    """Read the chain's parameters from a Pinocchio model of a serial 3-revolute-joint chain with a tip frame.

    Parameters
    ----------
    model : pinocchio.Model
        E.g. device.omni.load_model().

    Returns
    -------
    P : numpy.ndarray
        Shape (3, NP), one row per joint: placement, axis, mass (kg), CoM (m), inertia (kg·m²),
        armature, damping, limits (rad).
    TIP : numpy.ndarray
        Shape (12,), the tip frame's rotation (9) and translation (3, m) in the last joint's frame.

    Raises
    ------
    ValueError
        If the model is not a serial chain of three revolute joints with the tip on the last one.
    """
    if model.njoints != 4 or list(model.parents) != [0, 0, 1, 2]:
        raise ValueError("model: expected a serial chain of three joints")
    P = np.zeros((3, NP))
    for i in range(3):
        j = model.joints[i + 1]
        short = j.shortname()
        if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
            axis = np.eye(3)["XYZ".index(short[-1])]
        elif short == "JointModelRevoluteUnaligned":
            axis = np.asarray(j.extract().axis, dtype=float)
        else:
            raise ValueError(f"model: joint {model.names[i + 1]} is {short}, expected a revolute joint")
        M = model.jointPlacements[i + 1]
        inert = model.inertias[i + 1]
        P[i, _RP : _RP + 9] = np.asarray(M.rotation).ravel()
        P[i, _PP : _PP + 3] = M.translation
        P[i, _AX : _AX + 3] = axis / np.linalg.norm(axis)
        P[i, _MASS] = inert.mass
        P[i, _COM : _COM + 3] = inert.lever
        P[i, _INER : _INER + 9] = np.asarray(inert.inertia).ravel()
        P[i, _ARM] = model.armature[i]
        P[i, _DAMP] = model.damping[i]
        P[i, _LO] = model.lowerPositionLimit[i]
        P[i, _HI] = model.upperPositionLimit[i]
    fr = model.frames[model.getFrameId("tip")]
    if fr.parentJoint != 3:
        raise ValueError("model: the tip frame must hang on the last joint")
    tip = np.concatenate([np.asarray(fr.placement.rotation).ravel(), fr.placement.translation])
    return np.ascontiguousarray(P), np.ascontiguousarray(tip)


@njit(cache=True, inline="always")
def _mul(a, b):
    """3×3 product of row-major 9-tuples."""
    return (
        a[0] * b[0] + a[1] * b[3] + a[2] * b[6],
        a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
        a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
        a[3] * b[0] + a[4] * b[3] + a[5] * b[6],
        a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
        a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
        a[6] * b[0] + a[7] * b[3] + a[8] * b[6],
        a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
        a[6] * b[2] + a[7] * b[5] + a[8] * b[8],
    )


@njit(cache=True)
def _frames(P, q, R, o):
    """World rotations R (3, 9) and origins o (3, 3) of the three joint frames at q (no allocation)."""
    prev = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    px = py = pz = 0.0
    for i in range(3):
        # origin: o_i = o_{i−1} + R_{i−1} p_i
        a0, a1, a2 = P[i, _PP], P[i, _PP + 1], P[i, _PP + 2]
        px, py, pz = (
            px + prev[0] * a0 + prev[1] * a1 + prev[2] * a2,
            py + prev[3] * a0 + prev[4] * a1 + prev[5] * a2,
            pz + prev[6] * a0 + prev[7] * a1 + prev[8] * a2,
        )
        o[i, 0], o[i, 1], o[i, 2] = px, py, pz
        # rotation about the joint axis (Rodrigues)
        ux, uy, uz = P[i, _AX], P[i, _AX + 1], P[i, _AX + 2]
        c, s = math.cos(q[i]), math.sin(q[i])
        t = 1.0 - c
        rq = (
            c + ux * ux * t,
            ux * uy * t - uz * s,
            ux * uz * t + uy * s,
            uy * ux * t + uz * s,
            c + uy * uy * t,
            uy * uz * t - ux * s,
            uz * ux * t - uy * s,
            uz * uy * t + ux * s,
            c + uz * uz * t,
        )
        rp = (
            P[i, _RP],
            P[i, _RP + 1],
            P[i, _RP + 2],
            P[i, _RP + 3],
            P[i, _RP + 4],
            P[i, _RP + 5],
            P[i, _RP + 6],
            P[i, _RP + 7],
            P[i, _RP + 8],
        )
        prev = _mul(_mul(prev, rp), rq)
        for k in range(9):
            R[i, k] = prev[k]


@njit(cache=True)
def fk_jacobian(P, TIP, q, R, o, J):
    """Compute the tip position and the translational Jacobian (LOCAL_WORLD_ALIGNED).

    Parameters
    ----------
    P, TIP : numpy.ndarray
        From `chain_params`.
    q : numpy.ndarray
        Shape (3,), joint angles (rad).
    R, o : numpy.ndarray
        Work arrays (3, 9) and (3, 3), left holding the joint frames.
    J : numpy.ndarray
        Shape (9,), receives the Jacobian row-major (m/rad).

    Returns
    -------
    tuple of float
        Tip position (x, y, z) (m).
    """
    _frames(P, q, R, o)
    R2 = R[2]
    a0, a1, a2 = TIP[9], TIP[10], TIP[11]
    x = o[2, 0] + R2[0] * a0 + R2[1] * a1 + R2[2] * a2
    y = o[2, 1] + R2[3] * a0 + R2[4] * a1 + R2[5] * a2
    z = o[2, 2] + R2[6] * a0 + R2[7] * a1 + R2[8] * a2
    for j in range(3):  # column j = z_j × (p − o_j)
        Rj = R[j]
        ux, uy, uz = P[j, _AX], P[j, _AX + 1], P[j, _AX + 2]
        zx = Rj[0] * ux + Rj[1] * uy + Rj[2] * uz
        zy = Rj[3] * ux + Rj[4] * uy + Rj[5] * uz
        zz = Rj[6] * ux + Rj[7] * uy + Rj[8] * uz
        dx, dy, dz = x - o[j, 0], y - o[j, 1], z - o[j, 2]
        J[j] = zy * dz - zz * dy
        J[3 + j] = zz * dx - zx * dz
        J[6 + j] = zx * dy - zy * dx
    return x, y, z


@njit(cache=True)
def _rnea(P, R, o, v, a, tau, W):
    """τ = M(q) a + b(q, v) (no armature, gravity off) for the frames R, o; W (3, 12) work rows."""
    wx = wy = wz = 0.0  # ω_{i−1}
    ax_ = ay = az = 0.0  # α_{i−1}
    lx = ly = lz = 0.0  # linear acceleration of o_{i−1}
    qx = qy = qz = 0.0  # o_{i−1}
    for i in range(3):
        Ri = R[i]
        ux, uy, uz = P[i, _AX], P[i, _AX + 1], P[i, _AX + 2]
        zx = Ri[0] * ux + Ri[1] * uy + Ri[2] * uz
        zy = Ri[3] * ux + Ri[4] * uy + Ri[5] * uz
        zz = Ri[6] * ux + Ri[7] * uy + Ri[8] * uz
        rx, ry, rz = o[i, 0] - qx, o[i, 1] - qy, o[i, 2] - qz
        # a_o,i = a_o,i−1 + α × r + ω × (ω × r)   (previous body's ω, α)
        cx, cy, cz = wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx
        lx += ay * rz - az * ry + wy * cz - wz * cy
        ly += az * rx - ax_ * rz + wz * cx - wx * cz
        lz += ax_ * ry - ay * rx + wx * cy - wy * cx
        # α_i = α_{i−1} + z a_i + ω_{i−1} × z v_i ;  ω_i = ω_{i−1} + z v_i
        ax_ += zx * a[i] + (wy * zz - wz * zy) * v[i]
        ay += zy * a[i] + (wz * zx - wx * zz) * v[i]
        az += zz * a[i] + (wx * zy - wy * zx) * v[i]
        wx += zx * v[i]
        wy += zy * v[i]
        wz += zz * v[i]
        qx, qy, qz = o[i, 0], o[i, 1], o[i, 2]
        # centre of mass (world offset from o_i) and its acceleration
        c0, c1, c2 = P[i, _COM], P[i, _COM + 1], P[i, _COM + 2]
        sx = Ri[0] * c0 + Ri[1] * c1 + Ri[2] * c2
        sy = Ri[3] * c0 + Ri[4] * c1 + Ri[5] * c2
        sz = Ri[6] * c0 + Ri[7] * c1 + Ri[8] * c2
        cx, cy, cz = wy * sz - wz * sy, wz * sx - wx * sz, wx * sy - wy * sx
        m = P[i, _MASS]
        Fx = m * (lx + ay * sz - az * sy + wy * cz - wz * cy)
        Fy = m * (ly + az * sx - ax_ * sz + wz * cx - wx * cz)
        Fz = m * (lz + ax_ * sy - ay * sx + wx * cy - wy * cx)
        # I_world = R I R^T applied to α and ω:  R (I (R^T x))
        bx = Ri[0] * ax_ + Ri[3] * ay + Ri[6] * az
        by = Ri[1] * ax_ + Ri[4] * ay + Ri[7] * az
        bz = Ri[2] * ax_ + Ri[5] * ay + Ri[8] * az
        gx = Ri[0] * wx + Ri[3] * wy + Ri[6] * wz
        gy = Ri[1] * wx + Ri[4] * wy + Ri[7] * wz
        gz = Ri[2] * wx + Ri[5] * wy + Ri[8] * wz
        In = P[i, _INER : _INER + 9]
        Ia0 = In[0] * bx + In[1] * by + In[2] * bz
        Ia1 = In[3] * bx + In[4] * by + In[5] * bz
        Ia2 = In[6] * bx + In[7] * by + In[8] * bz
        Iw0 = In[0] * gx + In[1] * gy + In[2] * gz
        Iw1 = In[3] * gx + In[4] * gy + In[5] * gz
        Iw2 = In[6] * gx + In[7] * gy + In[8] * gz
        Iax = Ri[0] * Ia0 + Ri[1] * Ia1 + Ri[2] * Ia2
        Iay = Ri[3] * Ia0 + Ri[4] * Ia1 + Ri[5] * Ia2
        Iaz = Ri[6] * Ia0 + Ri[7] * Ia1 + Ri[8] * Ia2
        Iwx = Ri[0] * Iw0 + Ri[1] * Iw1 + Ri[2] * Iw2
        Iwy = Ri[3] * Iw0 + Ri[4] * Iw1 + Ri[5] * Iw2
        Iwz = Ri[6] * Iw0 + Ri[7] * Iw1 + Ri[8] * Iw2
        W[i, 0], W[i, 1], W[i, 2] = Fx, Fy, Fz
        W[i, 3] = Iax + wy * Iwz - wz * Iwy + sy * Fz - sz * Fy  # moment about o_i
        W[i, 4] = Iay + wz * Iwx - wx * Iwz + sz * Fx - sx * Fz
        W[i, 5] = Iaz + wx * Iwy - wy * Iwx + sx * Fy - sy * Fx
        W[i, 6], W[i, 7], W[i, 8] = zx, zy, zz
    fx = fy = fz = nx = ny = nz = 0.0
    for i in range(2, -1, -1):
        if i < 2:  # moment of the child's force about o_i
            rx, ry, rz = o[i + 1, 0] - o[i, 0], o[i + 1, 1] - o[i, 1], o[i + 1, 2] - o[i, 2]
            nx += ry * fz - rz * fy
            ny += rz * fx - rx * fz
            nz += rx * fy - ry * fx
        fx += W[i, 0]
        fy += W[i, 1]
        fz += W[i, 2]
        nx += W[i, 3]
        ny += W[i, 4]
        nz += W[i, 5]
        tau[i] = W[i, 6] * nx + W[i, 7] * ny + W[i, 8] * nz


@njit(cache=True)
def _mass_matrix(P, R, o, W, M):
    """M(q) = Σ_i m_i J_{c,i}^T J_{c,i} + J_{ω,i}^T (R_i I_i R_i^T) J_{ω,i} + diag(armature)
    (J_{ω,i} column j = z_j, J_{c,i} column j = z_j × (c_i − o_j), for j ≤ i); the world axes z_j are
    W[j, 6:9], left there by `_rnea`."""
    for a in range(3):
        for b in range(3):
            M[a, b] = 0.0
        M[a, a] = P[a, _ARM]
    for i in range(3):
        Ri = R[i]
        c0, c1, c2 = P[i, _COM], P[i, _COM + 1], P[i, _COM + 2]
        cx = o[i, 0] + Ri[0] * c0 + Ri[1] * c1 + Ri[2] * c2
        cy = o[i, 1] + Ri[3] * c0 + Ri[4] * c1 + Ri[5] * c2
        cz = o[i, 2] + Ri[6] * c0 + Ri[7] * c1 + Ri[8] * c2
        m = P[i, _MASS]
        In = P[i, _INER : _INER + 9]
        for j in range(i + 1):
            zx, zy, zz = W[j, 6], W[j, 7], W[j, 8]
            dx, dy, dz = cx - o[j, 0], cy - o[j, 1], cz - o[j, 2]
            # scratch: W[j, 9:12] = z_j × (c_i − o_j), W[j, 0:3] = z_j in body i's frame
            W[j, 9], W[j, 10], W[j, 11] = zy * dz - zz * dy, zz * dx - zx * dz, zx * dy - zy * dx
            ax_ = Ri[0] * zx + Ri[3] * zy + Ri[6] * zz
            ay = Ri[1] * zx + Ri[4] * zy + Ri[7] * zz
            az = Ri[2] * zx + Ri[5] * zy + Ri[8] * zz
            W[j, 0], W[j, 1], W[j, 2] = ax_, ay, az
        for j in range(i + 1):
            for k in range(j + 1):
                val = (
                    m * (W[j, 9] * W[k, 9] + W[j, 10] * W[k, 10] + W[j, 11] * W[k, 11])
                    + W[j, 0] * (In[0] * W[k, 0] + In[1] * W[k, 1] + In[2] * W[k, 2])
                    + W[j, 1] * (In[3] * W[k, 0] + In[4] * W[k, 1] + In[5] * W[k, 2])
                    + W[j, 2] * (In[6] * W[k, 0] + In[7] * W[k, 1] + In[8] * W[k, 2])
                )
                M[j, k] += val
                if k != j:
                    M[k, j] += val


@njit(cache=True)
def forward_dynamics(P, q, v, tau, R, o, W, S, acc):
    """Compute q̈ = M(q)⁻¹ (τ − b(q, q̇)) with armature on M's diagonal (= pinocchio.aba, gravity off).

    Parameters
    ----------
    P : numpy.ndarray
        From `chain_params`.
    q, v, tau : numpy.ndarray
        Shape (3,): joint angles (rad), velocities (rad/s), torques (N·m).
    R, o, W, S : numpy.ndarray
        Work arrays (3, 9), (3, 3), (3, 12), (7, 3) (no allocation).
    acc : numpy.ndarray
        Shape (3,), receives q̈ (rad/s²).
    """
    _frames(P, q, R, o)
    z3, b, M = S[0], S[3], S[4:7]
    z3[:] = 0.0
    _rnea(P, R, o, v, z3, b, W)
    _mass_matrix(P, R, o, W, M)
    # Cholesky of the SPD 3×3 mass matrix, then two triangular solves
    l00 = math.sqrt(M[0, 0])
    l10 = M[1, 0] / l00
    l20 = M[2, 0] / l00
    l11 = math.sqrt(M[1, 1] - l10 * l10)
    l21 = (M[2, 1] - l20 * l10) / l11
    l22 = math.sqrt(M[2, 2] - l20 * l20 - l21 * l21)
    r0, r1, r2 = tau[0] - b[0], tau[1] - b[1], tau[2] - b[2]
    y0 = r0 / l00
    y1 = (r1 - l10 * y0) / l11
    y2 = (r2 - l20 * y0 - l21 * y1) / l22
    acc[2] = y2 / l22
    acc[1] = (y1 - l21 * acc[2]) / l11
    acc[0] = (y0 - l10 * acc[1] - l20 * acc[2]) / l00
