"""Whole mouse trials in headless Chromium: synthetic pointer events drive the hand, the real server runs the
1 kHz loop and records into the real SQLite store."""

from __future__ import annotations

import io
import math
import time
from datetime import datetime

import numpy as np
import pytest

from backend.runner.projection import (
    CAMERA_DISTANCE,
    START_PICK_RADIUS,
    VIEW_MARGIN,
    fit_camera,
    plane_to_screen,
    screen_to_plane,
)
from device.recorder import COL
from device.tasks import build_target_task, parse_spec
from device.workspace import Workspace
from tests.api.test_runner_fixtures import PATH_SPEC, TARGET_SPEC, make_session
from tests.support import chromium_page, live_server, operator_client, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.usefixtures("one_chromium")]  # one browser launch
VIEW = (1280, 900)


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    with live_server(tmp_path_factory.mktemp("runner")) as proc:
        proc.op = operator_client(proc.base_url)
        yield proc
        proc.op.close()


class Subject:
    """A Playwright page on the subject link, with plane (m) → pixel moves through the server's camera."""

    def __init__(self, page, base, sess):
        self.page, self.base, self.sess = page, base, sess
        page.goto(base + sess["link"])
        page.wait_for_function(
            "window.aclab && aclab.ws && aclab.ws.readyState === 1 && aclab.epoch > 0", timeout=20000
        )
        self.ws = Workspace.from_dict(page.evaluate("aclab.workspace"))
        self.cam = fit_camera(self.ws, VIEW[0] / VIEW[1])

    def px(self, x, y):
        return plane_to_screen(x, y, VIEW[0], VIEW[1], cam=self.cam)

    def move(self, x, y, steps=1):
        self.page.mouse.move(*self.px(x, y), steps=steps)

    def glide(self, a, b, duration):
        """Move from a to b at constant speed over `duration` s of wall time (as fast as the browser takes)."""
        t0 = time.monotonic()
        while True:
            s = min(1.0, (time.monotonic() - t0) / duration)
            self.move(a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]))
            if s >= 1.0:
                return
            time.sleep(0.004)

    def wait_state(self, state, timeout=20000):
        self.page.wait_for_function(f"document.body.dataset.state === '{state}'", timeout=timeout)

    def tip(self):
        return self.page.evaluate("aclab.tip")


def samples(op, trial_id) -> np.ndarray:
    r = op.get(f"/api/trials/{trial_id}/samples.npz")
    assert r.status_code == 200, r.text
    return np.load(io.BytesIO(r.content))["samples"]


def test_js_and_python_projection_agree(srv):
    op = srv.op
    sess = make_session(op, kinds=("path",))
    with chromium_page(VIEW) as page:
        subj = Subject(page, srv.base_url, sess)
        pts = [(0, 0), (VIEW[0], VIEW[1]), (333.5, 812.25), (1001, 17)]
        js = page.evaluate(
            "(pts) => pts.map(([u, v]) => { const c = aclab.fitCamera(aclab.workspace, "
            f"{VIEW[0]}/{VIEW[1]}); return aclab.screenToPlane(u, v, {VIEW[0]}, {VIEW[1]}, c); }})",
            pts,
        )
        for (u, v), got in zip(pts, js):
            assert got == pytest.approx(screen_to_plane(u, v, VIEW[0], VIEW[1], cam=subj.cam), abs=1e-12)
        # the page's constants are the server's (GET /api/contract), and so is its whole camera
        assert page.evaluate("aclab.contract.camera") == {
            "distance": CAMERA_DISTANCE,
            "margin": VIEW_MARGIN,
            "start_pick_radius": START_PICK_RADIUS,
        }
        cam = page.evaluate(f"aclab.fitCamera(aclab.workspace, {VIEW[0]}/{VIEW[1]})")
        for k, v in subj.cam.to_dict().items():
            if k in cam:
                assert cam[k] == pytest.approx(v, abs=1e-15), k


