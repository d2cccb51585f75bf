"""The servo loop: one step function (thesis Fig. 2.4 control scheme) and two runners.

step():  read encoders → FK (tip, J) → FOAW velocity (Eq. 2.13) → hand input → task flow →
closest point + constraint force (Eq. 2.16–2.19) → workspace boundary spring → τ = J^T F (Eq. 2.24) →
saturation (whole vector scaled, direction kept) → integrate the dynamics (device.advance) → one sample.
Python floats only on this path (no tiny numpy arrays); the recorder writes into a preallocated chunk.

Safety decisions (docs/method.md §2):
* the boundary spring  fb = −K_B·(excess beyond the box) per axis (K_B = 2000 N/m) is computed here,
  commanded through the motors with the constraint force (so it is saturated too) and recorded apart
  (fbx, fby, fbz), never in f;
* the hand input is clamped to the workspace box (device/hand.py); a NaN/inf hand releases the hand and,
  like a NaN/inf tip or force, zeroes the commanded force for that sample.

Runners: `run_fast` (no waiting; virtual subjects) and `RealTimeRunner` (own thread; 1 kHz against
time.perf_counter; when late it runs the due steps back to back, so simulated time stays locked to real
time; counts deadline misses; lag p99/max; real-time block m, q by device/realtime.py, Eq. 2.25–2.29).
The runner thread asks for SCHED_FIFO when the OS permits (see RealTimeRunner) and, while it runs, lowers
the interpreter's GIL switch interval to 0.5 ms so a busy thread hands the GIL over quickly (restored by
stop(): no process-wide change outlives the runner).  `on_step(runner)` is the runner's one extension
hook, called from the servo thread after each sample is booked (e.g. to publish state); returning True
stops the loop.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from device.contract import T
from device.foaw import FOAW
from device.realtime import RealTimeFit
from device.recorder import Recorder
from device.workspace import Workspace

T_SERVO = T  # s (device/contract.py)
BOUNDARY_STIFFNESS = 2000.0  # N/m, workspace boundary spring (ASSUMED; ≈ the Omni's max stiffness)
HAND_LIMIT = 1.0  # m: |hand| beyond this (or NaN/inf) is not a hand position: released


class LoopState:
    """The latest sample, readable by hand inputs (virtual subjects), the task view and the demo."""

    __slots__ = (
        "t",
        "t_cpu",
        "q",
        "x",
        "y",
        "z",
        "vx",
        "vy",
        "vz",
        "hx",
        "hy",
        "hz",
        "fx",
        "fy",
        "fbx",
        "fby",
        "fbz",
        "f",
        "penetration",
        "element",
        "xeq_x",
        "xeq_y",
        "intent",
        "phase",
        "saturated",
        "steps",
        "lag",
        "done",
    )

    def __init__(self) -> None:
        self.t = self.t_cpu = self.lag = 0.0
        self.q = (0.0, 0.0, 0.0)
        self.x = self.y = self.z = self.vx = self.vy = self.vz = 0.0
        self.hx = self.hy = self.hz = 0.0
        self.fx = self.fy = self.fbx = self.fby = self.fbz = self.f = self.penetration = 0.0
        self.xeq_x = self.xeq_y = 0.0
        self.element = -1
        self.intent = 0
        self.phase = 0
        self.saturated = 0
        self.steps = 0
        self.done = False

    def as_dict(self) -> dict:
        """Return the sample as a plain dict.

        Returns
        -------
        dict
            One entry per slot (t, t_cpu in s; positions in m; velocities in m/s; forces in N; ...).
        """
        return {k: getattr(self, k) for k in self.__slots__}


class HandInput(Protocol):
    """A source of the hand position (a virtual subject, a fixed hand, a recorded path)."""

    def hand(self, t: float, state: LoopState) -> tuple[float, float, int]:
        """Return the hand position and the intent label at simulated time `t`.

        Parameters
        ----------
        t : float
            Simulated time (s).
        state : LoopState
            The latest sample.

        Returns
        -------
        tuple of (float, float, int)
            (hx, hy, intent): hand position (m); intent +1 intentional / −1 unintentional / 0 unknown.
        """


class TaskFlow(Protocol):
    """The task's phase machine as the servo loop sees it (device/tasks.py).

    Attributes
    ----------
    phase : int
        Current task phase.
    element : int
        Index of the active constraint element (−1: none).
    enforce : bool
        Whether the constraint force is applied in this phase.
    done : bool
        True once the task has finished.
    """

    phase: int
    element: int
    enforce: bool
    done: bool

    def update(self, t: float, x: float, y: float) -> None:
        """Advance the phase machine with the tip position.

        Parameters
        ----------
        t : float
            Simulated time (s).
        x, y : float
            Tip position (m).
        """
        ...


class FixedHand:
    """A hand held at one point (tests, benches).

    Parameters
    ----------
    x, y : float
        Hand position (m).
    intent : int, optional
        Intent label: +1 intentional, −1 unintentional, 0 unknown (default).
    """

    def __init__(self, x: float, y: float, intent: int = 0):
        self.x, self.y, self.intent = x, y, intent

    def hand(self, t: float, state: LoopState) -> tuple[float, float, int]:
        """Return the fixed hand position.

        Parameters
        ----------
        t : float
            Simulated time (s); unused.
        state : LoopState
            The latest sample; unused.

        Returns
        -------
        tuple of (float, float, int)
            (x, y, intent): position (m) and intent label.
        """
        return self.x, self.y, self.intent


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

    def reset_clock(self) -> None:
        """Restart simulated time at 0 (the next step is sample 0) and re-seed the velocity filter.

        The loop state is replaced by a fresh `LoopState`.
        """
        self._k = 0
        self.t0_cpu = None
        self._fresh = True
        self.state = LoopState()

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

        phase = flow.phase if flow is not None else 0
        t_cpu = now - self.t0_cpu
        self.recorder.append(
            (
                t,
                t_cpu,
                q0,
                q1,
                q2,
                x,
                y,
                z,
                vx,
                vy,
                vz,
                hx,
                hy,
                hz,
                fx,
                fy,
                0.0,
                fbx,
                fby,
                fbz,
                c0,
                c1,
                c2,
                a0,
                a1,
                a2,
                float(sat),
                pen,
                float(element),
                qx,
                qy,
                float(intent),
                float(phase),
            )
        )
        st.t_cpu, st.q, st.hx, st.hy, st.hz = t_cpu, (q0, q1, q2), hx, hy, hz
        st.fx, st.fy, st.fbx, st.fby, st.fbz = fx, fy, fbx, fby, fbz
        st.f = math.sqrt(fx * fx + fy * fy)
        st.penetration, st.element, st.xeq_x, st.xeq_y = pen, element, qx, qy
        st.intent, st.phase, st.saturated = intent, phase, sat
        self._k += 1
        st.steps = self._k
        st.done = flow is not None and flow.done


def request_fifo(priority: int) -> bool:
    """Ask for SCHED_FIFO at `priority` for the calling thread when the OS allows it.

    Parameters
    ----------
    priority : int
        Real-time priority (Linux: 1–99; needs root or CAP_SYS_NICE).

    Returns
    -------
    bool
        True when the scheduler was changed, False otherwise (not Linux, not permitted, bad value).
    """
    if not hasattr(os, "sched_setscheduler"):  # not Linux: no such scheduler call
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        return True
    except (OSError, ValueError):
        return False


def run_fast(
    loop: ServoLoop,
    n_steps: int | None = None,
    until: Callable[[LoopState], bool] | None = None,
    max_steps: int = 10_000_000,
) -> int:
    """Step without waiting, `n_steps` times or until `until(state)` (checked after each step).

    Parameters
    ----------
    loop : ServoLoop
        The loop to step.
    n_steps : int, optional
        Number of steps; if None, step until `until` or `max_steps`.
    until : callable, optional
        `until(state) -> bool`, checked after each step; True stops.
    max_steps : int, optional
        Upper bound on steps when `n_steps` is None (default 10 000 000).

    Returns
    -------
    int
        Number of steps run.

    Raises
    ------
    ValueError
        If neither `n_steps` nor `until` is given.
    """
    if n_steps is None and until is None:
        raise ValueError("n_steps or until: give at least one")
    limit = max_steps if n_steps is None else int(n_steps)
    step = loop.step
    done = 0
    if until is None:
        for _ in range(limit):
            step()
        return limit
    while done < limit:
        step()
        done += 1
        if until(loop.state):
            break
    return done


class RealTimeRunner:
    """Runs `loop.step` at 1 kHz against time.perf_counter in its own (daemon) thread.

    Step k is due at t0 + k·dt.  The thread sleeps until the next step is due; if it wakes late it runs every
    due step back to back (catch-up), so simulated time never drifts from real time.  lag_k = (start of
    step k) − (its due time); a deadline miss is a step that starts more than one period late.
    Figures cover the whole run at O(1) cost per sample (nothing big to copy while the loop runs): the
    real-time block by device/realtime.py RealTimeFit (incremental Eq. 2.28), lag max exactly and lag p99
    from a histogram of LAG_BIN = 10 µs bins (reported as the upper edge of the p99 bin).
    `lock` is held around each step so other threads can change the hand input/constraint consistently.
    `on_step(runner) -> bool`, if given, runs in the servo thread after every booked sample, with `lock`
    held (it may read `figures_unlocked()`); True stops the loop.

    Parameters
    ----------
    loop : ServoLoop
        The loop to run; its `dt` (s) is the period.
    lock : threading.Lock, optional
        Lock held around each step; a new one by default.
    switch_interval : float or None, optional
        GIL switch interval (s) while running, default 5e-4; None leaves it unchanged.
    rt_priority : int or None, optional
        SCHED_FIFO priority to ask for (default 10); None: do not ask.
    on_step : callable, optional
        `on_step(runner) -> bool`, called after each booked sample; True stops the loop.
    """

    LAG_BIN = 1e-5
    LAG_BINS = 5000  # 0 … 50 ms; later lags fall in the last bin (lag_max stays exact)

    def __init__(
        self,
        loop: ServoLoop,
        lock: threading.Lock | None = None,
        switch_interval: float | None = 5e-4,
        rt_priority: int | None = 10,
        on_step: Callable[[RealTimeRunner], bool] | None = None,
    ):
        self.loop = loop
        self.on_step = on_step
        self.dt = loop.dt
        self.lock = lock or threading.Lock()
        self.switch_interval = switch_interval
        self.rt_priority = rt_priority
        self.rt_scheduled = False
        self.fit = RealTimeFit(self.dt)
        self.lag_hist = np.zeros(self.LAG_BINS, dtype=np.int64)
        self.lag_max = 0.0
        self.lag_max_t = 0.0  # simulated time of the worst lag (s)
        self.n = 0
        self.misses = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.error: BaseException | None = None
        self._saved_switch: float | None = None  # the interpreter's switch interval before start()

    @property
    def running(self) -> bool:
        """bool: True while the servo thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Start the servo thread (no-op when already running).

        Lowers the GIL switch interval, warms up the device and constraint kernels, then starts the clock.
        """
        if self.running:
            return
        if self.switch_interval is not None and sys.getswitchinterval() > self.switch_interval:
            self._saved_switch = sys.getswitchinterval()
            sys.setswitchinterval(self.switch_interval)  # GIL hand-over ≤ 0.5 ms while the loop runs
        # first calls load compiled (numba) kernels, which takes milliseconds: warm up before the clock runs
        x, y, _ = self.loop.device.read_tip()
        self.loop.constraint.force(x, y, 0.0, 0.0)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="aclab-servo", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop the loop, wait for the thread, restore the interpreter's switch interval.

        Parameters
        ----------
        timeout : float, optional
            Longest wait for the thread (s); default 2.
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
        self._thread = None
        if self._saved_switch is not None:
            sys.setswitchinterval(self._saved_switch)
            self._saved_switch = None

    def join(self, timeout: float | None = None) -> None:
        """Wait until the loop stops by itself (on_step returned True, or the loop failed).

        Parameters
        ----------
        timeout : float or None, optional
            Longest wait (s); None waits forever.
        """
        thread = self._thread
        if thread is not None:
            thread.join(timeout)

    def _try_realtime_priority(self) -> None:
        """SCHED_FIFO for this thread when the OS allows it (see request_fifo); else unchanged.

        The thread sleeps ~98 % of each period, and Linux RT throttling (95 %) bounds a runaway catch-up."""
        self.rt_scheduled = self.rt_priority is not None and request_fifo(self.rt_priority)

    def _account(self, t_sim: float, t_cpu: float, lag: float) -> None:
        """Book one sample into the real-time fit, the lag histogram, lag max and the miss count."""
        self.fit.add(t_sim, t_cpu)
        b = int(lag / self.LAG_BIN)
        self.lag_hist[b if b < self.LAG_BINS - 1 else self.LAG_BINS - 1] += 1
        if lag > self.lag_max:
            self.lag_max, self.lag_max_t = lag, t_sim
        if lag > self.dt:
            self.misses += 1
        self.n += 1

    def _run(self) -> None:
        self._try_realtime_priority()
        loop, dt, lock, account, on_step = self.loop, self.dt, self.lock, self._account, self.on_step
        perf, sleep = time.perf_counter, time.sleep
        t0 = perf()
        k = 0
        try:
            while not self._stop.is_set():
                due = t0 + k * dt
                now = perf()
                if now < due:
                    sleep(due - now)
                    continue
                with lock:
                    loop.step()
                    st = loop.state
                    st.lag = now - due
                    account(st.t, st.t_cpu, now - due)
                    if on_step is not None and on_step(self):
                        break
                k += 1
        except BaseException as exc:  # surfaced by figures()/the demo instead of dying silently
            self.error = exc

    def figures(self) -> dict:
        """Return the real-time block since start (Eq. 2.25–2.29), taking `lock`.

        Returns
        -------
        dict
            samples, misses; m (dimensionless) and q (s) of t_real = m·t_sim + q; dt_real = m·dt (s);
            lag_p99, lag_max, lag_max_t (s); rt_scheduled; error (repr or None). m, q, dt_real and the
            lags are None before two samples.
        """
        with self.lock:
            return self.figures_unlocked()

    def figures_unlocked(self) -> dict:
        """Return `figures()` for code already holding `lock` (e.g. an on_step hook in the servo thread).

        Returns
        -------
        dict
            As `figures()`.
        """
        n, m = self.n, self.fit.m
        out = {
            "samples": n,
            "misses": self.misses,
            "m": None,
            "q": None,
            "dt_real": None,
            "lag_p99": None,
            "lag_max": None,
            "lag_max_t": self.lag_max_t,
            "rt_scheduled": self.rt_scheduled,
            "error": repr(self.error) if self.error else None,
        }
        if n >= 2 and math.isfinite(m):
            b = int(np.searchsorted(np.cumsum(self.lag_hist), 0.99 * n))
            out.update(
                m=m,
                q=self.fit.q,
                dt_real=m * self.dt,
                lag_p99=min((b + 1) * self.LAG_BIN, self.lag_max),
                lag_max=self.lag_max,
            )
        return out
