"""Live demo against a real uvicorn server: start, push the hand into the wall, read the force the
balance predicts; validation errors name the field; the websocket streams state; the page works."""

import json
import time

import httpx
import pytest

from device.hand import HAND_STIFFNESS

WALL_X, WALL_K = 0.045, 800.0  # backend/runner/demo.py


def wait_state(base, pred, timeout=10.0):
    deadline = time.monotonic() + timeout
    while True:
        s = base.get("/api/demo/state").json()
        if pred(s) or time.monotonic() > deadline:
            return s
        time.sleep(0.05)


@pytest.fixture()
def demo(op):
    """The operator's client (the demo needs the operator, issue 14)."""
    yield op
    op.post("/api/demo/stop", timeout=30)


def test_the_demo_needs_the_operator(server):
    base = server.base_url
    assert httpx.get(base + "/api/demo/state").status_code == 401
    assert httpx.post(base + "/api/demo/start", json={"mode": "wall"}).status_code == 401
    assert httpx.post(base + "/api/demo/hand", json={"x": 0.0, "y": 0.0}).status_code == 401
    r = httpx.get(base + "/demo")
    assert r.status_code == 303 and r.headers["location"].startswith("/login")
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    with pytest.raises(InvalidStatus) as refused:  # closed before accept: the handshake is refused
        connect(base.replace("http", "ws") + "/api/demo/ws")
    assert refused.value.response.status_code == 403


def test_page_and_geometry(demo):
    r = demo.get("/demo")
    assert r.status_code == 200 and "/static/demo.js" in r.text
    assert demo.get("/static/demo.js").status_code == 200
    g = demo.get("/api/demo/geometry").json()
    assert g["wall"]["px"] == WALL_X and g["tube_radius"] == 0.004 and len(g["path"]) > 50


def test_push_into_wall_gives_the_balanced_force(demo):
    assert demo.post("/api/demo/hand", json={"x": 0.030, "y": -0.03}).status_code == 200
    s = demo.post("/api/demo/start", json={"mode": "wall"}, timeout=60).json()
    assert s["running"] and s["mode"] == "wall"
    s = wait_state(demo, lambda s: s.get("x") is not None and abs(s["x"] - 0.030) < 5e-4)
    assert s["f"] == 0.0 and s["penetration"] < 0  # clear of the wall: no force
    h = 0.050
    demo.post("/api/demo/hand", json={"x": h, "y": -0.03})
    time.sleep(1.5)
    s = demo.get("/api/demo/state").json()
    predicted = HAND_STIFFNESS * (h - WALL_X) / (HAND_STIFFNESS + WALL_K)  # K_h (h − p) = K·pen
    assert s["penetration"] == pytest.approx(predicted, abs=1.5e-4)
    assert s["f"] == pytest.approx(WALL_K * predicted, rel=0.1) and s["f"] > 0.5
    assert s["fx"] < 0  # restoring: pushes back out of the wall
    s = wait_state(demo, lambda s: s.get("m") is not None)
    assert abs(s["m"] - 1) < 0.01 and s["samples"] > 1000
    assert s["lag_max"] is not None and s["error"] is None


def test_hand_validation_names_the_field(demo):
    r = demo.post("/api/demo/hand", json={"x": 1.0, "y": 0.0})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "x"]
    r = demo.post("/api/demo/hand", json={"x": 0.0})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "y"]
    r = demo.post("/api/demo/start", json={"mode": "spiral"}, timeout=60)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "mode"]


def test_websocket_streams_state_and_takes_the_hand(demo):
    from websockets.sync.client import connect

    demo.post("/api/demo/start", json={"mode": "tube"}, timeout=60)
    cookie = "; ".join(f"{k}={v}" for k, v in demo.cookies.items())
    with connect(
        str(demo.base_url).rstrip("/").replace("http", "ws") + "/api/demo/ws", additional_headers={"Cookie": cookie}
    ) as ws:
        ws.send(json.dumps({"x": -0.02, "y": -0.03}))
        t0, states = time.monotonic(), []
        while time.monotonic() - t0 < 1.0:
            msg = json.loads(ws.recv(timeout=2))
            states.append(msg["state"])
        assert 15 <= len(states) <= 45  # ~30 Hz
        assert states[-1]["hand_set"] == [-0.02, -0.03] and states[-1]["mode"] == "tube"
        assert states[-1]["t"] > states[0]["t"]
        ws.send(json.dumps({"x": "left", "y": 0.0}))
        err = None
        for _ in range(60):
            msg = json.loads(ws.recv(timeout=2))
            if "error" in msg:
                err = msg["error"]
                break
        assert err is not None and err["field"] == "x"
    s = demo.post("/api/demo/stop", timeout=30).json()
    assert not s["running"]


@pytest.mark.browser
def test_demo_page_mouse_pushes_into_wall(demo, page, server):
    from tests.support import operator_login

    operator_login(page, server.base_url)
    page.goto(server.base_url + "/demo")
    page.wait_for_function("window.aclabDemo && window.aclabDemo.ready")
    page.check("input[name=mode][value=wall]")
    page.click("#start")
    page.wait_for_function("document.getElementById('status').textContent === 'running'")
    box = page.locator("#view").bounding_box()
    # hand 5 mm beyond the wall, through the page's own mm → px mapping
    cx, cy = page.evaluate("[aclabDemo.px(50), aclabDemo.py(-30)]")
    scale = box["width"] / page.evaluate("document.getElementById('view').width")
    page.mouse.move(box["x"] + cx * scale, box["y"] + cy * scale)
    page.wait_for_function("aclabDemo.state() && aclabDemo.state().f > 0.5", timeout=10000)
    assert page.evaluate("aclabDemo.state().mode") == "wall"
    assert float(page.text_content("#f-force").split()[0]) > 0.5
    # after the transient of the jump from the start the tip settles at the balance, ≈ 1.67 mm
    page.wait_for_function("Math.abs(aclabDemo.state().penetration - 1.667e-3) < 2e-4", timeout=10000)
    pen_mm = float(page.text_content("#f-pen").split()[0])
    assert 1.3 < pen_mm < 2.0
    page.wait_for_function("document.getElementById('f-m').textContent !== '–'", timeout=5000)
    assert abs(float(page.text_content("#f-m")) - 1) < 0.01
