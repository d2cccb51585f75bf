"""Python side of the compiled step: pack the reference objects into the kernel's arrays and run a trial.

`FastLoop` is built from the SAME objects as device/loop.py ServoLoop (a SimulatedOmni, the task's
constraint, its flow, the workspace) plus a `HandPlan` — the per-sample hand as arrays and the
CorrectingHand law's constants — and produces the same samples (tests/unit/test_fast_step.py, to 1e-9).
It reads the objects' settings once at construction (some are private attributes of device/ classes: this
package is their compiled twin) and copies what the kernel mutates (the polyline index, the FOAW state).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from device.constraints import GuidanceConstraint, RegionalConstraint
from device.contract import CHUNK_SAMPLES, COL, T
from device.fast import kernel as K
from device.fast.assisted import run_rows
from device.fast.policy import policy_settings
from device.foaw import FOAW
from device.task_flow import PathFlow, TargetFlow


@lru_cache(maxsize=1)
def _chain() -> tuple[np.ndarray, np.ndarray]:
    from device.fast.kinematics import chain_params
    from device.omni import load_model

    return chain_params(load_model())


@dataclass
class HandPlan:
    """The hand input as arrays (device/virtual/motion.py CorrectingHand over a precomputed plan).

    hand = plan + correction + tremor; the correction integrates the tip error where `push` is true
    (effort-limited, Eq. of CorrectingHand) and leaks away elsewhere.  A plan with no push and zero tremor
    is a replayed hand (hand = plan exactly).

    Parameters
    ----------
    px, py : numpy.ndarray
        Planned hand per sample (m).
    push : numpy.ndarray
        Per sample: True/1 pushing, False/0 neither (the correction leaks), 2 frozen (kept); stored as int8.
    intent : numpy.ndarray
        int per sample (+1 / −1 / 0).
    tremor : numpy.ndarray
        Shape (n, 2), tremor per sample (m).
    correction_tau : float, optional
        Correction time constant (s); default 1.
    push_force : float, optional
        Push force limit (N); default 0.
    effort_stiffness : float, optional
        Effort stiffness (N/m); default inf.
    leak_tau : float, optional
        Leak time constant of the correction outside pushes (s); default 0.25.
    escalation : float, optional
        Escalation time constant (s); default inf.
    yield_gain : float, optional
        Yield gain per sample (m/N); default T / (0.1 s · 400 N/m).
    """

    px: np.ndarray
    py: np.ndarray
    push: np.ndarray  # int8 per sample: 1 pushing, 0 leaking, 2 frozen
    intent: np.ndarray  # int per sample (+1 / −1 / 0)
    tremor: np.ndarray  # (n, 2) m
    correction_tau: float = 1.0
    push_force: float = 0.0
    effort_stiffness: float = math.inf
    leak_tau: float = 0.25
    escalation: float = math.inf
    yield_gain: float = T / (0.1 * 400.0)  # CorrectingHand: T / (TAU_YIELD · K_YIELD)

    @classmethod
    def replay(cls, hx, hy, intent=None) -> HandPlan:
        """Make a replayed hand (no push, no tremor: hand = plan exactly).

        Parameters
        ----------
        hx, hy : array_like
            Hand per sample (m).
        intent : array_like, optional
            int per sample; default 0.

        Returns
        -------
        HandPlan
        """
        hx, hy = np.asarray(hx, dtype=float), np.asarray(hy, dtype=float)
        it = np.zeros(len(hx), dtype=np.int64) if intent is None else np.asarray(intent, dtype=np.int64)
        return cls(hx, hy, np.zeros(len(hx), dtype=np.int8), it, np.zeros((len(hx), 2)))

    @classmethod
    def from_path_subject(cls, subject) -> HandPlan:
        """Make the plan of a device/virtual/path_subject.py PathSubject: its plan table and detour flags.

        Parameters
        ----------
        subject : PathSubject
            The subject (push = detour, intent ±1).

        Returns
        -------
        HandPlan
        """
        push = np.asarray(subject.in_detour, dtype=np.bool_)
        return cls.from_correcting_hand(
            subject, subject.plan[:, 0], subject.plan[:, 1], push, intent=np.where(push, 1, -1)
        )

    @classmethod
    def from_correcting_hand(cls, hand, px, py, push, *, intent) -> HandPlan:
        """Make a plan from a subject's plan arrays plus the law's constants of its CorrectingHand instance.

        Parameters
        ----------
        hand : CorrectingHand
            The subject (its gains and tremor are read).
        px, py : array_like
            Planned hand per sample (m).
        push : array_like
            Per sample: 1 pushing, 0 leaking, 2 frozen.
        intent : array_like
            int per sample.

        Returns
        -------
        HandPlan
        """
        return cls(
            np.asarray(px, dtype=float),
            np.asarray(py, dtype=float),
            np.asarray(push, dtype=np.int8),
            np.asarray(intent, dtype=np.int64),
            hand.tremor_xy,
            correction_tau=T / hand._gain,
            push_force=hand._fmax,
            effort_stiffness=hand._keff,
            leak_tau=T / (1.0 - hand._leak) if hand._leak < 1.0 else math.inf,
            escalation=T / hand._esc if hand._esc > 0 else math.inf,
            yield_gain=hand._yield,
        )


class FastLoop:
    """The compiled servo loop over one trial: run() → samples (N, N_CHANNELS), same as ServoLoop's.

    Parameters
    ----------
    device : SimulatedOmni
        Its state, encoder resolution and hand coupling are read.
    constraint : GuidanceConstraint or RegionalConstraint
        Matching the flow.
    flow : PathFlow or TargetFlow
        The task flow (its current phase is read).
    hand : HandPlan
        The hand input.
    workspace : Workspace
        Box (m), plane and torque limits (N·m).
    velocity : FOAW, optional
        Velocity estimator (Eq. 2.13) whose state is copied; default `FOAW()`.
    boundary_stiffness : float, optional
        K_B (N/m); default device.loop.BOUNDARY_STIFFNESS.

    Raises
    ------
    ValueError
        If the device's model differs from device/omni.urdf's.
    TypeError
        For a flow/constraint pair other than PathFlow + GuidanceConstraint or TargetFlow + RegionalConstraint.
    """

    def __init__(
        self,
        device,
        constraint,
        flow,
        hand: HandPlan,
        workspace,
        velocity: FOAW | None = None,
        boundary_stiffness: float | None = None,
    ):
        from device.loop import BOUNDARY_STIFFNESS

        P, TIP = _chain()
        if not np.allclose(P[:, 28], device.model.armature, rtol=0, atol=0):
            raise ValueError("device: its model differs from device/omni.urdf's (the kernel's chain)")
        self.P, self.TIP = P, TIP
        cfg = np.zeros(K.N_CFG)
        ws = workspace
        cfg[K.C_DT] = T
        cfg[K.C_KB] = BOUNDARY_STIFFNESS if boundary_stiffness is None else boundary_stiffness
        cfg[K.C_X0 : K.C_Z1 + 1] = (ws.x_min, ws.x_max, ws.y_min, ws.y_max, ws.z_min, ws.z_max)
        cfg[K.C_ZP] = ws.z_plane
        cfg[K.C_TM : K.C_TM + 3] = ws.tau_max
        cfg[K.C_HK], cfg[K.C_HD] = device.hand_coupling.K, device.hand_coupling.D
        cfg[K.C_RES] = device.res
        from device.omni import CALIBRATION_Q

        cfg[K.C_CAL : K.C_CAL + 3] = CALIBRATION_Q
        fs = np.zeros(K.N_FS)
        is_ = np.zeros(K.N_IS, dtype=np.int64)
        fs[K.F_Q : K.F_Q + 3] = device.q
        fs[K.F_V : K.F_V + 3] = device.v
        is_[K.I_FRESH] = 1
        is_[K.I_ELEMENT] = is_[K.I_ACTIVE] = -1
        dummy2 = np.zeros((1, 2))
        self.geo = np.zeros((1, 5))
        self.walls = np.zeros((0, 4))
        self.ends, self.obstacles, self.centre, self.targets = dummy2, np.zeros((0, 2)), np.zeros(2), dummy2
        self.order = np.zeros(1, dtype=np.int64)
        if isinstance(flow, PathFlow) and isinstance(constraint, GuidanceConstraint):
            cfg[K.C_KIND] = K.KIND_PATH
            cfg[K.C_R], cfg[K.C_K], cfg[K.C_D] = constraint.r, constraint.K, constraint.D
            self.geo = constraint.path._geo.copy()
            fs[K.F_QX], fs[K.F_QY] = constraint._q
            self.ends = np.array(flow.ends, dtype=float)
            self.obstacles = np.array(flow._obstacles, dtype=float).reshape(-1, 2)
            cfg[K.C_TOL2], cfg[K.C_END2], cfg[K.C_REACH2] = flow._tol2, flow._end_tol2, flow._reach2
            is_[K.I_PHASE], is_[K.I_ENFORCE] = flow.phase, int(flow.enforce)
            is_[K.I_START_END] = -1 if flow.start_end is None else flow.start_end
        elif isinstance(flow, TargetFlow) and isinstance(constraint, RegionalConstraint):
            cfg[K.C_KIND] = K.KIND_TARGET
            cfg[K.C_K], cfg[K.C_D] = constraint.K, constraint.D
            self.walls = np.array([(w.px, w.py, w.nx, w.ny) for w in constraint.walls], dtype=float).reshape(-1, 4)
            self.centre = np.array(flow.centre, dtype=float)
            self.targets = np.array(flow.targets, dtype=float)
            self.order = np.array(flow.order, dtype=np.int64)
            cfg[K.C_TOL2], cfg[K.C_HOLD2], cfg[K.C_HOLDT] = flow._tol2, flow._hold_tol2, flow.hold_time
            is_[K.I_PHASE], is_[K.I_ENFORCE] = flow.phase, int(flow.enforce)
            is_[K.I_TI], is_[K.I_ACTIVE], is_[K.I_ELEMENT] = flow._i, flow.active_target, flow.element
        else:
            raise TypeError(
                "flow/constraint: a PathFlow with a GuidanceConstraint or a TargetFlow with a RegionalConstraint"
            )
        h = hand
        cfg[K.C_GAIN] = T / h.correction_tau
        cfg[K.C_YIELD] = h.yield_gain
        cfg[K.C_LEAK] = 1.0 - T / h.leak_tau
        cfg[K.C_FMAX], cfg[K.C_KEFF], cfg[K.C_ESC] = h.push_force, h.effort_stiffness, T / h.escalation
        self.cfg, self.fs, self.is_ = cfg, fs, is_
        self.hand = h
        self._h = (
            np.ascontiguousarray(h.px, dtype=float),
            np.ascontiguousarray(h.py, dtype=float),
            np.ascontiguousarray(h.push, dtype=np.int8),
            np.ascontiguousarray(h.intent, dtype=np.int64),
            np.ascontiguousarray(h.tremor[:, 0]),
            np.ascontiguousarray(h.tremor[:, 1]),
        )
        v = velocity or FOAW()
        self.buf, self.st, self.par = v._buf.copy(), v._st.copy(), v._par.copy()
        self.work = np.zeros((24, 12))
        self.ev = np.zeros(K.N_EV)  # no stop conditions (device/virtual/target_compiled.py sets them)
        self.hard = np.zeros(1, dtype=np.int8)  # no policy (cfg[C_POLICY] = P_OFF) until `use_policy`
        self.scale_out = np.ones(0)
        self.wall_time = 0.0

    def use_policy(self, policy) -> None:
        """Apply an adaptation policy in the kernel from the next sample on (device/fast/policy.py).

        Parameters
        ----------
        policy : NoAdaptation or YieldPolicy or ModulatePolicy
            Its settings and yield's current scale are read; (decision, p) start at (0, 0).

        Raises
        ------
        TypeError
            For any other policy class.
        """
        packed = policy_settings(policy)
        if packed is None:
            raise TypeError(f"policy: the kernel knows NoAdaptation, YieldPolicy and ModulatePolicy, got {policy!r}")
        kind, floor, down, up, s, self.hard = packed
        self.cfg[K.C_POLICY], self.cfg[K.C_FLOOR], self.cfg[K.C_DOWN], self.cfg[K.C_UP] = kind, floor, down, up
        self.fs[K.F_S], self.fs[K.F_DEC], self.fs[K.F_P] = s, 0.0, 0.0

    @property
    def done(self) -> bool:
        """bool: True once the task flow is done."""
        return bool(self.is_[K.I_DONE])

    @property
    def steps(self) -> int:
        """int: Samples run so far."""
        return int(self.is_[K.I_K])

    def run_chunk(self, out: np.ndarray) -> int:
        """Run up to len(out) samples into out (rows); t_cpu is the chunk's wall time spread evenly.

        Parameters
        ----------
        out : numpy.ndarray
            Shape (n, N_CHANNELS), float64.

        Returns
        -------
        int
            Samples run (fewer when the flow is done; 0 if already done).
        """
        if self.done:
            return 0
        if len(self.scale_out) < len(out):
            self.scale_out = np.ones(len(out))
        w0 = time.perf_counter()
        n = K.run_chunk(
            len(out),
            self.fs,
            self.is_,
            self.cfg,
            self.P,
            self.TIP,
            self.geo,
            self.walls,
            self.ends,
            self.obstacles,
            self.centre,
            self.targets,
            self.order,
            *self._h,
            self.buf,
            self.st,
            self.par,
            self.work,
            self.ev,
            self.hard,
            self.scale_out,
            out,
        )
        w1 = time.perf_counter()
        # t_cpu: the kernel has no clock; the chunk's wall time is spread evenly over its samples
        out[:n, COL["t_cpu"]] = self.wall_time + (w1 - w0) * np.arange(n) / max(n, 1)
        self.wall_time += w1 - w0
        return n

    def run(self, max_steps: int, chunk: int = 40 * CHUNK_SAMPLES, assist=None) -> np.ndarray:
        """Run until the flow is done or max_steps samples.

        Parameters
        ----------
        max_steps : int
            Most samples.
        chunk : int, optional
            Samples per kernel call; default 40 · CHUNK_SAMPLES.
        assist : CompiledAssist, optional
            Adaptive assist (device/fast/assisted.py): its policy in the kernel, its recogniser fed each row.

        Returns
        -------
        numpy.ndarray
            All samples, shape (N, N_CHANNELS).
        """
        return run_rows(self, self.run_chunk, max_steps, chunk, assist=assist)