def test_path_trial_completes_records_duration_samples_and_pushing_out_of_the_tube_gives_force(srv):
    op = srv.op
    sess = make_session(op, kinds=("path", "path"))
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    (x0, y0, _), (x1, y1, _) = PATH_SPEC["start"], PATH_SPEC["end"]
    with chromium_page(VIEW) as page:
        subj = Subject(page, srv.base_url, sess)
        subj.wait_state("instructions")
        assert "Task 1 of 2" in page.inner_text("#progress")
        page.click("#begin")
        subj.wait_state("choose_start")
        subj.move(x1, y1)  # the subject picks the far end as its start
        page.mouse.down()
        page.mouse.up()
        subj.wait_state("running")
        t_start = time.monotonic()
        xm = 0.5 * (x0 + x1)
        subj.glide((x1, y1), (xm, y1), 1.0)
        subj.glide((xm, y1), (xm, y1 + 0.006), 0.2)  # 6 mm off the path: 4 mm beyond the 2 mm tube
        time.sleep(0.5)
        pushed = subj.tip()
        subj.glide((xm, y1 + 0.006), (xm, y1), 0.2)
        subj.glide((xm, y1), (x0, y0), 1.0)
        screenshot(page, "runner-path-trial")
        subj.wait_state("instructions")
        t_end = time.monotonic()
        assert "Task 2 of 2" in page.inner_text("#progress")
    assert pushed["f"] > 0.2 and pushed["pen"] > 5e-4
    live = op.get(f"/api/runner/sessions/{sess['id']}").json()
    trial = live["last_trial"]
    assert trial["status"] == "completed"
    detail = op.get(f"/api/trials/{trial['id']}").json()
    assert detail["status"] == "completed" and detail["source"] == "mouse"
    a = samples(op, trial["id"])
    n = len(a)
    assert n == detail["n_samples"]
    assert np.allclose(a[:, COL["t_sim"]], np.arange(n) * 1e-3)  # 1 kHz, no gaps
    started, ended = (datetime.fromisoformat(detail[k].replace("Z", "+00:00")) for k in ("started_at", "ended_at"))
    assert n / 1000 == pytest.approx((ended - started).total_seconds(), abs=0.3)  # ≈ duration × 1000
    assert 2.4 <= n / 1000 <= t_end - t_start + 0.3  # ≥ the glides made while running, ≤ the wall time seen
    assert abs(detail["m"] - 1) < 1e-2
    # the trial ended at the opposite end from the chosen start
    assert math.hypot(a[-1, COL["x"]] - x0, a[-1, COL["y"]] - y0) < 0.004
    # out of the tube the force is non-zero and restoring (−y, back toward the path); zero while inside
    off = a[:, COL["penetration"]] > 1e-3
    assert off.sum() > 100 and np.all(a[off, COL["fy"]] < 0)
    inside = a[:, COL["penetration"]] <= 0  # signed: < 0 inside the tube
    assert inside.sum() > 500
    assert np.all(a[inside, COL["fx"]] == 0) and np.all(a[inside, COL["fy"]] == 0)


def test_target_trial_with_hold_and_return_completes(srv):
    op = srv.op
    sess = make_session(op, kinds=("target",))
    task = build_target_task(parse_spec("target", TARGET_SPEC))
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    c = tuple(task.centre)
    with chromium_page(VIEW) as page:
        subj = Subject(page, srv.base_url, sess)
        subj.wait_state("instructions")
        subj.move(*c)
        page.click("#begin")
        subj.wait_state("running")
        subj.move(*c)
        seen_hold = seen_bar = 0.0
        for _ in range(len(task.targets)):
            page.wait_for_function("aclab.tip && aclab.tip.phase_name === 'reach'", timeout=10000)
            k = subj.tip()["active_target"]
            tx, ty = task.targets[k]
            ux, uy = (tx - c[0]) / task.spec.radius, (ty - c[1]) / task.spec.radius
            # a wall before the target: push through it (the hand goes beyond by K·depth/k_hand + margin)
            extra = 0.0 if task.helpful[k] else 0.0055
            subj.glide(c, (tx + extra * ux, ty + extra * uy), 0.8)
            deadline = time.monotonic() + 6
            while time.monotonic() < deadline and subj.tip()["phase_name"] != "return":
                seen_hold = max(seen_hold, subj.tip()["hold"])
                bar = page.evaluate("parseFloat(document.getElementById('holdbar').style.width) || 0")
                seen_bar = max(seen_bar, bar)
                time.sleep(0.1)
            assert subj.tip()["phase_name"] == "return"
            subj.glide((tx + extra * ux, ty + extra * uy), c, 0.8)
            time.sleep(0.3)
        subj.wait_state("completed", timeout=10000)
        screenshot(page, "runner-target-done")
    assert seen_hold > 0.9 and seen_bar > 90  # the page showed the ~3 s hold filling up
    live = op.get(f"/api/runner/sessions/{sess['id']}").json()
    a = samples(op, live["last_trial"]["id"])
    phases = a[:, COL["phase"]]
    assert a[-1, COL["phase"]] == max(phases)  # ended in DONE
    # each target was the active element during its reach/hold (element channel = active target)
    assert set(np.unique(a[:, COL["element"]]).astype(int)) >= set(range(len(task.targets)))
    if not task.helpful.all():  # pushing through a not-helpful wall gives force
        assert a[:, COL["penetration"]].max() > 0.003


