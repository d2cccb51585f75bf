"""How late the machine itself wakes a real-time thread: one probe process pinned to each CPU, each a
1 kHz sleep loop at the servo thread's SCHED_FIFO priority (where the OS allows it) that does no work and
records how late each wake-up is.  A servo-loop stall that a probe saw too is the machine's (a virtual
machine's host taking the CPU away, the kernel), not the loop's — shared by the load test in the suite and
bench/bench_load.py, which report both side by side.

    with StallProbes() as probes:
        ...                      # the load and the live trial
    probes.max_late              # s, the largest wake-up lateness any probe saw in the block
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

from device.loop_runners import SERVO_RT_PRIORITY

_PROBE = r"""
import json, os, signal, sys, time
cpu, seconds, prio = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
try:
    os.sched_setaffinity(0, {cpu})
except (AttributeError, OSError, ValueError):
    pass
fifo = False
try:
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    fifo = True
except (AttributeError, OSError, ValueError):
    pass
class Stop(Exception):
    pass
def stop(*_):
    raise Stop
signal.signal(signal.SIGTERM, stop)
perf, sleep = time.perf_counter, time.sleep
t0 = perf(); k = 0; worst = 0.0; late_ms = 0
print("ready", flush=True)
try:
    while perf() - t0 < seconds:
        due = t0 + k * 1e-3
        now = perf()
        if now < due:
            sleep(due - now)
            continue
        late = now - due
        worst = max(worst, late)
        late_ms += late > 1e-3
        k += 1
except Stop:
    pass
print(json.dumps({"cpu": cpu, "fifo": fifo, "max_late": worst, "late_over_1ms": late_ms, "wakeups": k}), flush=True)
"""


class StallProbes:
    """Context manager: probe processes on every CPU for `seconds` (see the module docstring).

    Parameters
    ----------
    seconds : float, optional
        Longest a probe runs (s; default 600); leaving the block stops the probes.
    priority : int, optional
        SCHED_FIFO priority (default the servo thread's).
    """

    def __init__(self, seconds: float = 600.0, priority: int = SERVO_RT_PRIORITY):
        self.seconds, self.priority = float(seconds), int(priority)
        self.results: list[dict] = []
        self._procs: list[subprocess.Popen] = []

    def __enter__(self) -> StallProbes:
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
        for cpu in cpus:
            p = subprocess.Popen(
                [sys.executable, "-c", _PROBE, str(cpu), str(self.seconds), str(self.priority)],
                stdout=subprocess.PIPE,
                text=True,
            )
            self._procs.append(p)
        for p in self._procs:  # every probe is running before the window starts
            p.stdout.readline()
        return self

    def __exit__(self, *exc) -> None:
        for p in self._procs:
            if p.poll() is None:
                p.terminate()
        for p in self._procs:
            out, _ = p.communicate(timeout=30.0)
            self.results.append(json.loads(out.strip().splitlines()[-1]))

    @property
    def max_late(self) -> float:
        """The largest wake-up lateness (s) any probe saw."""
        return max((r["max_late"] for r in self.results), default=0.0)

    def summary(self) -> dict:
        """{"max_late_ms", "late_over_1ms", "fifo"} over the probes."""
        return {
            "max_late_ms": round(1e3 * self.max_late, 2),
            "late_over_1ms": sum(r["late_over_1ms"] for r in self.results),
            "fifo": all(r["fifo"] for r in self.results),
        }
