"""The protocol editor's "counterbalanced fixed/adaptive blocks" toggle (frontend/pages/tasks.html) in Debian's
Chromium against a real server: on a protocol without live recognition the refusal's message shows next to
the toggle and nothing is stored; on one with it the setting is stored, shown after a reload, and cleared;
the console shows a new session's current block and order."""

from __future__ import annotations

import pytest

from tests.api.adaptive_fixtures import adaptive_models
from tests.api.test_runner_fixtures import make_session
from tests.support import chromium_page, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]
RUNS_TRIALS = False  # sessions are made, none starts a trial: the server warms no servo process
ERROR = "document.querySelector('[data-error-for=counterbalance]').textContent"


def _open(page, base, pid):
    page.goto(f"{base}/ui/tasks?id={pid}")
    page.wait_for_function(f"document.getElementById('protocol-picker').value === '{pid}'")
    page.wait_for_function("document.querySelectorAll('#protocol-tasks li').length === 1")


def test_the_blocks_toggle_stores_the_setting_and_shows_a_refusal(server, op):
    models = adaptive_models(server.database_url)
    plain = make_session(op, kinds=("path",))["protocol_id"]
    adaptive = make_session(op, kinds=("path",))["protocol_id"]
    r = op.put(f"/api/protocols/{adaptive}/items/0/adaptive", json={"model_id": models["path"], "sp": 0.9})
    assert r.status_code == 200, r.text
    base = server.base_url
    with chromium_page() as page:
        page.set_default_timeout(15000)
        operator_login(page, base)
        _open(page, base, plain)
        # a click, not page.check(): the refusal can untick the box before Playwright looks at it again
        page.click("#protocol-blocks")
        page.wait_for_function(f"{ERROR}.includes('no item with live recognition')")
        assert not page.is_checked("#protocol-blocks")
        assert op.get(f"/api/protocols/{plain}").json()["counterbalance"] is False
        _open(page, base, adaptive)
        assert "live recognition" in page.text_content("#protocol-tasks li")
        page.check("#protocol-blocks")
        page.wait_for_function("document.getElementById('status').textContent.includes('counterbalanced')")
        assert page.evaluate(ERROR) == ""
        assert op.get(f"/api/protocols/{adaptive}").json()["counterbalance"] is True
        screenshot(page, "protocol-blocks")
        # a session created now has an order; the console shows its current block
        r = op.post("/api/subjects", json={"code": f"blk{adaptive}"})
        sess = op.post("/api/sessions", json={"subject_id": r.json()["id"], "protocol_id": adaptive}).json()
        order = sess["block_order"]
        page.goto(base + "/ui/console")
        page.locator(f"#sessions tr[data-id='{sess['id']}'] button.select").click()
        shown = f"{order.split('-')[0]} block (order {order})"
        page.wait_for_function(f"document.getElementById('sel-progress').textContent.includes('{shown}')")
        assert op.post(f"/api/sessions/{sess['id']}/abort").status_code == 200
        _open(page, base, adaptive)
        assert page.is_checked("#protocol-blocks")
        page.uncheck("#protocol-blocks")
        page.wait_for_function("document.getElementById('status').textContent.includes('once')")
        assert op.get(f"/api/protocols/{adaptive}").json()["counterbalance"] is False