def test_reload_mid_trial_interrupts_it_resumes_at_the_same_trial_and_the_new_page_drives_it(srv):
    op = srv.op
    sess = make_session(op, kinds=("path", "path", "path"))
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    (x0, y0, _), (x1, y1, _) = PATH_SPEC["start"], PATH_SPEC["end"]
    with chromium_page(VIEW) as page:
        subj = Subject(page, srv.base_url, sess)
        for k in range(2):  # trial 1 completes, trial 2 is cut by a reload
            subj.wait_state("instructions")
            page.click("#begin")
            subj.wait_state("choose_start")
            subj.move(x0, y0)
            page.mouse.down()
            page.mouse.up()
            subj.wait_state("running")
            if k == 0:
                subj.glide((x0, y0), (x1, y1), 1.5)
        subj.glide((x0, y0), (0.5 * (x0 + x1), y0), 0.5)
        sent_before = page.evaluate("aclab.sent")
        assert sent_before > 100  # the old page's sequence reached well beyond 100
        page.reload()
        page.wait_for_function(
            "window.aclab && aclab.ws && aclab.ws.readyState === 1 && aclab.epoch > 0", timeout=20000
        )
        subj.wait_state("instructions")
        assert "Task 2 of 3" in page.inner_text("#progress")
        assert "interrupted" in page.inner_text("#panel")
        # the re-run trial is driven by the reloaded page (its sequence starts at 0 again, in a new epoch)
        page.click("#begin")
        subj.wait_state("choose_start")
        subj.move(x0, y0)
        page.mouse.down()
        page.mouse.up()
        subj.wait_state("running", timeout=120000)  # a third servo process may still be warming up
        goal = (x0 + 0.01, y0 + 0.001)
        subj.glide((x0, y0), goal, 0.5)
        page.wait_for_function(
            f"aclab.tip && Math.abs(aclab.tip.hx - {goal[0]}) < 2e-4 && Math.abs(aclab.tip.hy - {goal[1]}) < 2e-4",
            timeout=10000,
        )
        tip = subj.tip()
        # the ack is of the new connection (its epoch) and in its own numbering from 0: at most what the new
        # page has sent so far (a numbering continued from the old page's would be beyond that)
        assert tip["ack_epoch"] == page.evaluate("aclab.epoch") and tip["ack_seq"] <= page.evaluate("aclab.sent")
        assert math.hypot(tip["x"] - goal[0], tip["y"] - goal[1]) < 0.003  # the tip followed the hand
        op.post(f"/api/sessions/{sess['id']}/pause")
    live = op.get(f"/api/runner/sessions/{sess['id']}").json()
    assert live["progress"]["index"] == 1 and live["completed"] == 1 and live["interrupted"] == 2
    trials = op.get("/api/trials", params={"session_id": sess["id"]}).json()
    assert [t["status"] for t in trials] == ["completed", "interrupted", "aborted"]  # reload, then our pause
    assert trials[1]["params"]["end_reason"] == "the subject's page closed or reloaded"
    assert op.get(f"/api/sessions/{sess['id']}").json()["position"]["next_index"] == 1
