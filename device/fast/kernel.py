"""The whole servo step in one numba kernel, over a chunk of samples (no Python per sample).

`run_chunk` repeats, per sample, exactly what device/loop.py ServoLoop.step does with device/omni.py
SimulatedOmni, the task flows of device/task_flow.py, the force laws of device/constraints.py and the
hand law of device/virtual/motion.py CorrectingHand (the reference path, kept as the tests' oracle):

  encoders (quantised joints) → FK + Jacobian (device/fast/kinematics.py) → FOAW (device/foaw.py kernel)
  → hand input (planned hand + visual correction + tremor, clamped to the box; NaN releases it)
  → task flow (PathFlow / TargetFlow) → closest point (device/geometry.py kernel) + guidance force, or the
  active wall's force → [scaled by the assist's policy, device/fast/policy.py] → boundary spring → J^T F
  → saturation (direction kept) → hand spring-damper on the first-order tip → forward dynamics
  + semi-implicit Euler + hard joint stops → one recorded row.

State lives in arrays (so a trial can be run in chunks): FS float state, IS int state, CFG settings; the
offsets are the names below.  t_cpu cannot be read inside the kernel: the caller fills that column.
Hand-written: the per-sample glue of the loop has no library equivalent.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from device.contract import COL, FS, Phase
from device.fast.kinematics import NP, fk_jacobian, forward_dynamics
from device.fast.policy import P_OFF, policy_scale
from device.foaw import _update3
from device.geometry import _closest_kernel

# FS: float state
F_Q, F_V, F_FX, F_FY, F_CX, F_CY, F_PUSHED, F_QX, F_QY, F_HOLD, F_EVX, F_EVY = 0, 3, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15
F_S, F_DEC, F_P = 16, 17, 18  # the assist: yield's scale, decision and p after the previous row
N_FS = 19
# IS: int state (I_WATCH: end the chunk after the first row with a constraint force)
I_K, I_FRESH, I_PHASE, I_ENFORCE, I_DONE, I_ELEMENT, I_START_END, I_TI, I_ACTIVE, I_EVENT, I_WATCH = range(11)
N_IS = 11
# EV: the reactive hand's stop conditions (device/virtual/target_compiled.py; E_ON = 0: never stop)
E_ON, E_SKIP, E_PH, E_EL, E_FORCE, E_AIM, E_AX, E_AY, E_TOL2, E_TIMER, E_HORIZON = range(11)
N_EV = 11
# CFG: settings (C_TM and C_CAL hold 3 slots each)
C_DT, C_KB, C_X0, C_X1, C_Y0, C_Y1, C_Z0, C_Z1, C_ZP, C_TM = range(10)
C_HK, C_HD, C_RES, C_CAL = range(12, 16)
C_R, C_K, C_D, C_TOL2, C_END2, C_REACH2, C_HOLD2, C_HOLDT = range(18, 26)
C_GAIN, C_YIELD, C_LEAK, C_FMAX, C_KEFF, C_ESC, C_KIND = range(26, 33)
C_POLICY, C_FLOOR, C_DOWN, C_UP = range(33, 37)  # the assist's policy (device/fast/policy.py; P_OFF: none)
N_CFG = 37
KIND_PATH, KIND_TARGET = 0, 1
# phase codes (device/contract.py Phase)
START, FOLLOW, CENTRE, REACH, HOLD, RETURN, DONE = (
    int(p) for p in (Phase.START, Phase.FOLLOW, Phase.CENTRE, Phase.REACH, Phase.HOLD, Phase.RETURN, Phase.DONE)
)
HAND_LIMIT = 1.0

# the recorded row's columns, by name from device/contract.py COL (module globals: numba folds them into the
# compiled kernel as constants, so a change of the channel order needs no edit here)
R_T_SIM, R_T_CPU, R_Q0, R_Q1, R_Q2 = (COL[n] for n in ("t_sim", "t_cpu", "q0", "q1", "q2"))
R_X, R_Y, R_Z, R_VX, R_VY, R_VZ = (COL[n] for n in ("x", "y", "z", "vx", "vy", "vz"))
R_HX, R_HY, R_HZ, R_FX, R_FY, R_FZ = (COL[n] for n in ("hx", "hy", "hz", "fx", "fy", "fz"))
R_FBX, R_FBY, R_FBZ, R_TAU_CMD0, R_TAU_CMD1, R_TAU_CMD2 = (
    COL[n] for n in ("fbx", "fby", "fbz", "tau_cmd0", "tau_cmd1", "tau_cmd2")
)
R_TAU0, R_TAU1, R_TAU2, R_SATURATED, R_PENETRATION, R_ELEMENT = (
    COL[n] for n in ("tau0", "tau1", "tau2", "saturated", "penetration", "element")
)
R_XEQ_X, R_XEQ_Y, R_INTENT, R_PHASE = (COL[n] for n in ("xeq_x", "xeq_y", "intent", "phase"))
assert sorted(v for k, v in globals().items() if k.startswith("R_")) == list(range(len(COL))), "a channel has no R_"


@njit(cache=True)
def _path_flow(fs, is_, cfg, ends, obstacles, t, x, y):
    """device/task_flow.py PathFlow.update."""
    n_o = obstacles.shape[0]
    if n_o > 0:
        best, best_d2 = -1, cfg[C_REACH2]
        for i in range(n_o):
            d2 = (x - obstacles[i, 0]) ** 2 + (y - obstacles[i, 1]) ** 2
            if d2 <= best_d2:
                best, best_d2 = i, d2
        is_[I_ELEMENT] = best
    ph = is_[I_PHASE]
    if ph == START:
        se = is_[I_START_END]
        for end in range(2):
            if se >= 0 and end != se:
                continue
            if (x - ends[end, 0]) ** 2 + (y - ends[end, 1]) ** 2 <= cfg[C_TOL2]:
                is_[I_START_END] = end
                is_[I_PHASE], is_[I_ENFORCE] = FOLLOW, 1
                break
    elif ph == FOLLOW:
        e = 1 - is_[I_START_END]
        if (x - ends[e, 0]) ** 2 + (y - ends[e, 1]) ** 2 <= cfg[C_END2]:
            is_[I_PHASE], is_[I_ENFORCE], is_[I_DONE] = DONE, 0, 1


@njit(cache=True)
def _target_flow(fs, is_, cfg, centre, targets, order, t, x, y):
    """device/task_flow.py TargetFlow.update (the active wall = the active target)."""
    ph = is_[I_PHASE]
    if ph == CENTRE or ph == RETURN:
        if (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= cfg[C_TOL2]:
            is_[I_TI] += 1
            if is_[I_TI] >= order.shape[0]:
                is_[I_ACTIVE] = is_[I_ELEMENT] = -1
                is_[I_PHASE], is_[I_DONE] = DONE, 1
            else:
                is_[I_ACTIVE] = is_[I_ELEMENT] = order[is_[I_TI]]
                is_[I_PHASE] = REACH
    elif ph == REACH:
        k = is_[I_ACTIVE]
        if (x - targets[k, 0]) ** 2 + (y - targets[k, 1]) ** 2 <= cfg[C_HOLD2]:
            is_[I_PHASE] = HOLD
            fs[F_HOLD] = t
    elif ph == HOLD:
        k = is_[I_ACTIVE]
        if not (x - targets[k, 0]) ** 2 + (y - targets[k, 1]) ** 2 <= cfg[C_HOLD2]:
            is_[I_PHASE] = REACH
        elif t - fs[F_HOLD] >= cfg[C_HOLDT]:
            is_[I_PHASE] = RETURN


@njit(cache=True)
def _hand(fs, cfg, k, x, y, px_, py_, push, tx, ty):
    """device/virtual/motion.py CorrectingHand.hand over a precomputed plan (px, py, mode per sample;
    mode 1 pushing, 0 neither (the correction leaks), 2 frozen (kept as it is))."""
    n = px_.shape[0]
    kk = k if k < n else n - 1
    px, py = px_[kk], py_[kk]
    mode = push[kk]
    if mode == 1:
        ex, ey = px - x, py - y
        if ex == ex and ey == ey:
            fx, fy = fs[F_FX], fs[F_FY]
            f = math.sqrt(fx * fx + fy * fy)
            f_des = cfg[C_FMAX]
            if cfg[C_KEFF] < math.inf:
                f_des = min(f_des, cfg[C_KEFF] * math.sqrt(ex * ex + ey * ey))
            fs[F_PUSHED] += cfg[C_ESC]
            f_des *= 1.0 + fs[F_PUSHED]
            if f < f_des:
                fs[F_CX] += ex * cfg[C_GAIN]
                fs[F_CY] += ey * cfg[C_GAIN]
            else:
                g = (1.0 - f_des / f) * cfg[C_YIELD]
                fs[F_CX] += fx * g
                fs[F_CY] += fy * g
    elif mode == 0:
        fs[F_PUSHED] = 0.0
        fs[F_CX] *= cfg[C_LEAK]
        fs[F_CY] *= cfg[C_LEAK]
    kt = k if k < tx.shape[0] else tx.shape[0] - 1
    return px + fs[F_CX] + tx[kt], py + fs[F_CY] + ty[kt]


@njit(cache=True)
def _event(ev, fs, is_, k, t, x, y):
    """True when the reactive hand must look at this sample (device/virtual/target_compiled.py): the horizon
    of its plan or its next timer is reached, the flow's phase/element changed, a watched force is felt, or
    the tip is on the aimed point (a superset of the subject's own tests: a spurious stop is harmless)."""
    if k >= ev[E_HORIZON] or t >= ev[E_TIMER] or is_[I_PHASE] != ev[E_PH] or is_[I_ELEMENT] != ev[E_EL]:
        return True
    if ev[E_FORCE] != 0.0 and (fs[F_FX] != 0.0 or fs[F_FY] != 0.0):
        return True
    return ev[E_AIM] != 0.0 and (x - ev[E_AX]) ** 2 + (y - ev[E_AY]) ** 2 <= ev[E_TOL2]


@njit(cache=True)
def run_chunk(
    n_steps,
    fs,
    is_,
    cfg,
    P,
    TIP,
    geo,
    walls,
    ends,
    obstacles,
    centre,
    targets,
    order,
    px_,
    py_,
    push,
    intent_,
    tx,
    ty,
    buf,
    st,
    par,
    work,
    ev,
    hard,
    scale_out,
    out,
):
    """Run up to n_steps servo samples (stops after the sample where the flow is done and, with I_WATCH, after
    the first sample with a constraint force); rows into out[0:n].

    Parameters
    ----------
    n_steps : int
        Most samples to run.
    fs, is_, cfg : numpy.ndarray
        Float state (N_FS,), int state (N_IS,) and settings (N_CFG,) at the offsets above (SI units);
        `fs` and `is_` are updated in place.
    P, TIP : numpy.ndarray
        The chain's parameters (3, NP) and tip frame (12,) (device/fast/kinematics.py chain_params).
    geo : numpy.ndarray
        The path's Polyline index (device/geometry.py layout); mutated (warm-start hint).
    walls : numpy.ndarray
        Shape (n, 4), walls (px, py, nx, ny) (m).
    ends, obstacles, centre, targets : numpy.ndarray
        Task flow geometry (m).
    order : numpy.ndarray
        Target visiting order (int64).
    px_, py_ : numpy.ndarray
        Planned hand per sample (m).
    push : numpy.ndarray
        int8 per sample: 1 the correction integrates the tip error, 0 it leaks, 2 it is kept.
    intent_ : numpy.ndarray
        int per sample (+1 / −1 / 0).
    tx, ty : numpy.ndarray
        Tremor per sample (m).
    buf, st, par : numpy.ndarray
        FOAW state and parameters (device/foaw.py), updated in place.
    work : numpy.ndarray
        float64 (24, 12) scratch.
    ev : numpy.ndarray
        (N_EV,) stop conditions (E_ON = 0: none); on a stop the sample is not run, I_EVENT is set and the
        tip is left in F_EVX, F_EVY; E_SKIP skips the test at the first sample (cleared).
    hard : numpy.ndarray
        int8 mask of the policy's hard elements (device/fast/policy.py hard_mask).
    scale_out : numpy.ndarray
        (≥ n_steps,) the assist's scale of each row (written only with a policy, cfg[C_POLICY] ≠ P_OFF).
    out : numpy.ndarray
        (≥ n_steps, N_CHANNELS) rows; the t_cpu column is left to the caller.

    Returns
    -------
    int
        Number of samples run.
    """
    R = work[0:3, 0:9]
    o = work[3:6, 0:3]
    W = work[6:9, :]
    S = work[9:16, 0:3]
    qa = work[16, 0:3]
    va = work[16, 3:6]
    ta = work[16, 6:9]
    acc = work[16, 9:12]
    qr = work[17, 0:3]
    J = work[18, 0:9]
    dt, kb = cfg[C_DT], cfg[C_KB]
    x0, x1, y0, y1, z0, z1 = cfg[C_X0], cfg[C_X1], cfg[C_Y0], cfg[C_Y1], cfg[C_Z0], cfg[C_Z1]
    m0, m1, m2 = cfg[C_TM], cfg[C_TM + 1], cfg[C_TM + 2]
    res = cfg[C_RES]
    kind = int(cfg[C_KIND])
    policy, floor, down, up = int(cfg[C_POLICY]), cfg[C_FLOOR], cfg[C_DOWN], cfg[C_UP]
    done = 0
    for row in range(n_steps):
        k = is_[I_K]
        t = k * dt
        # ---- encoders + FK + Jacobian at the read joints (SimulatedOmni._kinematics)
        for i in range(3):
            c = cfg[C_CAL + i]
            qr[i] = c + np.rint((fs[F_Q + i] - c) / res) * res
        x, y, z = fk_jacobian(P, TIP, qr, R, o, J)
        if ev[E_ON] != 0.0:
            if ev[E_SKIP] != 0.0:
                ev[E_SKIP] = 0.0
            elif _event(ev, fs, is_, k, t, x, y):
                fs[F_EVX], fs[F_EVY] = x, y
                is_[I_EVENT] = 1
                break
        # ---- FOAW velocity (start-up fill with the first sample)
        if math.isfinite(x + y + z):
            if is_[I_FRESH]:
                for j in range(buf.shape[1]):
                    buf[0, j], buf[1, j], buf[2, j] = x, y, z
                st[4] = 1
                st[5:] = st[2]
                is_[I_FRESH] = 0
            vx, vy, vz = _update3(buf, st, par, x, y, z)
        else:
            vx = vy = vz = math.nan
        # ---- hand input, clamped to the box; NaN/inf releases it
        kh = int(t * FS + 0.5)
        hx, hy = _hand(fs, cfg, kh, x, y, px_, py_, push, tx, ty)
        kk = kh if kh < intent_.shape[0] else intent_.shape[0] - 1
        intent = intent_[kk]
        hand_ok = -HAND_LIMIT < hx < HAND_LIMIT and -HAND_LIMIT < hy < HAND_LIMIT
        if hand_ok:
            hx = x0 if hx < x0 else (x1 if hx > x1 else hx)
            hy = y0 if hy < y0 else (y1 if hy > y1 else hy)
            hz = cfg[C_ZP]
        else:
            hx = hy = hz = math.nan
        # ---- task flow + constraint force
        if kind == KIND_PATH:
            _path_flow(fs, is_, cfg, ends, obstacles, t, x, y)
        else:
            _target_flow(fs, is_, cfg, centre, targets, order, t, x, y)
        fx = fy = pen = 0.0
        qx, qy = x, y
        if is_[I_ENFORCE]:
            if kind == KIND_PATH:
                if not math.isfinite(x + y + vx + vy):
                    qx, qy = fs[F_QX], fs[F_QY]
                else:
                    qx, qy, _, d = _closest_kernel(x, y, geo)
                    fs[F_QX], fs[F_QY] = qx, qy
                    pen = d - cfg[C_R]
                    if pen > 0.0:
                        kp = cfg[C_K] * pen / d
                        fx = -kp * (x - qx) - cfg[C_D] * vx
                        fy = -kp * (y - qy) - cfg[C_D] * vy
            else:
                a = is_[I_ACTIVE]
                if 0 <= a < walls.shape[0]:
                    wpx, wpy, wnx, wny = walls[a, 0], walls[a, 1], walls[a, 2], walls[a, 3]
                    if not math.isfinite(x + y + vx + vy):
                        qx, qy = wpx, wpy
                    else:
                        depth = (x - wpx) * wnx + (y - wpy) * wny
                        qx, qy = x - depth * wnx, y - depth * wny
                        pen = depth
                        if depth > 0.0:
                            kd = cfg[C_K] * depth
                            fx = -kd * wnx - cfg[C_D] * vx
                            fy = -kd * wny - cfg[C_D] * vy
        element = is_[I_ELEMENT]
        # ---- boundary spring, NaN guard, J^T F, saturation
        fbx = kb * (x0 - x) if x < x0 else (kb * (x1 - x) if x > x1 else 0.0)
        fby = kb * (y0 - y) if y < y0 else (kb * (y1 - y) if y > y1 else 0.0)
        fbz = kb * (z0 - z) if z < z0 else (kb * (z1 - z) if z > z1 else 0.0)
        Fx, Fy, Fz = fx + fbx, fy + fby, fbz
        if not hand_ok or not math.isfinite(Fx + Fy + Fz + x + y + z + vx + vy):
            fx = fy = pen = fbx = fby = fbz = Fx = Fy = Fz = 0.0
        if policy != P_OFF:  # device/loop.py: the assist scales K and D of the constraint law only
            sa = policy_scale(policy, floor, down, up, fs[F_S], hard, element, pen, fs[F_DEC], fs[F_P])
            fs[F_S] = scale_out[row] = sa
            fx, fy = fx * sa, fy * sa
            Fx, Fy = fx + fbx, fy + fby
        c0 = J[0] * Fx + J[3] * Fy + J[6] * Fz
        c1 = J[1] * Fx + J[4] * Fy + J[7] * Fz
        c2 = J[2] * Fx + J[5] * Fy + J[8] * Fz
        s = max(abs(c0) / m0, abs(c1) / m1, abs(c2) / m2)
        if s > 1.0:
            a0, a1, a2, sat = c0 / s, c1 / s, c2 / s, 1.0
        else:
            a0, a1, a2, sat = c0, c1, c2, 0.0
        # ---- SimulatedOmni.command_torques + advance
        if math.isfinite(a0) and math.isfinite(a1) and math.isfinite(a2):
            t0, t1, t2 = a0, a1, a2
        else:
            t0 = t1 = t2 = 0.0
        q0, q1, q2 = fs[F_Q], fs[F_Q + 1], fs[F_Q + 2]
        v0, v1, v2 = fs[F_V], fs[F_V + 1], fs[F_V + 2]
        t0 -= P[0, 29] * v0
        t1 -= P[1, 29] * v1
        t2 -= P[2, 29] * v2
        if math.isfinite(hx) and math.isfinite(hy) and math.isfinite(hz):
            d0, d1, d2 = q0 - qr[0], q1 - qr[1], q2 - qr[2]
            ppx = x + J[0] * d0 + J[1] * d1 + J[2] * d2
            ppy = y + J[3] * d0 + J[4] * d1 + J[5] * d2
            ppz = z + J[6] * d0 + J[7] * d1 + J[8] * d2
            pvx = J[0] * v0 + J[1] * v1 + J[2] * v2
            pvy = J[3] * v0 + J[4] * v1 + J[5] * v2
            pvz = J[6] * v0 + J[7] * v1 + J[8] * v2
            K, D = cfg[C_HK], cfg[C_HD]
            hfx = K * (hx - ppx) - D * pvx
            hfy = K * (hy - ppy) - D * pvy
            hfz = K * (hz - ppz) - D * pvz
            t0 += J[0] * hfx + J[3] * hfy + J[6] * hfz
            t1 += J[1] * hfx + J[4] * hfy + J[7] * hfz
            t2 += J[2] * hfx + J[5] * hfy + J[8] * hfz
        qa[0], qa[1], qa[2] = q0, q1, q2
        va[0], va[1], va[2] = v0, v1, v2
        ta[0], ta[1], ta[2] = t0, t1, t2
        forward_dynamics(P, qa, va, ta, R, o, W, S, acc)
        v0 += acc[0] * dt
        v1 += acc[1] * dt
        v2 += acc[2] * dt
        qn = (q0 + v0 * dt, q1 + v1 * dt, q2 + v2 * dt)
        vn = (v0, v1, v2)
        for i in range(3):
            qi, vi, lo, hi = qn[i], vn[i], P[i, 30], P[i, 31]
            if qi < lo:
                qi, vi = lo, max(vi, 0.0)
            elif qi > hi:
                qi, vi = hi, min(vi, 0.0)
            fs[F_Q + i], fs[F_V + i] = qi, vi
        # ---- record (device/contract.py channel order; t_cpu filled by the caller)
        r = out[row]
        r[R_T_SIM], r[R_T_CPU], r[R_Q0], r[R_Q1], r[R_Q2] = t, 0.0, qr[0], qr[1], qr[2]
        r[R_X], r[R_Y], r[R_Z], r[R_VX], r[R_VY], r[R_VZ] = x, y, z, vx, vy, vz
        r[R_HX], r[R_HY], r[R_HZ], r[R_FX], r[R_FY], r[R_FZ] = hx, hy, hz, fx, fy, 0.0
        r[R_FBX], r[R_FBY], r[R_FBZ] = fbx, fby, fbz
        r[R_TAU_CMD0], r[R_TAU_CMD1], r[R_TAU_CMD2], r[R_TAU0], r[R_TAU1], r[R_TAU2] = c0, c1, c2, a0, a1, a2
        r[R_SATURATED], r[R_PENETRATION], r[R_ELEMENT] = sat, pen, float(element)
        r[R_XEQ_X], r[R_XEQ_Y], r[R_INTENT], r[R_PHASE] = qx, qy, float(intent), float(is_[I_PHASE])
        fs[F_FX], fs[F_FY] = fx, fy
        is_[I_K] = k + 1
        done += 1
        if is_[I_DONE] or (is_[I_WATCH] and (fx != 0.0 or fy != 0.0)):
            break
    return done


assert N_CFG == C_UP + 1 and NP == 32
