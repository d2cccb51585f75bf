"""The subject page under a slow browser: the pointer path and the state stream, idle and with a CPU hog in
the page, side by side in one run (issue 26), in headless Debian Chromium with the viser view loaded.

A real `aclab serve`, one live path trial per phase.  In each, PointerEvents are dispatched inside the page
at 250 Hz for --seconds (the bench_latency generator: 3 mm circles at 1.5 Hz); in the "hog" phase a timer in
the page also busy-waits --hog-ms of every --hog-period-ms on the page's main thread (a slow laptop).
The generator runs on the page's main thread, as real input would be handled: a hog (or a loaded machine) slows
it too, so "samples sent" is what the page could produce and "distinct updates reaching the loop" what of it
arrived.  Figures per phase:
  * pointer: events dispatched by the generator, samples the page sent, distinct updates per second that
    reached the servo loop (the trial's quality record: median, p5, longest gap) — goal median ≥ 100 Hz idle;
  * state stream: frames the page handled per second, frames it drew per second (requestAnimationFrame),
    the state frames dropped because the page had not taken the previous ones (latest-only), and the age of
    the state the page handled (wall clock now − server send time) p50 / p95 / max;
  * the trial's outcome (still running at the end of the phase: yes/no).
Usage: .venv/bin/python bench/bench_live_page.py [--seconds 8] [--hog-ms 12] [--hog-period-ms 16]
Output committed: bench/results/live_page.txt
"""

from __future__ import annotations

import argparse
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
from device.workspace import Workspace  # noqa: E402
from tests.api.test_runner_fixtures import LONG_PATH, make_session  # noqa: E402
from tests.browser.test_live_link import GENERATOR  # noqa: E402
from tests.support import chromium_page, live_server, operator_client  # noqa: E402

VIEW = (1280, 900)
HOG = """([busy, period]) => { window.hog = setInterval(() => { const t0 = performance.now();
  while (performance.now() - t0 < busy) {} }, period); }"""
PROBE = """() => { window.ages = []; aclab.onTipHook = (m) => { window.ages.push(Date.now() / 1000 - m.st); }; }"""


def pct(a, q):
    return float(np.percentile(np.asarray(a, float), q)) if len(a) else float("nan")


def phase(page, base, op, name: str, args) -> dict:
    sess = make_session(op, kinds=("path",), path_spec=LONG_PATH)
    op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).raise_for_status()
    page.goto(base + sess["link"])
    page.wait_for_function("window.aclab && aclab.epoch > 0 && document.body.dataset.state === 'instructions'")
    page.wait_for_function("document.getElementById('view').src.includes('/view/')")
    deadline = time.monotonic() + 60
    while not (views := [f for f in page.frames if "/view/" in f.url]) and time.monotonic() < deadline:
        time.sleep(0.2)
    view = views[0]
    view.wait_for_function("document.querySelector('canvas') !== null", timeout=120000)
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
    if name == "hog":
        page.evaluate(HOG, [args.hog_ms, args.hog_period_ms])
    page.evaluate(PROBE)
    before = page.evaluate("[aclab.sent, aclab.handled, aclab.drawn]")
    load0 = os.getloadavg()[0]
    u, v = px(x0 + 0.01, y0)
    t0 = time.monotonic()
    page.evaluate(GENERATOR, [u, v, px(x0 + 0.013, y0)[0] - u, 250, args.seconds])
    dur = time.monotonic() - t0
    after = page.evaluate("[aclab.sent, aclab.handled, aclab.drawn]")
    ages = page.evaluate("window.ages")
    page.evaluate("clearInterval(window.hog); aclab.onTipHook = null")
    load1 = os.getloadavg()[0]
    running = op.get(f"/api/runner/sessions/{sess['id']}").json()["state"] == "running"
    op.post(f"/api/sessions/{sess['id']}/pause").raise_for_status()
    tid = op.get(f"/api/runner/sessions/{sess['id']}").json()["last_trial"]["id"]
    op.post(f"/api/sessions/{sess['id']}/abort").raise_for_status()
    q = op.get(f"/api/trials/{tid}").json()["quality"] or {}
    sent, handled, drawn = (b - a for a, b in zip(before, after, strict=True))
    return dict(
        name=name,
        dur=dur,
        sent=sent,
        handled=handled,
        drawn=drawn,
        ages=ages,
        q=q,
        running=running,
        load=(load0, load1),
        events=int(250 * args.seconds),
    )


def report(p: dict, args) -> None:
    i, conn = p["q"].get("input") or {}, p["q"].get("connection") or {}
    what = (
        "idle page"
        if p["name"] == "idle"
        else f"CPU hog in the page: busy {args.hog_ms:g} ms of every {args.hog_period_ms:g} ms"
    )
    print(f"  [{p['name']}] {what}; {p['dur']:.1f} s, load {p['load'][0]:.1f} → {p['load'][1]:.1f}")
    print(
        f"    pointer: {p['events']} events asked (250 Hz), {p['sent']} samples sent ({p['sent'] / p['dur']:.0f}/s); "
        f"distinct updates reaching the loop median {i.get('rate_median_hz')} Hz, p5 {i.get('rate_p5_hz')} Hz, "
        f"longest gap {1e3 * (i.get('longest_gap_s') or float('nan')):.0f} ms   (goal median ≥ 100 Hz, idle)"
    )
    ages = [1e3 * a for a in p["ages"]]
    print(
        f"    state stream: {p['handled'] / p['dur']:.0f} frames/s handled, {p['drawn'] / p['dur']:.0f} frames/s drawn, "
        f"{conn.get('state_frames_dropped', 0)} stale frames dropped in the trial; age of the state handled "
        f"p50 {pct(ages, 50):.0f} ms, p95 {pct(ages, 95):.0f} ms, max {max(ages) if ages else float('nan'):.0f} ms"
    )
    print(f"    trial still running at the end: {'yes' if p['running'] else 'NO'}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=8.0, help="pointer motion per phase")
    ap.add_argument("--hog-ms", type=float, default=12.0, help="busy time of the page's hog per period")
    ap.add_argument("--hog-period-ms", type=float, default=16.0, help="period of the page's hog")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp)) as proc, operator_client(proc.base_url) as op:
        with chromium_page(VIEW) as page:
            page.set_default_timeout(120000)
            phases = [phase(page, proc.base_url, op, name, args) for name in ("idle", "hog")]
    print(header())
    print("bench_live_page — pointer path and state stream of the subject page, viser view loaded, headless Chromium")
    print(f"  machine: {os.cpu_count()} cores")
    for p in phases:
        report(p, args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
