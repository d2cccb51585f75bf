"""The target-reaching virtual subject on the compiled step: its reactions in Python, its samples compiled.

device/virtual/target_subject.py TargetSubject reacts to events — a phase change of the flow, the wall
felt, the tip on the target centre, one of its own timers — and between two events its plan is a pure
function of time (a queue of minimum-jerk movements, plus the hold jitter while holding), its push mode and
its intent are constant.  `ReactiveTargetLoop` runs the kernel (device/fast/kernel.py `run_chunk`) with stop
conditions that are a superset of the subject's own tests (`kernel._event`).  At each stop it calls the
subject's own `_plan` at that sample — the same code the reference loop calls every sample — then fills the
plan arrays from the subject's movement queue up to a horizon (`fill_plan`, compiled) and resumes.  The
samples equal the reference loop's (tests/unit/test_fast_target.py, to 1e-9); Python runs a few dozen
times per trial instead of once per sample.  Hand-written: no library drives a reactive state machine
from a compiled loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from device.contract import CHUNK_SAMPLES, FS, T
from device.fast import kernel as K
from device.fast.assisted import run_rows
from device.fast.runner import FastLoop, HandPlan
from device.loop_state import LoopState
from device.virtual.target_subject import AIM_TOL, TargetSubject

HORIZON = 8192  # samples of plan filled per stop (a stop is forced at the horizon, then refilled)
AIM_SLACK = 1.0 + 1e-6  # the kernel's aim test is a little wider than the subject's (a superset)


@njit(cache=True)
def fill_plan(moves, pos_x, pos_y, k0, k1, dt, holding, jx, jy, j0x, j0y, px, py):
    """Planned hand at samples k0 … k1−1 into px, py: MinJerkPlan._current (+ hold jitter, TargetSubject._plan).

    Parameters
    ----------
    moves : numpy.ndarray
        Shape (m, 6): queued movements (t0, duration, x0, y0, x1, y1) (s, m), device/virtual/min_jerk_plan.py.
    pos_x, pos_y : float
        The plan's point when the queue is empty (m).
    k0, k1 : int
        Sample range.
    dt : float
        Sample period (s).
    holding : bool
        Add the hold jitter jx[k] − j0x, jy[k] − j0y (m).
    jx, jy : numpy.ndarray
        Hold jitter per sample (m).
    j0x, j0y : float
        Jitter at the start of the hold (m).
    px, py : numpy.ndarray
        Written in place (m).
    """
    m = moves.shape[0]
    i = 0
    nj = jx.shape[0]
    for k in range(k0, k1):
        t = k * dt
        while i < m - 1 and t >= moves[i + 1, 0]:
            i += 1
        if m == 0:
            x, y = pos_x, pos_y
        else:
            tau = (t - moves[i, 0]) / moves[i, 1]
            if tau <= 0.0:
                s = 0.0
            elif tau >= 1.0:
                s = 1.0
            else:  # device/virtual/motion.py min_jerk, the same operations in the same order
                t3 = tau * tau * tau
                s = t3 * (10.0 + tau * (-15.0 + 6.0 * tau))
            x0, y0 = moves[i, 2], moves[i, 3]
            x, y = x0 + (moves[i, 4] - x0) * s, y0 + (moves[i, 5] - y0) * s
        if holding:
            kj = k if k < nj else nj - 1
            x += jx[kj] - j0x
            y += jy[kj] - j0y
        px[k], py[k] = x, y


class _FlowView:
    """What TargetSubject reads of its flow (phase, element), set from the kernel's state at each stop."""

    __slots__ = ("phase", "element")

    def __init__(self, phase: int, element: int):
        self.phase, self.element = phase, element


