"""The servo loop: one step function (thesis Fig. 2.4 control scheme).

step():  read encoders → FK (tip, J) → FOAW velocity (Eq. 2.13) → hand input → task flow →
closest point + constraint force (Eq. 2.16–2.19) → [optional assist: scale of K and D] → workspace boundary
spring → τ = J^T F (Eq. 2.24) → saturation (whole vector scaled, direction kept) → integrate the dynamics
(device.advance) → one sample.
Python floats only on this path (no tiny numpy arrays); the recorder writes into a preallocated chunk.

Safety decisions (docs/method.md §2):
* the boundary spring  fb = −K_B·(excess beyond the box) per axis (K_B = 2000 N/m) is computed here,
  commanded through the motors with the constraint force (so it is saturated too) and recorded apart
  (fbx, fby, fbz), never in f;
* the hand input is clamped to the workspace box (device/hand.py); a NaN/inf hand releases the hand and,
  like a NaN/inf tip or force, zeroes the commanded force for that sample.

The loop's state and inputs: device/loop_state.py; its runners (`run_fast`, `RealTimeRunner`):
device/loop_runners.py.
"""

from __future__ import annotations

import math
import time

from device.adaptation import Assist
from device.contract import Phase, Sample, T
from device.foaw import FOAW
from device.loop_state import HandInput, LoopState, TaskFlow
from device.recorder import Recorder
from device.workspace import Workspace

T_SERVO = T  # s (device/contract.py)
BOUNDARY_STIFFNESS = 2000.0  # N/m, workspace boundary spring (ASSUMED; ≈ the Omni's max stiffness)
NO_PHASE = int(Phase.NONE)  # the phase recorded without a task flow
HAND_LIMIT = 1.0  # m: |hand| beyond this (or NaN/inf) is not a hand position: released


