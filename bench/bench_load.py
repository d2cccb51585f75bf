"""HTTP load against a real `aclab serve` (uvicorn + SQLite) with a live trial running: requests/s, p50 and
p99 latency at 10, 50 and 200 concurrent closed-loop clients (bench/loadgen.py: /api/health, /api/tasks as
the operator, /api/s/{token}/session as a fresh browser), with the live trial's servo-loop max lag (the
servo process's published figures) measured over each level beside the idle real-time probes' largest
wake-up lateness in the same window (bench/stall_probe.py: what the machine itself did), and the machine load.
Usage: .venv/bin/python bench/bench_load.py [--seconds 20] [--levels 10,50,200] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402
from bench.loadgen import run_load  # noqa: E402
from bench.stall_probe import StallProbes  # noqa: E402
from tests.hardening.live import PointerDriver, cookie_of, servo_health, start_live_trial  # noqa: E402
from tests.support import live_server, operator_client  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--levels", default="10,50,200")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    levels = [int(x) for x in args.levels.split(",")]
    head = header()  # command, time, git revision, load at the start
    print(head, flush=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp)) as proc:
        base = proc.base_url
        with operator_client(base) as op:
            for clients in levels:
                with StallProbes() as probes:  # over the trial's whole life, as its lag_max
                    live = start_live_trial(base, op)  # a fresh trial per level: its lag_max covers it
                    with PointerDriver(base, live):
                        load_before = os.getloadavg()[0]
                        res = run_load(base, dict(op.cookies), live["sess"]["token"], clients, args.seconds)
                        health = servo_health(base, cookie_of(op), live["sess"]["id"])
                op.post(f"/api/sessions/{live['sess']['id']}/abort")
                live["subject"].close()
                row = {
                    **res.summary(),
                    "servo_lag_max_ms": round(1e3 * health["lag_max"], 2),
                    "servo_lag_p99_ms": round(1e3 * health["lag_p99"], 2),
                    "servo_misses": health["misses"],
                    "machine_late_max_ms": probes.summary()["max_late_ms"],
                    "loadavg_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
                }
                rows.append(row)
                print(
                    f"{clients:4d} clients: {row['rps']:8.1f} req/s  p50 {row['p50_ms']:8.1f} ms  "
                    f"p99 {row['p99_ms']:8.1f} ms  5xx {res.server_errors}  timeouts {res.timeouts}  "
                    f"errors {res.errors}  servo lag max {row['servo_lag_max_ms']:.2f} ms  "
                    f"idle probes' max {row['machine_late_max_ms']:.2f} ms  "
                    f"load {row['loadavg_1min']}",
                    flush=True,
                )
                time.sleep(1.0)
    out = {
        "bench": "bench_load",
        "header": head,
        "seconds": args.seconds,
        "levels": levels,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "rows": rows,
    }
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
