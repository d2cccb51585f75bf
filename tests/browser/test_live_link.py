"""A live trial survives the subject's browser (issue 26), in Debian's Chromium against a real server:

* a connection lost for 0.5 s keeps the trial (the hand held, the reconnect and the loss in its quality
  record); one lost for 5 s ends it after the 2 s grace, its reason giving the loss's length — the faults
  made by a TCP relay between the browser and the server (tests/netcut.py) that resets every connection;
* latest-only state: a page that needs 25 ms per state message (100 come per second) stays within a few
  frames of the server instead of falling seconds behind, and the frames it could not take are counted;
* the pointer path keeps ≥ 100 distinct updates per second at the loop with the viser view in the page;
* trials start clean: nothing is recorded before the hand is at the start pose, and no trial's first second
  holds force from a hand left elsewhere (the previous trial's, or the way to the Begin button).
"""

from __future__ import annotations

import math
import os
import re
import time

import numpy as np
import pytest

from device.recorder import COL
from device.tasks import build_target_task, spec_from_dict
from tests.api.test_runner_fixtures import LONG_PATH, TARGET_SPEC, make_session
from tests.browser.test_runner_trials import VIEW, Subject, samples
from tests.netcut import NetCut
from tests.support import chromium_page, live_server, operator_client, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.usefixtures("one_chromium")]
GRACE_S = 2.0  # ACLAB_RECONNECT_GRACE_S's default

GENERATOR = """([cx, cy, r, hz, seconds]) => new Promise((resolve) => {
  const ov = document.getElementById('overlay'), t0 = performance.now();
  const id = setInterval(() => {
    const t = (performance.now() - t0) / 1000;
    if (t > seconds) { clearInterval(id); resolve(); return; }
    const a = 2 * Math.PI * 1.5 * t;
    ov.dispatchEvent(new PointerEvent('pointermove', {clientX: cx + r * Math.cos(a), clientY: cy + r * Math.sin(a),
                                                      bubbles: true, pointerType: 'mouse'}));
  }, 1000 / hz); })"""


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    with live_server(tmp_path_factory.mktemp("live-link")) as proc:
        proc.op = operator_client(proc.base_url)
        yield proc
        proc.op.close()


def start_path_trial(op, page, base, sess) -> Subject:
    """The subject page on `base`, the session started, the path's first end clicked: the trial runs."""
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    subj = Subject(page, base, sess)
    subj.wait_state("instructions")
    page.click("#begin")
    subj.wait_state("choose_start")
    x0, y0 = LONG_PATH["start"][:2]
    subj.move(x0, y0)
    page.mouse.down()
    page.mouse.up()
    subj.wait_state("running")
    return subj


def live(op, sess) -> dict:
    return op.get(f"/api/runner/sessions/{sess['id']}").json()


