"""The viser task view in the subject page: rendered where the server's camera says, and not movable."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest
from PIL import Image

from backend.runner.projection import fit_camera, plane_to_screen
from device.workspace import Workspace
from tests.api.test_runner_fixtures import PATH_SPEC, make_session
from tests.support import chromium_page, operator_client, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.usefixtures("one_chromium")]  # one browser launch
VIEW = (1280, 900)


def dark_runs(line: np.ndarray, thresh: float = 225) -> list[float]:
    """Centres of runs of darker-than-background pixels along a 1-D grey line."""
    idx = np.flatnonzero(line < thresh)
    if not len(idx):
        return []
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    return [float(r.mean()) for r in runs]


def grab(page) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("L"), dtype=float)


def workspace_edges(img, u_col, v_row):
    return dark_runs(img[v_row, :]), dark_runs(img[:, u_col])


def test_view_draws_the_workspace_where_the_projection_maps_it_and_ignores_orbit_zoom_and_keys(server):
    """The link is opened before the operator starts the session: a waiting session has no view yet (it
    holds nothing, issue 24); once started, the page connects the view, which draws the workspace."""
    op = operator_client(server.base_url)
    sess = make_session(op, kinds=("path",))
    with chromium_page(VIEW) as page:
        page.goto(server.base_url + sess["link"])
        page.wait_for_function("window.aclab && aclab.workspace && document.body.dataset.state === 'waiting'")
        assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
        op.close()
        page.wait_for_function("document.body.dataset.state === 'instructions'", timeout=20000)
        ws = Workspace.from_dict(page.evaluate("aclab.workspace"))
        cam = fit_camera(ws, VIEW[0] / VIEW[1])
        (u0, v0), (u1, v1) = (
            plane_to_screen(ws.x_min, ws.y_max, *VIEW, cam=cam),
            plane_to_screen(ws.x_max, ws.y_min, *VIEW, cam=cam),
        )
        u_col, v_row = 200, int(v1) - 40  # a column and a row through the rectangle, clear of the panel

        def edges(rows, cols):
            return [any(abs(r - w) < 3 for r in rows) for w in (u0, u1)] + [
                any(abs(c - w) < 3 for c in cols) for w in (v0, v1)
            ]

        deadline = time.monotonic() + 60
        while True:  # wait for viser to connect and draw (slow in SwiftShader)
            rows, cols = workspace_edges(grab(page), u_col, v_row)
            if all(edges(rows, cols)) or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        screenshot(page, "runner-view")
        assert all(edges(rows, cols)), (u0, u1, v0, v1, rows, cols)
        # try to orbit, pan, zoom and fly: drags, wheel and keys all land on the overlay, never on viser
        page.mouse.move(640, 450)
        page.mouse.down()
        page.mouse.move(900, 700, steps=10)
        page.mouse.up()
        page.mouse.down(button="right")
        page.mouse.move(300, 200, steps=10)
        page.mouse.up(button="right")
        page.mouse.wheel(0, -2000)
        for key in ("w", "a", "s", "d", "q", "e", "ArrowUp", "ArrowLeft"):
            page.keyboard.down(key)
            time.sleep(0.05)
            page.keyboard.up(key)
        time.sleep(1.0)
        rows2, cols2 = workspace_edges(grab(page), u_col, v_row)
        for want in (u0, u1):
            assert any(abs(r - want) < 3 for r in rows2), ("the view moved", want, rows2)
        for want in (v0, v1):
            assert any(abs(c - want) < 3 for c in cols2), ("the view moved", want, cols2)


def rgb(page) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(page.screenshot(timeout=120000))).convert("RGB"), dtype=int)


def cue_pixels(img: np.ndarray, box) -> int:
    """Pixels of the force cue's colour (255, 140, 0) inside box (u0, v0, u1, v1)."""
    u0, v0, u1, v1 = (int(round(b)) for b in box)
    sub = img[max(0, v0) : v1, max(0, u0) : u1]
    r, g, b = sub[..., 0], sub[..., 1], sub[..., 2]
    return int(np.sum((r > 225) & (g > 110) & (g < 170) & (b < 60)))


def tip_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the tip's pink hue (230, 20, 120), flat on the canvas or shaded as a viser sphere (e.g. 236, 194,
    214): blue well above green; not the red ends however lit (249, 206, 207 or 180, 20, 35), the orange cue,
    the blue tube or the green start."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > g + 25) & ((b - g) > 0.35 * (r - g))


def tip_pixels(img: np.ndarray) -> int:
    return int(tip_mask(img).sum())


def ring_pixels(img: np.ndarray, centre, r_px: float) -> int:
    """Grey (90, 90, 90) pixels of the hand ring on its circle."""
    v, u = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    on = np.abs(np.hypot(u - centre[0], v - centre[1]) - r_px) < 2.5
    grey = np.all(np.abs(img - 90) < 30, axis=-1)
    return int(np.sum(on & grey))


