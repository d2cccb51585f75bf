"""Issue 30 §1: the LSL outlet must never slow the servo loop.  Two real `aclab serve` started together on this
machine, one with ACLAB_LSL=1 (an inlet in this process connected to each session's stream and pulling, as
LabRecorder would) and one without; live path trials driven by a scripted hand over the pointer websocket,
alternating off / on for --rounds rounds so both see the same machine load.  Per trial, as the servo process
measured it (device/loop_runners.py RealTimeRunner): lag p99 and max, deadline misses, the servo step's
p50/p99; for the LSL trials also the samples the inlet received against those stored and the delivery delay
(arrival in this process minus the sample's LSL timestamp, over every pulled chunk's newest sample).

    .venv/bin/python bench/bench_lsl.py [--seconds 8] [--rounds 3]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from backend.db.samples import read_samples  # noqa: E402
from backend.runner.lsl_link import config_file  # noqa: E402
from bench.header import header  # noqa: E402
from tests.api.adaptive_fixtures import drive_pointer  # noqa: E402
from tests.api.test_lsl_outlet import Puller, weaving_hand  # noqa: E402
from tests.api.test_runner_api import cookie_header, subject_client  # noqa: E402
from tests.api.test_runner_fixtures import make_session  # noqa: E402
from tests.support import live_server, operator_client, start_together  # noqa: E402


def trial(server, seconds: float, lsl: bool) -> dict:
    import pylsl

    with operator_client(server.base_url) as op:
        sess = make_session(op, kinds=("path",))
        assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
        puller = Puller(pylsl, f"aclab-session-{sess['id']}") if lsl else None
        with subject_client(server.base_url, sess) as subj:
            subj.post(f"/api/s/{sess['token']}/begin")
            r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0})
            assert r.json()["state"] == "running", r.text
            asyncio.run(drive_pointer(server.base_url, sess, cookie_header(subj), weaving_hand, seconds))
        while (st := op.get(f"/api/runner/sessions/{sess['id']}").json())["state"] == "running":
            time.sleep(0.1)
        op.post(f"/api/sessions/{sess['id']}/abort")
    out = dict(st["last_trial"]["figures"])
    if puller is not None:
        puller.join()
        tid = st["last_trial"]["id"]
        out["stored"] = len(read_samples(server.database_url, tid))
        out["received"] = len(puller.stamps)
        shift = pylsl.local_clock() - time.perf_counter()
        delays = [arrived + shift - puller.stamps[n - 1] for n, arrived in puller.arrivals]
        out["delay_p50"], out["delay_max"] = float(np.median(delays)), float(np.max(delays))
    return out


def line(name: str, f: dict) -> str:
    s = (
        f"  [{name}] {int(f['samples'])} samples: lag p99 {1e3 * f['lag_p99']:.3f} ms  max {1e3 * f['lag_max']:.3f} ms"
        f"  misses {int(f['misses'])}  step p50 {1e6 * f['step_p50']:.0f} µs  p99 {1e6 * f['step_p99']:.0f} µs"
        f"  SCHED_FIFO: {bool(f['rt_scheduled'])}"
    )
    if "received" in f:
        s += (
            f"\n         LSL: {f['received']} of {f['stored']} stored samples received; delivery delay "
            f"p50 {1e3 * f['delay_p50']:.0f} ms, max {1e3 * f['delay_max']:.0f} ms (one 250-sample chunk + transport)"
        )
    return s


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    print(header())
    print(f"bench_lsl — live path trials, scripted hand at 100 Hz, {a.seconds:g} s each, off/on alternating")
    with tempfile.TemporaryDirectory() as tmp, ExitStack() as stack:
        on_dir, off_dir = Path(tmp, "on"), Path(tmp, "off")
        on_dir.mkdir(), off_dir.mkdir()
        os.environ["LSLAPICFG"] = config_file(on_dir, "machine")  # loopback only, here and in the server
        env = {"ACLAB_LSL": "1", "LSLAPICFG": os.environ["LSLAPICFG"]}
        on, off = start_together(stack, live_server(on_dir, extra_env=env), live_server(off_dir))
        figs: dict[str, list[dict]] = {"off": [], "on": []}
        for k in range(a.rounds):
            for name, srv in (("off", off), ("on", on)):
                f = trial(srv, a.seconds, name == "on")
                figs[name].append(f)
                print(line(f"{name} {k + 1}", f))
    for key, label in (("lag_p99", "lag p99"), ("lag_max", "lag max")):
        off_v = [1e3 * f[key] for f in figs["off"]]
        on_v = [1e3 * f[key] for f in figs["on"]]
        print(
            f"  {label}: off median {np.median(off_v):.3f} ms (max {max(off_v):.3f}), on median {np.median(on_v):.3f} ms (max {max(on_v):.3f})"
        )
    print(
        f"  misses: off {sum(int(f['misses']) for f in figs['off'])}, on {sum(int(f['misses']) for f in figs['on'])}; "
        f"LSL samples received {sum(f['received'] for f in figs['on'])} of {sum(f['stored'] for f in figs['on'])} stored"
    )
    print(
        f"  machine: {os.cpu_count()} cores, load average at the end {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