class ServoLoop:
    """One 1 kHz servo step over a HapticDevice, a constraint, a hand input and an optional task flow.

    Parameters
    ----------
    device : HapticDevice
        The (real or simulated) device; its optional `sample()` and `set_hand()` are used when present.
    constraint : Constraint
        Gives the constraint force (Eq. 2.16–2.19) via `force(x, y, vx, vy)`.
    recorder : Recorder
        Receives one row per sample.
    hand : HandInput
        Source of the hand position (m) and intent.
    workspace : Workspace
        Workspace box (m), plane height z_plane (m) and torque limits tau_max (N·m).
    flow : TaskFlow, optional
        Task phase machine; without it the constraint is always enforced.
    velocity : FOAW, optional
        Velocity estimator (Eq. 2.13); default `FOAW()`.
    dt : float, optional
        Servo period (s); default T_SERVO = 1 ms.
    boundary_stiffness : float, optional
        Workspace boundary spring K_B (N/m); default 2000.
    assist : Assist, optional
        Adaptive-constraint hook (device/adaptation.py): its `scale(t, element, penetration)` multiplies the
        constraint force (fx, fy) — K and D — before the boundary spring is added; `observe(row)` gets each
        recorded row.  None (default): the step is unchanged, bit for bit.
    """

    def __init__(
        self,
        device,
        constraint,
        recorder: Recorder,
        hand: HandInput,
        workspace: Workspace,
        flow: TaskFlow | None = None,
        velocity=None,
        dt: float = T_SERVO,
        boundary_stiffness: float = BOUNDARY_STIFFNESS,
        assist: Assist | None = None,
    ):
        self.device = device
        self.constraint = constraint
        self.recorder = recorder
        self.hand = hand
        self.workspace = workspace
        self.flow = flow
        self.velocity = velocity if velocity is not None else FOAW()
        self.dt = float(dt)
        self.k_b = float(boundary_stiffness)
        self.state = LoopState()
        self.assist = assist
        self._tau_max = tuple(float(t) for t in workspace.tau_max)
        self._box = (
            workspace.x_min,
            workspace.x_max,
            workspace.y_min,
            workspace.y_max,
            workspace.z_min,
            workspace.z_max,
        )
        self._z_plane = workspace.z_plane
        self._sample = getattr(device, "sample", None) or self._sample_protocol
        # simulated devices take the hand input; on a real device the hand holds the stylus itself
        self._set_hand = getattr(device, "set_hand", None) or (lambda hx, hy, hz: None)
        self._k = 0
        self._fresh = True
        self.t0_cpu: float | None = None

    def _sample_protocol(self):
        """(joints, tip, J as 9 floats) through the HapticDevice protocol (any device)."""
        dev = self.device
        Jr = dev.jacobian()
        return dev.read_joints(), dev.read_tip(), (*Jr[0], *Jr[1], *Jr[2])

    def step(self) -> None:
        """Run one servo step (thesis Fig. 2.4) and record one sample.

        Encoders → FK (tip, J) → FOAW velocity (Eq. 2.13) → hand input → task flow → closest point and
        constraint force (Eq. 2.16–2.19) → boundary spring → τ = Jᵀ F (Eq. 2.24) → saturation (the whole
        vector scaled, direction kept) → device dynamics over `dt`. Updates `state` and appends to the recorder.
        """
        now = time.perf_counter()
        if self.t0_cpu is None:
            self.t0_cpu = now
        dev, st = self.device, self.state
        t = self._k * self.dt
        (q0, q1, q2), (x, y, z), J = self._sample()
        if math.isfinite(x + y + z):
            if self._fresh:
                self.velocity.reset((x, y, z))  # start-up fill with the first sample (no spike)
                self._fresh = False
            vx, vy, vz = self.velocity.update((x, y, z))
        else:  # a bad reading never enters the velocity history
            vx = vy = vz = math.nan
        st.t, st.x, st.y, st.z, st.vx, st.vy, st.vz = t, x, y, z, vx, vy, vz

        hx, hy, intent = self.hand.hand(t, st)
        x0, x1, y0, y1, z0, z1 = self._box
        hand_ok = -HAND_LIMIT < hx < HAND_LIMIT and -HAND_LIMIT < hy < HAND_LIMIT  # False for NaN/inf
        if hand_ok:  # clamp to the workspace box (see device/hand.py)
            hx = x0 if hx < x0 else (x1 if hx > x1 else hx)
            hy = y0 if hy < y0 else (y1 if hy > y1 else hy)
            hz = self._z_plane
        else:
            hx = hy = hz = math.nan
        self._set_hand(hx, hy, hz)

        flow = self.flow
        if flow is not None:
            flow.update(t, x, y)
        fx = fy = pen = 0.0
        qx, qy, element = x, y, -1
        if flow is None or flow.enforce:
            out = self.constraint.force(x, y, vx, vy)
            fx, fy, pen, qx, qy, element = out.fx, out.fy, out.penetration, out.qx, out.qy, out.element
        if flow is not None:
            element = flow.element

        kb = self.k_b
        fbx = kb * (x0 - x) if x < x0 else (kb * (x1 - x) if x > x1 else 0.0)
        fby = kb * (y0 - y) if y < y0 else (kb * (y1 - y) if y > y1 else 0.0)
        fbz = kb * (z0 - z) if z < z0 else (kb * (z1 - z) if z > z1 else 0.0)
        Fx, Fy, Fz = fx + fbx, fy + fby, fbz
        if not hand_ok or not math.isfinite(Fx + Fy + Fz + x + y + z + vx + vy):
            fx = fy = pen = fbx = fby = fbz = Fx = Fy = Fz = 0.0
        assist = self.assist
        if assist is not None:  # scale K and D of the constraint law only (never the boundary spring)
            a = assist.scale(t, element, pen)
            fx, fy = fx * a, fy * a
            Fx, Fy = fx + fbx, fy + fby

        c0 = J[0] * Fx + J[3] * Fy + J[6] * Fz
        c1 = J[1] * Fx + J[4] * Fy + J[7] * Fz
        c2 = J[2] * Fx + J[5] * Fy + J[8] * Fz
        m0, m1, m2 = self._tau_max
        s = max(abs(c0) / m0, abs(c1) / m1, abs(c2) / m2)
        if s > 1.0:
            a0, a1, a2, sat = c0 / s, c1 / s, c2 / s, 1
        else:
            a0, a1, a2, sat = c0, c1, c2, 0
        dev.command_torques((a0, a1, a2))
        dev.advance(self.dt)

        phase = flow.phase if flow is not None else NO_PHASE
        t_cpu = now - self.t0_cpu
        row = Sample(  # every channel by name (device/contract.py declares the order once)
            t_sim=t,
            t_cpu=t_cpu,
            q0=q0,
            q1=q1,
            q2=q2,
            x=x,
            y=y,
            z=z,
            vx=vx,
            vy=vy,
            vz=vz,
            hx=hx,
            hy=hy,
            hz=hz,
            fx=fx,
            fy=fy,
            fz=0.0,
            fbx=fbx,
            fby=fby,
            fbz=fbz,
            tau_cmd0=c0,
            tau_cmd1=c1,
            tau_cmd2=c2,
            tau0=a0,
            tau1=a1,
            tau2=a2,
            saturated=float(sat),
            penetration=pen,
            element=float(element),
            xeq_x=qx,
            xeq_y=qy,
            intent=float(intent),
            phase=float(phase),
        )
        self.recorder.append(row)
        if assist is not None:
            assist.observe(row)
        st.t_cpu, st.q, st.hx, st.hy, st.hz = t_cpu, (q0, q1, q2), hx, hy, hz
        st.fx, st.fy, st.fbx, st.fby, st.fbz = fx, fy, fbx, fby, fbz
        st.f = math.sqrt(fx * fx + fy * fy)
        st.penetration, st.element, st.xeq_x, st.xeq_y = pen, element, qx, qy
        st.intent, st.phase, st.saturated = intent, phase, sat
        self._k += 1
        st.steps = self._k
        st.done = flow is not None and flow.done
