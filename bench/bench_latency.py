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
    deadline misses;
  * input health (issue 13): in two more trials of --seconds each — Playwright page.mouse.move paced at 60
    moves/s, and in-page PointerEvents at 250 Hz — the distinct pointer updates per second that reached
    the servo loop (median, 5th percentile) and the longest gap, from each trial's stored quality record
    (backend/runner/input_health.py; the page also sends its resting position every 20 ms), with the
    machine's load average over that trial — goal p5 ≥ 50 Hz and no gap > 100 ms with in-page events on an
    idle machine.
Usage: .venv/bin/python bench/bench_latency.py [--seconds 10] [--jumps 30]
"""

from __future__ import annotations

import argparse
import io
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from backend.runner.projection import fit_camera, plane_to_screen  # noqa: E402
from bench.header import header  # noqa: E402
from device.recorder import COL  # noqa: E402
from device.workspace import Workspace  # noqa: E402
from tests.api.test_runner_fixtures import LONG_PATH, make_session  # noqa: E402
from tests.support import chromium_page, live_server, operator_client  # noqa: E402

VIEW = (1280, 900)
GENERATOR = """([cx, cy, r, hz, seconds]) => new Promise((resolve) => {
  const ov = document.getElementById('overlay'), t0 = performance.now();
  const id = setInterval(() => {
    const t = (performance.now() - t0) / 1000;
    if (t > seconds) { clearInterval(id); resolve(); return; }
    const a = 2 * Math.PI * 1.5 * t;
    ov.dispatchEvent(new PointerEvent('pointermove', {clientX: cx + r * Math.cos(a), clientY: cy + r * Math.sin(a),
                                                      bubbles: true, pointerType: 'mouse'}));
  }, 1000 / hz); })"""

STEP_HOOK = """() => { window.stepLog = []; aclab.onTipHook = (m, now) => {
  const s = window.stepProbe; if (!s || s.done) return;
  if (Math.hypot(m.x - s.x0, m.y - s.y0) >= 1e-4) { s.done = true; window.stepLog.push(now - s.t0); } }; }"""


def pct(a, q):
    return float(np.percentile(np.asarray(a, float), q)) if len(a) else float("nan")


def headless_trial(base: str, op, seconds: float) -> dict:
    """A live trial driven over the pointer websocket from this process; returns the loop's figures."""
    import asyncio
    import json
    import threading

    import httpx
    import websockets

    sess = make_session(op, kinds=("path",), path_spec=LONG_PATH)
    op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).raise_for_status()
    with httpx.Client(base_url=base, timeout=30) as subj:
        subj.get(sess["link"])
        subj.post(f"/api/s/{sess['token']}/begin").raise_for_status()
        subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0}).raise_for_status()
        cookie = "; ".join(f"{k}={v}" for k, v in subj.cookies.items())

    async def drive():
        url = base.replace("http://", "ws://") + f"/ws/s/{sess['token']}/pointer"
        async with websockets.connect(url, additional_headers={"Cookie": cookie}) as w:

            async def drain():
                while True:
                    await w.recv()

            reader = asyncio.create_task(drain())
            t0 = time.monotonic()
            seq = 0
            while (t := time.monotonic() - t0) < seconds:
                a = 2 * math.pi * 1.5 * t
                x, y = LONG_PATH["start"][0] + 0.01 + 0.003 * math.cos(a), -0.03 + 0.003 * math.sin(a)
                await w.send(json.dumps({"type": "pointer", "samples": [[seq, 8.0 * seq, x, y]]}))
                seq += 1
                await asyncio.sleep(0.008)
            op.post(f"/api/sessions/{sess['id']}/pause").raise_for_status()
            reader.cancel()

    th = threading.Thread(target=lambda: asyncio.run(drive()))  # Playwright's loop owns this thread's asyncio
    th.start()
    th.join()
    return op.get(f"/api/runner/sessions/{sess['id']}").json()["last_trial"]["figures"]


def paced_moves(page, px, centre, seconds, hz):
    """Playwright mouse moves at `hz` per second on 3 mm circles at 1.5 Hz; returns the moves made."""
    cx, cy = centre
    t0, n = time.monotonic(), 0
    while (t := time.monotonic() - t0) < seconds:
        a = 2 * math.pi * 1.5 * t
        page.mouse.move(*px(cx + 0.003 * math.cos(a), cy + 0.003 * math.sin(a)))
        n += 1
        delay = t0 + n / hz - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    return n


