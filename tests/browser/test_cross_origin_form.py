"""CSRF (issue 14): a page on another port of the same host auto-posts a form to the lab while the operator
is signed in in the same Chromium.  Same site (the port does not count), so the SameSite=Strict operator
cookie rides along; only the Origin check (backend/security/headers.py) stands between the page and a live
session.  The same post from a lab page succeeds, so the 403 is the check and nothing else."""

from __future__ import annotations

import functools
import http.server
import threading

import pytest

from backend.auth import OPERATOR_COOKIE
from tests.api.test_runner_fixtures import make_session
from tests.support import chromium_page, free_port, operator_login

pytestmark = pytest.mark.browser
RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)


@pytest.fixture()
def hostile_site(tmp_path):
    """A tiny http.server on another port of 127.0.0.1 serving tmp_path; yields its base URL."""
    port = free_port()
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(tmp_path))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    t = threading.Thread(target=httpd.serve_forever, daemon=True)
    t.start()
    try:
        yield tmp_path, f"http://127.0.0.1:{port}"
    finally:
        httpd.shutdown()
        httpd.server_close()


def test_a_cross_origin_form_cannot_abort_a_live_session(server, op, hostile_site):
    base = server.base_url
    sess = make_session(op, kinds=("path", "path"))
    sid = sess["id"]
    assert op.post(f"/api/sessions/{sid}/start", json={"rest_s": 1}).json()["state"] == "instructions"
    folder, evil = hostile_site
    abort_url = f"{base}/api/sessions/{sid}/abort"
    (folder / "evil.html").write_text(
        f'<html><body><form id="f" method="post" action="{abort_url}"></form>'
        '<script>document.getElementById("f").submit()</script></body></html>'
    )
    with chromium_page() as page:
        operator_login(page, base)
        cookie = next(c for c in page.context.cookies(base) if c["name"] == OPERATOR_COOKIE)
        assert cookie["sameSite"] == "Strict" and cookie["httpOnly"]
        with page.expect_response(lambda r: r.url == abort_url) as got:
            page.goto(evil + "/evil.html")
        resp = got.value
        sent = resp.request.all_headers()
        assert sent.get("origin") == evil and OPERATOR_COOKIE in sent.get("cookie", "")  # the cookie did ride
        assert resp.status == 403 and "cross-origin" in resp.json()["detail"]
        assert op.get(f"/api/runner/sessions/{sid}").json()["state"] == "instructions"  # not aborted
        # the same body-less post from the lab's own page (same origin, same cookie) does abort it
        page.goto(base + "/ui/console")
        status = page.evaluate(f"fetch({abort_url!r}, {{method: 'POST'}}).then(r => r.status)")
        assert status == 200
        assert op.get(f"/api/runner/sessions/{sid}").json()["state"] == "aborted"
