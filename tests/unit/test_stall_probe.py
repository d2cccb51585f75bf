"""bench/stall_probe.py: idle real-time probes report how late the machine woke them.  A probe the test
stops for 80 ms (SIGSTOP … SIGCONT) must report a wake-up at least that late; the others keep 1 kHz."""

from __future__ import annotations

import os
import signal
import time

from bench.stall_probe import StallProbes


def test_a_probe_stopped_for_80_ms_reports_a_wake_up_at_least_that_late():
    with StallProbes(seconds=60.0) as probes:
        time.sleep(0.3)
        t0 = time.perf_counter()
        victim = probes._procs[0]
        os.kill(victim.pid, signal.SIGSTOP)
        time.sleep(0.08)
        os.kill(victim.pid, signal.SIGCONT)
        time.sleep(0.3)
        elapsed = time.perf_counter() - t0
    first = probes.results[0]
    assert first["max_late"] >= 0.075 and probes.max_late == max(r["max_late"] for r in probes.results)
    assert len(probes.results) == len(os.sched_getaffinity(0))
    for r in probes.results:  # 1 kHz while they ran (the stopped one catches up at once: the count goes on)
        assert r["wakeups"] >= 0.6 * 1000 * elapsed
    s = probes.summary()
    assert s["max_late_ms"] >= 75 and s["late_over_1ms"] >= 1
