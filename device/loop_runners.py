"""Runners for the servo loop (device/loop.py ServoLoop): `run_fast` and `RealTimeRunner`.

`run_fast` steps with no waiting (virtual subjects).  `RealTimeRunner` (own thread; 1 kHz against
time.perf_counter; when late it runs the due steps back to back, so simulated time stays locked to real
time; counts deadline misses; lag p99/max; the servo step's own duration p50/p99/max; real-time block m, q
by device/realtime.py, Eq. 2.25–2.29).
The runner thread asks for SCHED_FIFO when the OS permits (`request_fifo`) and, while it runs, lowers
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
from typing import TYPE_CHECKING

import numpy as np

from device.loop_state import LoopState
from device.realtime import RealTimeFit

if TYPE_CHECKING:  # annotations only: the loop (numba) is the caller's import
    from device.loop import ServoLoop

SERVO_RT_PRIORITY = 10  # SCHED_FIFO priority of the servo thread (the chunk writer runs below it)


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


def _upper_quantile(hist: np.ndarray, q: float, width: float, maximum: float) -> float:
    """The upper edge of the histogram bin holding the q-quantile (bins of `width` s from 0), at most `maximum`."""
    b = int(np.searchsorted(np.cumsum(hist), q * int(hist.sum())))
    return min((b + 1) * width, maximum)


class RealTimeRunner:
    """Runs `loop.step` at 1 kHz against time.perf_counter in its own (daemon) thread.

    Step k is due at t0 + k·dt.  The thread sleeps until the next step is due; if it wakes late it runs every
    due step back to back (catch-up), so simulated time never drifts from real time.  lag_k = (start of
    step k) − (its due time); a deadline miss is a step that starts more than one period late.
    Figures cover the whole run at O(1) cost per sample (nothing big to copy while the loop runs): the
    real-time block by device/realtime.py RealTimeFit (incremental Eq. 2.28), lag max exactly and lag p99
    from a histogram of LAG_BIN = 10 µs bins (reported as the upper edge of the p99 bin); the duration of
    each `loop.step()` call (perf_counter before and after it, the assist's scorer and policy included) the
    same way, in STEP_BIN = 1 µs bins: step p50 / p99 (upper bin edges) and step max (exact).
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
    STEP_BIN = 1e-6
    STEP_BINS = 2000  # 0 … 2 ms; longer steps fall in the last bin (step_max stays exact)

    def __init__(
        self,
        loop: ServoLoop,
        lock: threading.Lock | None = None,
        switch_interval: float | None = 5e-4,
        rt_priority: int | None = SERVO_RT_PRIORITY,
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
        self.step_hist = np.zeros(self.STEP_BINS, dtype=np.int64)
        self.step_max = 0.0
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

    def _account_step(self, duration: float) -> None:
        """Book the duration (s) of one `loop.step()` call into the step histogram and step max."""
        b = int(duration / self.STEP_BIN)
        self.step_hist[b if b < self.STEP_BINS - 1 else self.STEP_BINS - 1] += 1
        if duration > self.step_max:
            self.step_max = duration

    def _run(self) -> None:
        self._try_realtime_priority()
        loop, dt, lock, account, on_step = self.loop, self.dt, self.lock, self._account, self.on_step
        account_step = self._account_step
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
                    s0 = perf()
                    loop.step()
                    account_step(perf() - s0)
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
            lag_p99, lag_max, lag_max_t (s); step_p50, step_p99, step_max (s, the duration of loop.step);
            rt_scheduled; error (repr or None). m, q, dt_real, the lags and the steps are None before two
            samples.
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
            "step_p50": None,
            "step_p99": None,
            "step_max": None,
            "rt_scheduled": self.rt_scheduled,
            "error": repr(self.error) if self.error else None,
        }
        if n >= 2 and math.isfinite(m):
            out.update(
                m=m,
                q=self.fit.q,
                dt_real=m * self.dt,
                lag_p99=_upper_quantile(self.lag_hist, 0.99, self.LAG_BIN, self.lag_max),
                lag_max=self.lag_max,
            )
            if self.step_hist.any():
                h, b, top = self.step_hist, self.STEP_BIN, self.step_max
                out.update(
                    step_p50=_upper_quantile(h, 0.5, b, top), step_p99=_upper_quantile(h, 0.99, b, top), step_max=top
                )
        return out