def test_subject_sees_hand_marker_force_cue_whole_session_progress_no_viser_overlays_and_lasting_errors(server):
    from tests.browser.test_runner_trials import Subject

    with operator_client(server.base_url) as op:
        sess = make_session(op, kinds=("path", "target"))
        centre_sess = make_session(op, kinds=("target",))
        for s in (sess, centre_sess):
            assert op.post(f"/api/sessions/{s['id']}/start", json={"rest_s": 1}).status_code == 200
    with chromium_page(VIEW) as page:
        # the dialog of a target task leaves the centre visible
        subj = Subject(page, server.base_url, centre_sess)
        subj.wait_state("instructions")
        box = page.locator("#panel").bounding_box()
        for x, y in [page.evaluate("aclab.state.centre"), *page.evaluate("aclab.state.targets")]:
            cu, cv = subj.px(x, y)  # neither the centre nor any target under the dialog
            assert not (box["x"] <= cu <= box["x"] + box["width"] and box["y"] <= cv <= box["y"] + box["height"])
        subj = Subject(page, server.base_url, sess)
        subj.wait_state("instructions")
        assert "Task 1 of 2" in page.inner_text("#progress")  # over the session (per block: 1 of 1)
        assert page.get_attribute("#progressbox", "title") == "0 of 2 tasks done"  # and its bar
        assert page.evaluate("document.getElementById('progressbar').style.width") == "0%"
        text = page.inner_text("#panel")
        assert "haptic" not in text and "spring" in text and "push harder" in text
        box = page.locator("#panel").bounding_box()
        for x, y in page.evaluate("aclab.state.ends"):
            u, v = subj.px(x, y)
            assert not (
                box["x"] - 20 <= u <= box["x"] + box["width"] + 20
                and box["y"] - 20 <= v <= box["y"] + box["height"] + 20
            ), ("dialog covers an end", u, v, box)
        # viser's own overlays (the "Connected" panel, the software-WebGL warning) are hidden in the view
        view = next(f for f in page.frames if "/view/" in f.url)
        view.wait_for_function("document.querySelector('canvas') !== null", timeout=60000)
        hidden = view.evaluate("""() => [...document.querySelectorAll('.mantine-Paper-root, .mantine-Notifications-root')]
                                   .map(e => getComputedStyle(e).display)""")
        assert hidden and set(hidden) == {"none"}
        page.click("#begin")
        subj.wait_state("choose_start")
        # a wrong click's message stays while the state stream keeps arriving, until the next click
        (x0, y0, _), (x1, _, _) = PATH_SPEC["start"], PATH_SPEC["end"]
        subj.move(0.5 * (x0 + x1), y0 + 0.02)
        page.mouse.down()
        page.mouse.up()
        page.wait_for_function("!document.getElementById('error').hidden")
        time.sleep(1.5)
        assert "closer to one end" in page.inner_text("#error") and page.is_visible("#error")
        subj.move(x0, y0)
        page.mouse.down()
        page.mouse.up()
        subj.wait_state("running")
        assert page.is_hidden("#error")
        xm = 0.5 * (x0 + x1)
        subj.glide((x0, y0), (xm, y0), 0.8)
        time.sleep(0.8)
        inside = rgb(page)
        cue_in = page.evaluate("aclab.cue")
        subj.glide((xm, y0), (xm, y0 + 0.006), 0.3)  # 4 mm beyond the 2 mm tube
        page.wait_for_function("aclab.cue && aclab.cue.f > 0.3", timeout=10000)
        time.sleep(0.5)
        cue = page.evaluate("aclab.cue")
        pushed = rgb(page)
        screenshot(page, "runner-subject-pushing")
        # one picture: the tip is drawn by the page's canvas only (viser shows the static task), from the same
        # state message as the hand and the cue
        page.evaluate("document.getElementById('cue').remove()")  # the page's canvas gone: the view alone
        deadline = time.monotonic() + 20  # a loaded machine may show an older frame first
        while tip_pixels(view_only := rgb(page)) >= 20 and time.monotonic() < deadline:
            time.sleep(0.5)
    (tu, tv), (hu, hv) = cue["tip"], cue["hand"]
    box = (min(tu, hu) - 12, min(tv, hv) - 12, max(tu, hu) + 12, max(tv, hv) + 12)
    assert cue["shown"] and not cue_in["shown"]
    assert cue_pixels(pushed, box) >= 20  # the cue is on screen while pushing
    assert cue_pixels(inside, (0, 0, VIEW[0], VIEW[1])) < 5  # and not while inside the tube
    assert tip_pixels(view_only) < 20  # no second tip in the view (a tip is ≥ 500 such pixels; a few edge pixels)
    pink = tip_mask(pushed)
    assert pink.sum() >= 50
    vs, us = np.nonzero(pink)
    assert abs(us.mean() - tu) < 4 and abs(vs.mean() - tv) < 6  # the tip where the state said (the cue over it)
    r_px = max(6.0, subj.px(0.003, 0.0)[0] - subj.px(0.0, 0.0)[0])  # HAND_RING_M = 3 mm on screen
    assert ring_pixels(pushed, (hu, hv), r_px) >= 30  # the hand marker (grey ring)