def test_a_lost_connection_keeps_the_trial_within_the_grace_and_ends_it_after_with_the_length(srv):
    op = srv.op
    sess = make_session(op, kinds=("path",), path_spec=LONG_PATH)
    relay = NetCut(int(srv.base_url.rsplit(":", 1)[1]))
    x0, y0 = LONG_PATH["start"][:2]
    try:
        with chromium_page(VIEW) as page:
            subj = start_path_trial(op, page, f"http://127.0.0.1:{relay.port}", sess)
            subj.glide((x0, y0), (x0 + 0.01, y0), 0.3)
            tid = live(op, sess)["trial_id"]
            relay.cut(0.5)
            page.wait_for_function("aclab.reconnects >= 1 && aclab.ws && aclab.ws.readyState === 1", timeout=20000)
            st = live(op, sess)
            assert st["state"] == "running" and st["trial_id"] == tid  # the same trial goes on
            subj.glide((x0 + 0.01, y0), (x0 + 0.02, y0), 0.3)  # driven by the new connection
            page.wait_for_function(f"aclab.tip && Math.abs(aclab.tip.hx - {x0 + 0.02}) < 2e-4", timeout=10000)
            relay.cut(5.0)
            t_cut = time.monotonic()
            while (st := live(op, sess))["state"] == "running":
                assert time.monotonic() - t_cut < 10, st
                time.sleep(0.05)
            ended_after = time.monotonic() - t_cut
            assert st["page"]["connected"] is False and st["last_trial"]["status"] == "interrupted"
            assert f"no reconnection within {GRACE_S:g} s" in st["last_trial"]["reason"]
            page.wait_for_function("aclab.reconnects >= 2 && aclab.ws && aclab.ws.readyState === 1", timeout=20000)
            back_after = time.monotonic() - t_cut
            subj.wait_state("instructions")
            assert "interrupted" in page.inner_text("#panel")  # the subject is told, and the task starts again
            screenshot(page, "live-link-after-long-loss")
    finally:
        relay.close()
    assert GRACE_S <= ended_after < GRACE_S + 1.5  # ended by the grace, not by the reconnection
    detail = op.get(f"/api/trials/{tid}").json()
    assert detail["status"] == "interrupted"
    m = re.fullmatch(
        rf"connection to the subject's page lost for (\d+\.\d) s \(grace {GRACE_S:g} s\)",
        detail["params"]["end_reason"],
    )
    assert m and 5.0 - 0.3 <= float(m.group(1)) <= back_after + 0.3, detail["params"]["end_reason"]
    q = detail["quality"]
    assert q["reconnects"] == 1 and "reconnect" in q["flags"]  # the short loss, inside the trial
    short, long_ = q["connection"]["outages"]
    assert 0.4 <= short["duration"] < GRACE_S and not short.get("open")
    assert long_["open"] and long_["duration"] >= GRACE_S
    # the hand held through the short loss (no input: the hold of input_health), then followed the new page
    holds = [e for e in q["events"] if e["kind"] == "hold"]
    assert any(abs(e["t"] - short["t"]) < 0.3 and e["duration"] >= 0.2 for e in holds), (holds, short)
    a = samples(op, tid)
    i0, i1 = (int(1000 * (short["t"] + d)) for d in (0.15, short["duration"] - 0.05))
    assert np.ptp(a[i0:i1, COL["hx"]]) == 0 and np.ptp(a[i0:i1, COL["hy"]]) == 0


def test_a_page_slower_than_the_state_stream_stays_current_and_the_dropped_frames_are_counted(srv):
    op = srv.op
    sess = make_session(op, kinds=("path",), path_spec=LONG_PATH)
    with chromium_page(VIEW) as page:
        start_path_trial(op, page, srv.base_url, sess)
        # 25 ms of work per state message, 100 messages a second: a page that took them all would fall
        # behind by 1.5 s every second
        page.evaluate("""() => { window.ages = []; aclab.onTipHook = (m) => {
            window.ages.push(Date.now() / 1000 - m.st); const t0 = performance.now();
            while (performance.now() - t0 < 25) {} }; }""")
        time.sleep(4.0)
        ages = page.evaluate("window.ages")
        stream = page.evaluate("aclab.state && aclab.tip && aclab.tip.stream")
        page.evaluate("aclab.onTipHook = null")
        assert live(op, sess)["state"] == "running"
        op.post(f"/api/sessions/{sess['id']}/pause")
    tid = live(op, sess)["last_trial"]["id"]
    assert len(ages) > 60  # it kept getting frames (at most one per 25 ms)
    late = sorted(ages[20:])
    assert late[int(0.95 * len(late))] < 0.25 and late[-1] < 1.0, late[-10:]  # never seconds behind
    dropped = op.get(f"/api/trials/{tid}").json()["quality"]["connection"]["state_frames_dropped"]
    assert dropped > 100, dropped  # of ~400 ticks over 4 s, the page could take fewer than 160
    assert stream is None or stream["dropped"] > 0


