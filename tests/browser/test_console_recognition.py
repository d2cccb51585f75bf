"""The operator console during a live adaptive trial: the score against Γ now, and each decision listed as it
happens (frontend/static/console.js showRecognition; textContent only)."""

from __future__ import annotations

import threading

import httpx
import pytest

from tests.api.adaptive_fixtures import adaptive_models
from tests.api.test_runner_fixtures import make_session
from tests.browser.test_runner_console import hold_pointer
from tests.support import chromium_page, operator_client, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_console_shows_the_live_score_against_gamma_and_each_decision(server):
    base = server.base_url
    models = adaptive_models(server.database_url)
    with operator_client(base) as op:
        sess = make_session(op, kinds=("path",))
        r = op.put(
            f"/api/protocols/{sess['protocol_id']}/items/0/adaptive",
            json={"model_id": models["path"], "sp": 0.9, "policy": "yield", "policy_params": {"floor": 0.2}},
        )
        assert r.status_code == 200, r.text
        gamma = r.json()["adaptive"][0]["gamma"]
    stop = threading.Event()
    with chromium_page((1400, 1000)) as page, httpx.Client(base_url=base, timeout=30) as subj:
        operator_login(page, base)
        page.goto(base + "/ui/console")
        page.locator(f"#sessions tr[data-id='{sess['id']}'] button.select").click()
        page.fill("#rest-s", "1")
        page.click("#btn-start")
        page.wait_for_function("document.getElementById('sel-state')?.textContent === 'instructions'")
        subj.get(sess["link"])
        subj.post(f"/api/s/{sess['token']}/begin")
        assert subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0}).json()["state"] == "running"
        cookie = "; ".join(f"{k}={v}" for k, v in subj.cookies.items())
        pusher = threading.Thread(target=hold_pointer, args=(base, sess, cookie, (-0.015, -0.024), stop))
        pusher.start()
        try:
            page.wait_for_function(
                "document.getElementById('r-decisions')?.textContent.includes('intentional — yield')", timeout=20000
            )
            now = page.inner_text("#r-now")
            assert now.startswith("recognition: score ") and f"vs Γ {gamma:.3f}" in now, now
            first = page.inner_text("#r-decisions li:last-child")
            assert "intentional — yield" in first and f"Γ {gamma:.3f}" in first, first
            screenshot(page, "console-recognition")
        finally:
            stop.set()
            pusher.join(5)
