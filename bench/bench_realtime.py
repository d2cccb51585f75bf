"""Real-time mode under a serving web server: the live demo's RealTimeRunner (in its servo process,
backend/runner/servo_process.py, spawned by the real uvicorn server) for --seconds while a websocket client streams the ~30 Hz state and sends a
hand position at 60 Hz (pushing into the wall, then weaving across the tube), and — unless --no-browser —
the demo page is open in headless Chromium (it keeps its own websocket and draws every frame).
Prints |m − 1| (goal < 1e-3), lag p99 and max (goal never > 10 ms) and deadline misses.
Run: .venv/bin/python bench/bench_realtime.py [--seconds 60] [--no-browser]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from tests.support import chromium_page, live_server  # noqa: E402


def hand_script(t: float, seconds: float) -> tuple[dict, str]:
    """First half: push 0–8 mm into the wall (x > 45 mm) at 0.5 Hz; second half: weave across the tube."""
    if t < seconds / 2:
        return {"x": 0.045 + 0.004 * (1 - math.cos(math.pi * t)), "y": -0.03 + 0.01 * math.sin(0.7 * t)}, "wall"
    s = (t - seconds / 2) / (seconds / 2)
    x = -0.080 + 0.100 * s
    y = -0.035 + 0.012 * math.sin(2 * math.pi * (x + 0.080) / 0.100) + 0.006 * math.sin(2 * math.pi * 0.8 * t)
    return {"x": x, "y": y}, "tube"


def ws_client(base: str, seconds: float, stats: dict, stop: threading.Event) -> None:
    from websockets.sync.client import connect

    with connect(base.replace("http", "ws") + "/api/demo/ws") as ws:
        t0 = time.monotonic()
        mode = None
        next_send = 0.0
        while not stop.is_set():
            t = time.monotonic() - t0
            if t >= next_send:
                hand, want = hand_script(t, seconds)
                if want != mode:
                    ws.send(json.dumps({"mode": want}))
                    mode = want
                ws.send(json.dumps(hand))
                next_send += 1 / 60
            try:
                msg = json.loads(ws.recv(timeout=0.01))
            except TimeoutError:
                continue
            if "state" in msg:
                stats["frames"] += 1
                s = msg["state"]
                if s.get("f") is not None:
                    stats["f_max"] = max(stats["f_max"], s["f"])


def cpu_jiffies() -> tuple[int, int]:
    """(steal, total) jiffies from /proc/stat (Linux); steal = time the hypervisor took the vCPUs away."""
    try:
        f = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
        return f[7], sum(f)
    except (OSError, IndexError, ValueError):
        return 0, 0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--no-browser", action="store_true")
    args = ap.parse_args()
    with ExitStack() as stack:
        data = Path(stack.enter_context(tempfile.TemporaryDirectory()))
        base = stack.enter_context(live_server(data)).base_url
        page = None
        if not args.no_browser:
            page = stack.enter_context(chromium_page())
            page.goto(base + "/demo")
            page.wait_for_function("window.aclabDemo && window.aclabDemo.ready")
        httpx.post(base + "/api/demo/hand", json={"x": 0.03, "y": -0.03})
        httpx.post(base + "/api/demo/start", json={"mode": "wall"}, timeout=60).raise_for_status()
        stats = {"frames": 0, "f_max": 0.0}
        stop = threading.Event()
        th = threading.Thread(target=ws_client, args=(base, args.seconds, stats, stop), daemon=True)
        t0 = time.monotonic()
        steal0, total0 = cpu_jiffies()
        load0 = Path("/proc/loadavg").read_text().split()[0] if Path("/proc/loadavg").exists() else "?"
        th.start()
        early = None
        while time.monotonic() - t0 < args.seconds:
            if early is None and time.monotonic() - t0 > 3:
                early = httpx.get(base + "/api/demo/state").json()
            if page is not None:
                page.wait_for_timeout(500)  # let the page run its event loop (draw, websocket)
            else:
                time.sleep(0.5)
        stop.set()
        th.join(5)
        steal1, total1 = cpu_jiffies()
        s = httpx.get(base + "/api/demo/state").json()
        page_f = page.evaluate("aclabDemo.state() && aclabDemo.state().steps") if page is not None else None
        httpx.post(base + "/api/demo/stop", timeout=30)
    m, p99, lmax = s["m"], s["lag_p99"], s["lag_max"]
    print(
        f"real-time demo loop for {args.seconds:.0f} s in its servo process beside the uvicorn server; websocket client "
        f"{stats['frames']} state frames ({stats['frames'] / args.seconds:.1f} Hz), peak |f| "
        f"{stats['f_max']:.2f} N; Chromium page {'connected' if page_f else 'not used'}; "
        f"SCHED_FIFO {'on' if s.get('rt_scheduled') else 'not permitted'}"
    )
    print(f"  samples {s['samples']}  (expected ≈ {args.seconds * 1000:.0f})")
    print(
        f"  m = {m:.7f}   |m − 1| = {abs(m - 1):.2e}   (goal < 1e-3)   q = {s['q'] * 1e3:.3f} ms   "
        f"ΔT_real = {s['dt_real'] * 1e3:.5f} ms"
    )
    print(
        f"  lag p99 = {p99 * 1e3:.3f} ms   max = {lmax * 1e3:.3f} ms at t = {s['lag_max_t']:.3f} s   "
        f"(goal never > 10 ms)"
    )
    print(
        f"  machine: load average {load0} at start, hypervisor steal {steal1 - steal0} jiffies "
        f"({(steal1 - steal0) / max(total1 - total0, 1):.2%} of CPU time) during the run"
    )
    if early:
        print(f"  (first 3 s: lag max {early['lag_max'] * 1e3:.3f} ms, misses {early['misses']})")
    print(
        f"  deadline misses (step started > 1 ms late) = {s['misses']}  "
        f"({s['misses'] / max(s['samples'], 1):.3%} of samples)"
    )


if __name__ == "__main__":
    main()