def input_health_trial(page, base, op, mode: str, seconds: float) -> dict:
    """One trial driven by `mode` ("playwright-60" | "in-page"), paused at the end; its quality record."""
    sess = make_session(op, kinds=("path",), path_spec=LONG_PATH)
    op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).raise_for_status()
    page.goto(base + sess["link"])
    page.wait_for_function(
        "window.aclab && aclab.epoch > 0 && document.body.dataset.state === 'instructions'", timeout=30000
    )
    ws = Workspace.from_dict(page.evaluate("aclab.workspace"))
    cam = fit_camera(ws, VIEW[0] / VIEW[1])
    px = lambda x, y: plane_to_screen(x, y, *VIEW, cam=cam)  # noqa: E731
    x0, y0 = LONG_PATH["start"][:2]
    page.click("#begin")
    page.wait_for_function("document.body.dataset.state === 'choose_start'")
    page.mouse.move(*px(x0, y0))
    page.mouse.down()
    page.mouse.up()
    page.wait_for_function("document.body.dataset.state === 'running'")
    load0 = os.getloadavg()[0]
    if mode == "playwright-60":
        moves = paced_moves(page, px, (x0 + 0.01, y0), seconds, 60.0)
    else:
        u, v = px(x0 + 0.01, y0)
        page.evaluate(GENERATOR, [u, v, px(x0 + 0.013, y0)[0] - u, 250, seconds])
        moves = int(seconds * 250)
    load1 = os.getloadavg()[0]
    op.post(f"/api/sessions/{sess['id']}/pause").raise_for_status()
    tid = op.get(f"/api/runner/sessions/{sess['id']}").json()["last_trial"]["id"]
    op.post(f"/api/sessions/{sess['id']}/abort").raise_for_status()
    q = op.get(f"/api/trials/{tid}").json()["quality"] or {}
    return {"mode": mode, "moves": moves, "load": (load0, load1), "quality": q}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0, help="duration of continuous pointer motion")
    ap.add_argument("--jumps", type=int, default=30, help="number of 6 mm pointer jumps for the step latency")
    args = ap.parse_args()
    load0 = os.getloadavg()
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
                px = lambda x, y: plane_to_screen(x, y, *VIEW, cam=cam)  # noqa: E731
                x0, y0 = LONG_PATH["start"][:2]
                page.wait_for_function("document.body.dataset.state === 'instructions'")
                page.click("#begin")
                page.wait_for_function("document.body.dataset.state === 'choose_start'")
                page.mouse.move(*px(x0, y0))
                page.mouse.down()
                page.mouse.up()
                page.wait_for_function("document.body.dataset.state === 'running'")
                t_run = time.monotonic()  # ≈ trial start (t_sim = 0)
                # 1a) Playwright mouse (CDP input, frame-aligned): small circles r = 3 mm at 1.5 Hz
                cx, cy = x0 + 0.01, y0
                phases = {}
                for mode in ("playwright", "in-page"):
                    page.evaluate("aclab.latency.length = 0")
                    sent0 = page.evaluate("aclab.sent")
                    t0 = time.monotonic()
                    moves = 0
                    if mode == "playwright":
                        while (t := time.monotonic() - t0) < args.seconds:
                            a = 2 * math.pi * 1.5 * t
                            page.mouse.move(*px(cx + 0.003 * math.cos(a), cy + 0.003 * math.sin(a)))
                            moves += 1
                    else:  # 1b) PointerEvents dispatched inside the page at 250 Hz (setInterval 4 ms)
                        u, v = px(cx, cy)
                        r_px = px(cx + 0.003, cy)[0] - u
                        page.evaluate(GENERATOR, [u, v, r_px, 250, args.seconds])
                    t1 = time.monotonic()
                    phases[mode] = dict(
                        t0=t0 - t_run,
                        t1=t1 - t_run,
                        moves=moves,
                        lat=page.evaluate("aclab.latency.slice()"),
                        sent=page.evaluate("aclab.sent") - sent0,
                    )
                    time.sleep(0.3)
                # 2) step latency: hold still, jump 6 mm, wait for the tip to move
                page.evaluate(STEP_HOOK)
                for k in range(args.jumps):
                    ax, ay = (cx, cy) if k % 2 == 0 else (cx + 0.006, cy)
                    bx, by = (cx + 0.006, cy) if k % 2 == 0 else (cx, cy)
                    page.mouse.move(*px(ax, ay))
                    time.sleep(0.4)  # settle
                    tip = page.evaluate("aclab.tip")
                    page.evaluate(
                        f"window.stepProbe = {{x0: {tip['x']}, y0: {tip['y']}, t0: performance.now(), done: false}}"
                    )
                    page.mouse.move(*px(bx, by))
                    time.sleep(0.3)
                steps = page.evaluate("window.stepLog")
                # end the trial (pause keeps it as interrupted) and read what the loop recorded
                op.post(f"/api/sessions/{sess['id']}/pause").raise_for_status()
                last = op.get(f"/api/runner/sessions/{sess['id']}").json()["last_trial"]
                health = [
                    input_health_trial(page, base, op, mode, args.seconds) for mode in ("playwright-60", "in-page")
                ]
            trial = op.get(f"/api/trials/{last['id']}").json()
            r = op.get(f"/api/trials/{last['id']}/samples.npz")
            a = np.load(io.BytesIO(r.content))["samples"]
            # side by side in the same run: the same live trial stack without a browser on the cores
            # (pointer websocket at 125 Hz from Python, the 100 Hz state stream drained, no viser client)
            bare = headless_trial(base, op, args.seconds)
    t = a[:, COL["t_sim"]]
    hxy = a[:, [COL["hx"], COL["hy"]]]
    changes = t[np.flatnonzero(np.any(np.diff(hxy, axis=0) != 0, axis=1)) + 1]
    fig = last["figures"]
    print(header())
    print("bench_latency — mouse → tip → screen on localhost, headless Chromium")
    print(f"  machine: {os.cpu_count()} cores, load average {load0[0]:.1f} at start, {os.getloadavg()[0]:.1f} at end")
    for mode, ph in phases.items():
        lat, dur = ph["lat"], ph["t1"] - ph["t0"]
        inner = changes[(changes > ph["t0"] + 0.5) & (changes < ph["t1"] - 0.5)]
        loop_rate = len(inner) / max(1e-9, dur - 1.0)
        how = f"{ph['moves']} page.mouse.move calls" if mode == "playwright" else "PointerEvent every 4 ms"
        print(f"  [{mode}] {dur:.1f} s of motion, {how}, {ph['sent']} samples sent ({ph['sent'] / dur:.0f}/s)")
        print(
            f"    pipeline latency (event → state at page): n={len(lat)}  p50 {pct(lat, 50):.1f} ms  "
            f"p95 {pct(lat, 95):.1f} ms  max {max(lat) if lat else float('nan'):.1f} ms   (goal p95 ≤ 50 ms)"
        )
        print(
            f"    input rate reaching the loop: {loop_rate:.0f} Hz distinct hand positions in the 1 kHz samples"
            f"   (goal ≥ 100 Hz)"
        )
    print(
        f"  step latency (6 mm jump → tip moved ≥ 0.1 mm at page): n={len(steps)}  p50 {pct(steps, 50):.1f} ms  "
        f"p95 {pct(steps, 95):.1f} ms"
    )
    print(
        f"  real-time block over the trial ({len(a)} samples): m = {trial['m']:.7f}  |m − 1| = {abs(trial['m'] - 1):.2e} "
        f"(goal < 1e-3)  ΔT_real = {1e3 * trial['dt_real']:.5f} ms"
    )
    print(
        f"  lag p99 {1e3 * fig['lag_p99']:.3f} ms  max {1e3 * fig['lag_max']:.3f} ms at t = {fig.get('lag_max_t', float('nan')):.2f} s"
        f" (goal ≤ 10 ms)  deadline misses {int(fig['misses'])} of {len(a)}  SCHED_FIFO: {bool(fig.get('rt_scheduled'))}"
    )
    for h in health:
        i = h["quality"].get("input") or {}
        p5, gap = i.get("rate_p5_hz"), i.get("longest_gap_s")
        print(
            f"  input health [{h['mode']}] {h['moves']} moves in {args.seconds:.0f} s, load {h['load'][0]:.1f} → {h['load'][1]:.1f}: "
            f"distinct updates reaching the loop median {i.get('rate_median_hz')} Hz, p5 {p5} Hz, longest gap "
            f"{1e3 * gap if gap is not None else float('nan'):.0f} ms, holds {i.get('holds')}, rate-limited jumps "
            f"{i.get('jumps')}, flags {h['quality'].get('flags')}   (goal p5 ≥ 50 Hz, no gap > 100 ms, in-page, idle machine)"
        )
        holds = sorted((e for e in h["quality"].get("events", []) if e["kind"] == "hold"), key=lambda e: -e["duration"])
        if holds:
            print(
                "    longest holds (trial time t, duration): "
                + ", ".join(f"{e['t']:.2f} s for {e['duration']:.3f} s" for e in holds[:4])
            )
    print(
        f"  same stack, no browser on the cores (Python pointer client, {int(bare['samples'])} samples): "
        f"|m − 1| = {abs(bare['m'] - 1):.2e}  lag p99 {1e3 * bare['lag_p99']:.3f} ms  max {1e3 * bare['lag_max']:.3f} ms"
        f"  misses {int(bare['misses'])}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
