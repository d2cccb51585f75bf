"""The sign-in page in headless Chromium: an operator page redirects to /login, a wrong password shows
the error next to the field, the right one lands on the page asked for."""

from __future__ import annotations

import pytest

from tests.support import OPERATOR_PASSWORD, screenshot

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.usefixtures("one_chromium")]  # one browser launch


def test_sign_in_flow(server, page):
    page.goto(server.base_url + "/ui/tasks")
    assert "/login?next=/ui/tasks" in page.url
    page.fill("#password", "wrong-password")
    page.click("#sign-in")
    page.wait_for_function("document.getElementById('password-error')?.textContent.length > 0")
    assert page.text_content("#password-error") == "wrong password"
    assert "invalid" in page.get_attribute("#password", "class")
    screenshot(page, "login-error")
    page.fill("#password", OPERATOR_PASSWORD)
    page.click("#sign-in")
    page.wait_for_url(server.base_url + "/ui/tasks")
    cookies = {c["name"]: c for c in page.context.cookies()}
    assert cookies["aclab_operator"]["httpOnly"] is True
    assert page.evaluate("document.cookie").find("aclab_operator") == -1  # not readable from scripts


def test_next_parameter_cannot_leave_the_site(server, page):
    page.goto(server.base_url + "/login?next=//example.org/x")
    page.fill("#password", OPERATOR_PASSWORD)
    page.click("#sign-in")
    page.wait_for_url(server.base_url + "/")
