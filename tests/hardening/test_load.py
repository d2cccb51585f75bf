"""Issue 14, pool deadlock: ~60 concurrent database requests froze every endpoint (/api/health included)
for 30 s, then 500; 200 clients on /api/health + /api/tasks for 20 s gave 163 responses, 40 × 500 and
89 timeouts.  Now: 200 clients for 20 s on health / tasks / subject session against real uvicorn + SQLite
give no 5xx and no timeout, while a live trial's servo loop keeps its max lag ≤ 10 ms (the servo
process's own published figures) — or, past 10 ms, no later than the machine itself woke an idle real-time
probe in the same window (bench/stall_probe.py: a virtual machine's host can take a CPU away for longer
than that, which no servo loop can help)."""

from __future__ import annotations

import json
import os

import pytest

from bench.loadgen import run_load
from bench.stall_probe import StallProbes
from tests.hardening.live import PointerDriver, cookie_of, servo_health, start_live_trial

pytestmark = pytest.mark.slow


def test_200_clients_for_20_s_no_5xx_no_timeout_and_the_servo_loop_keeps_time(op, server):
    with StallProbes() as probes:  # the probes cover the trial's whole life, as lag_max does
        live = start_live_trial(server.base_url, op)
        with PointerDriver(server.base_url, live) as drive:
            res = run_load(server.base_url, dict(op.cookies), live["sess"]["token"], clients=200, seconds=20.0)
            health = servo_health(server.base_url, cookie_of(op), live["sess"]["id"])
    s = res.summary()
    print(
        f"load: {json.dumps(s)}; servo lag_max {1e3 * health['lag_max']:.2f} ms, p99 "
        f"{1e3 * health['lag_p99']:.2f} ms, misses {health['misses']}; idle probes {probes.summary()}; "
        f"loadavg {os.getloadavg()}"
    )
    assert drive.error is None
    assert res.server_errors == 0 and res.timeouts == 0 and res.errors == 0, s
    assert set(res.status) <= {200}, s
    assert res.n > 200  # every client was answered, repeatedly
    machine = probes.max_late
    assert health["lag_max"] <= 0.010 or machine >= health["lag_max"] - 0.002, (health, probes.summary())
