"""The viser task view in the subject page: rendered where the server's camera says, and not movable."""
from __future__ import annotations

import io
import time

import numpy as np
import pytest
from PIL import Image

from backend.runner.projection import fit_camera, plane_to_screen
from device.workspace import Workspace
from tests.api.test_runner_fixtures import make_session
from tests.support import chromium_page, operator_client, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]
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
    with operator_client(server.base_url) as op:
        sess = make_session(op, kinds=("path",))
    with chromium_page(VIEW) as page:
        page.goto(server.base_url + sess["link"])
        page.wait_for_function("window.aclab && aclab.workspace", timeout=20000)
        ws = Workspace.from_dict(page.evaluate("aclab.workspace"))
        cam = fit_camera(ws, VIEW[0] / VIEW[1])
        (u0, v0), (u1, v1) = plane_to_screen(ws.x_min, ws.y_max, *VIEW, cam), plane_to_screen(ws.x_max, ws.y_min, *VIEW, cam)
        u_col, v_row = 200, int(v1) - 40          # a column and a row through the rectangle, clear of the panel
        edges = lambda rows, cols: ([any(abs(r - w) < 3 for r in rows) for w in (u0, u1)]  # noqa: E731
                                    + [any(abs(c - w) < 3 for c in cols) for w in (v0, v1)])
        deadline = time.monotonic() + 60
        while True:                                # wait for viser to connect and draw (slow in SwiftShader)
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
