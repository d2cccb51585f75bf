"""Mouse → tip → screen latency of a live mouse trial on localhost, in headless Debian Chromium.

A real `aclab serve` process, a real session, the subject page driven by synthetic pointer moves
(Playwright page.mouse.move as fast as the browser takes them, circling near the path start).
Figures printed:
  * pipeline latency: pointer event timestamp → first streamed state (at the page) whose servo step used
    that sample or a newer one (the page's own `aclab.latency`), p50 / p95 / max  — goal p95 ≤ 50 ms;
  * step latency: a 6 mm pointer jump → first streamed state at the page showing the tip moved ≥ 0.1 mm
    toward it (includes the hand–stylus spring's own rise), p50 / p95 over repeated jumps;
  * input rate reaching the loop: distinct hand positions per second in the recorded 1 kHz samples, and
    the server's pointer-sample arrival rate — goal ≥ 100 Hz;
  * the loop's real-time block over the trial: |m − 1| (goal < 1e-3), lag p99 / max (goal max ≤ 10 ms),
    deadline misses.
Usage: .venv/bin/python bench/bench_latency.py [--seconds 10] [--jumps 30]
"""
from __future__ import annotations

import argparse
import io
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from backend.runner.projection import fit_camera, plane_to_screen  # noqa: E402
from device.recorder import COL  # noqa: E402
from device.workspace import Workspace  # noqa: E402
from tests.api.test_runner_fixtures import make_session  # noqa: E402
from tests.support import chromium_page, live_server, operator_client  # noqa: E402

VIEW = (1280, 900)
LONG_PATH = dict(start=[-0.07, -0.03, 0.0], end=[0.07, -0.03, 0.0], n_middle=1, scale=0.0, n_obstacles=0,
                 obstacle_radius=0.004, tube_radius=0.002, K=500.0, D=0.5, seed=1)

STEP_HOOK = """() => { window.stepLog = []; aclab.onTipHook = (m, now) => {
  const s = window.stepProbe; if (!s || s.done) return;
  if (Math.hypot(m.x - s.x0, m.y - s.y0) >= 1e-4) { s.done = true; window.stepLog.push(now - s.t0); } }; }"""


def pct(a, q):
    return float(np.percentile(np.asarray(a, float), q)) if len(a) else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0, help="duration of continuous pointer motion")
    ap.add_argument("--jumps", type=int, default=30, help="number of 6 mm pointer jumps for the step latency")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp)) as proc:
        base = proc.base_url
        with operator_client(base) as op:
            sess = make_session(op, kinds=("path",), path_spec=LONG_PATH)
            op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).raise_for_status()
            with chromium_page(VIEW) as page:
                page.goto(base + sess["link"])
                page.wait_for_function("window.aclab && aclab.ws && aclab.ws.readyState === 1", timeout=30000)
                ws = Workspace.from_dict(page.evaluate("aclab.workspace"))
                cam = fit_camera(ws, VIEW[0] / VIEW[1])
                px = lambda x, y: plane_to_screen(x, y, *VIEW, cam)  # noqa: E731
                x0, y0 = LONG_PATH["start"][:2]
                page.wait_for_function("document.body.dataset.state === 'instructions'")
                page.click("#begin")
                page.wait_for_function("document.body.dataset.state === 'choose_start'")
                page.mouse.move(*px(x0, y0))
                page.mouse.down()
                page.mouse.up()
                page.wait_for_function("document.body.dataset.state === 'running'")
                # 1) continuous motion: small circles (r = 3 mm, 1.5 Hz) around a point near the start
                cx, cy = x0 + 0.01, y0
                page.evaluate("aclab.latency.length = 0")
                sent0 = page.evaluate("aclab.sent")
                t0 = time.monotonic()
                moves = 0
                while (t := time.monotonic() - t0) < args.seconds:
                    a = 2 * math.pi * 1.5 * t
                    page.mouse.move(*px(cx + 0.003 * math.cos(a), cy + 0.003 * math.sin(a)))
                    moves += 1
                moving_s = time.monotonic() - t0
                lat = page.evaluate("aclab.latency.slice()")
                sent = page.evaluate("aclab.sent") - sent0
                live = op.get(f"/api/runner/sessions/{sess['id']}").json()
                # 2) step latency: hold still, jump 6 mm, wait for the tip to move
                page.evaluate(STEP_HOOK)
                for k in range(args.jumps):
                    ax, ay = (cx, cy) if k % 2 == 0 else (cx + 0.006, cy)
                    bx, by = (cx + 0.006, cy) if k % 2 == 0 else (cx, cy)
                    page.mouse.move(*px(ax, ay))
                    time.sleep(0.4)                                     # settle
                    tip = page.evaluate("aclab.tip")
                    page.evaluate(f"window.stepProbe = {{x0: {tip['x']}, y0: {tip['y']}, t0: performance.now(), done: false}}")
                    page.mouse.move(*px(bx, by))
                    time.sleep(0.3)
                steps = page.evaluate("window.stepLog")
                # end the trial (pause keeps it as interrupted) and read what the loop recorded
                op.post(f"/api/sessions/{sess['id']}/pause").raise_for_status()
                last = op.get(f"/api/runner/sessions/{sess['id']}").json()["last_trial"]
            trial = op.get(f"/api/trials/{last['id']}").json()
            r = op.get(f"/api/trials/{last['id']}/samples.npz")
            a = np.load(io.BytesIO(r.content))["samples"]
    t = a[:, COL["t_sim"]]
    hxy = a[:, [COL["hx"], COL["hy"]]]
    changes = np.flatnonzero(np.any(np.diff(hxy, axis=0) != 0, axis=1)) + 1
    t_move_end = t[0] + moving_s
    in_motion = changes[(t[changes] > t[0] + 0.5) & (t[changes] < t_move_end - 0.5)]
    loop_rate = len(in_motion) / max(1e-9, (t_move_end - 1.0 - t[0]))
    fig = last["figures"]
    print("bench_latency — mouse → tip → screen on localhost, headless Chromium")
    print(f"  continuous motion: {moving_s:.1f} s, {moves} page.mouse.move calls, {sent} pointer samples sent")
    print(f"  pipeline latency (event → state at page): n={len(lat)}  p50 {pct(lat, 50):.1f} ms  "
          f"p95 {pct(lat, 95):.1f} ms  max {max(lat) if lat else float('nan'):.1f} ms   (goal p95 ≤ 50 ms)")
    print(f"  step latency (6 mm jump → tip moved ≥ 0.1 mm at page): n={len(steps)}  p50 {pct(steps, 50):.1f} ms  "
          f"p95 {pct(steps, 95):.1f} ms")
    print(f"  input rate reaching the loop: {loop_rate:.0f} Hz distinct hand positions in the 1 kHz samples; "
          f"page sent {sent / moving_s:.0f} samples/s   (goal ≥ 100 Hz)")
    print(f"  real-time block over the trial ({len(a)} samples): m = {trial['m']:.7f}  |m − 1| = {abs(trial['m'] - 1):.2e} "
          f"(goal < 1e-3)  ΔT_real = {1e3 * trial['dt_real']:.5f} ms")
    print(f"  lag p99 {1e3 * fig['lag_p99']:.3f} ms  max {1e3 * fig['lag_max']:.3f} ms (goal ≤ 10 ms)  "
          f"deadline misses {int(fig['misses'])}")
    print(f"  (hand input rate seen by the server during motion: {live.get('hand_rate_hz', float('nan'))})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