class ReactiveTargetLoop:
    """A target-reaching trial of a TargetSubject on the compiled step (see the module docstring).

    Parameters
    ----------
    device : SimulatedOmni
        The device (its state is read once).
    constraint : RegionalConstraint
        The task's walls.
    flow : TargetFlow
        The task flow (its state is read once; the subject then reads a view of the kernel's flow).
    subject : TargetSubject
        The hand input; its `flow` is replaced by that view.
    workspace : Workspace
        Box, plane and torque limits.
    """

    def __init__(self, device, constraint, flow, subject: TargetSubject, workspace):
        n = len(subject.jitter)
        plan = HandPlan.from_correcting_hand(
            subject, np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int8), intent=np.full(n, subject.intent)
        )
        self.loop = FastLoop(device, constraint, flow, plan, workspace)
        self.subject = subject
        self.view = _FlowView(int(flow.phase), int(flow.element))
        subject.flow = self.view
        self._px, self._py, self._mode, self._intent = self.loop._h[:4]
        self._jx, self._jy = np.ascontiguousarray(subject.jitter[:, 0]), np.ascontiguousarray(subject.jitter[:, 1])
        self._state = LoopState()
        self.reactions = 0
        ev = self.loop.ev
        ev[K.E_ON], ev[K.E_HORIZON], ev[K.E_TIMER] = 1.0, 0.0, math.inf  # stop at once: the first reaction

    def _react(self) -> None:
        """The subject's `_plan` at the stopped sample, then the plan and the stop conditions up to the horizon."""
        loop, s = self.loop, self.subject
        fs, is_, ev = loop.fs, loop.is_, loop.ev
        k = loop.steps
        t = k * T
        self.view.phase, self.view.element = int(is_[K.I_PHASE]), int(is_[K.I_ELEMENT])
        st = self._state
        st.t, st.x, st.y, st.fx, st.fy = t, float(fs[K.F_EVX]), float(fs[K.F_EVY]), float(fs[K.F_FX]), float(fs[K.F_FY])
        s._plan(k, t, st)
        timer = min(
            s._slip_at, s._drift_at, s._wait_at, s._pause_start, s._resume_at, s._abort_t, s._retry_at, s._push_at
        )
        k1 = min(k + HORIZON, len(self._px))
        if timer < k1 * T:  # the kernel stops at the timer anyway: fill the plan only that far (+2 samples)
            k1 = max(k + 1, min(k1, int(timer * FS) + 2))
        moves = np.array(s._moves, dtype=float).reshape(-1, 6)
        j0x, j0y = s._j0
        fill_plan(moves, s._pos[0], s._pos[1], k, k1, T, s._holding, self._jx, self._jy, j0x, j0y, self._px, self._py)
        self._mode[k:k1] = 1 if s.pushing else (2 if s.frozen else 0)
        self._intent[k:k1] = s.intent
        ev[K.E_SKIP], ev[K.E_HORIZON] = 1.0, float(k1)
        ev[K.E_PH], ev[K.E_EL] = float(s._key[0]), float(s._key[1])
        ev[K.E_FORCE] = float(s._reflex or s._drift_watch or s._waiting_contact)
        aim = s.pushing and not s._settled
        ev[K.E_AIM] = float(aim)
        if aim:
            ev[K.E_AX], ev[K.E_AY] = s.targets[s._key[1]]
            ev[K.E_TOL2] = (AIM_TOL * AIM_SLACK) ** 2
        ev[K.E_TIMER] = timer
        is_[K.I_EVENT] = 0
        self.reactions += 1

    def _advance(self, out: np.ndarray) -> int:
        """One kernel call into `out` (rows), after the subject's reaction when one is due."""
        loop = self.loop
        if loop.is_[K.I_EVENT] or loop.ev[K.E_HORIZON] <= loop.steps:
            self._react()
        return loop.run_chunk(out)

    def run(self, max_steps: int, chunk: int = 40 * CHUNK_SAMPLES, assist=None) -> np.ndarray:
        """Run until the flow is done or max_steps samples.

        Parameters
        ----------
        max_steps : int
            Most samples.
        chunk : int, optional
            Most samples per kernel call; default 40 · CHUNK_SAMPLES.
        assist : CompiledAssist, optional
            Adaptive assist (device/fast/assisted.py): its policy in the kernel, its recogniser fed each row;
            its stops are the kernel calls' lengths and I_WATCH, apart from the subject's events.

        Returns
        -------
        numpy.ndarray
            All samples, shape (N, N_CHANNELS), as device/loop.py ServoLoop records them.
        """
        return run_rows(self.loop, self._advance, max_steps, chunk, assist=assist)