def test_the_pointer_path_keeps_100_hz_at_the_loop_with_the_view_in_the_page(srv):
    op = srv.op
    sess = make_session(op, kinds=("path",), path_spec=LONG_PATH)
    with chromium_page(VIEW) as page:
        subj = start_path_trial(op, page, srv.base_url, sess)
        page.wait_for_function("document.getElementById('view').src.includes('/view/')")
        view = next(f for f in page.frames if "/view/" in f.url)
        view.wait_for_function("document.querySelector('canvas') !== null", timeout=60000)
        x0, y0 = LONG_PATH["start"][:2]
        u, v = subj.px(x0 + 0.01, y0)
        load0 = os.getloadavg()[0]
        sent0 = page.evaluate("aclab.sent")
        page.evaluate(GENERATOR, [u, v, subj.px(x0 + 0.013, y0)[0] - u, 250, 4.0])
        sent = page.evaluate("aclab.sent") - sent0
        load1 = os.getloadavg()[0]
        op.post(f"/api/sessions/{sess['id']}/pause")
    q = op.get(f"/api/trials/{live(op, sess)['last_trial']['id']}").json()["quality"]
    inp = q["input"]
    assert inp["updates"] >= 0.8 * sent, (inp, sent)  # what the page sent reached the loop
    if max(load0, load1) > os.cpu_count():
        pytest.skip(f"machine loaded (load {load0:.1f} → {load1:.1f}): median {inp['rate_median_hz']} Hz not judged")
    assert inp["rate_median_hz"] >= 100, inp


def _target_task_far_point(task) -> tuple[float, float]:
    """A point 30 mm beyond target 0 (the first one active), past its wall: where a hand left there would drag
    the tip through that wall."""
    c, t = np.asarray(task.centre), np.asarray(task.targets[0])
    u = (t - c) / np.linalg.norm(t - c)
    return tuple(t + 0.03 * u)


def test_no_trial_records_before_the_hand_is_at_the_start_and_none_starts_with_force(srv):
    op = srv.op
    sess = make_session(op, kinds=("target",))
    task = build_target_task(spec_from_dict("target", TARGET_SPEC))
    c = tuple(task.centre)
    far = _target_task_far_point(task)
    with chromium_page(VIEW) as page:
        assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
        subj = Subject(page, srv.base_url, sess)
        for attempt in range(2):  # the first attempt is paused (kept as aborted) and run again
            subj.wait_state("instructions")
            subj.glide(c, far, 0.2)  # the hand left far out (over the overlay), then Begin
            page.click("#begin")
            subj.wait_state("to_start")
            time.sleep(1.0)
            assert live(op, sess)["trial_id"] is None  # nothing runs, nothing is recorded
            assert page.is_visible("#prompt") and "green circle" in page.inner_text("#prompt")
            if attempt == 0:
                screenshot(page, "live-to-start")
            subj.glide(far, c, 0.4)
            subj.wait_state("running", timeout=120000)  # after a pause, the next servo process may be warming up
            time.sleep(1.5)
            assert op.post(f"/api/sessions/{sess['id']}/pause").status_code == 200
            subj.wait_state("paused")
            assert op.post(f"/api/sessions/{sess['id']}/resume").status_code == 200
    trials = [t for t in op.get("/api/trials").json() if t.get("session_id") == sess["id"]]
    assert len(trials) == 2
    step = 0.5 * 1e-3  # m: the hand target moves at most ACLAB_HAND_SPEED_MAX × 1 ms per sample
    for t in trials:
        a = samples(op, t["id"])
        first = a[:1000]
        f = np.hypot(first[:, COL["fx"]], first[:, COL["fy"]])
        assert f.max() < 0.5, (t["id"], f.max())  # no force from a hand offset
        assert np.nanmax(first[:, COL["penetration"]]) < 0, (t["id"], np.nanmax(first[:, COL["penetration"]]))
        # the tip starts on the centre and the hand target at the tip (within one step of it)
        assert math.hypot(a[0, COL["x"]] - c[0], a[0, COL["y"]] - c[1]) < 1e-4
        assert math.hypot(a[0, COL["hx"]] - a[0, COL["x"]], a[0, COL["hy"]] - a[0, COL["y"]]) <= step + 1e-4
