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


OFF_SITE = [  # `next` values (as written in the URL) that a browser resolves to another origin
    "//example.org/x",
    "/%09/example.org",  # issue 24: the tab is dropped by the URL parser → //example.org
    "/%0A/example.org",
    "%20//example.org",
    "/%5Cexample.org",  # "/\\example.org": a backslash is a slash in http(s) URLs
    "%5C%5Cexample.org",
    "%2F%2Fexample.org",
    "https://example.org/",
    "https:example.org",
    "javascript:alert(1)",
]


@pytest.mark.parametrize("next_", OFF_SITE)
def test_next_parameter_cannot_leave_the_site(server, page, next_):
    login = server.base_url + "/login?next=" + next_
    page.goto(login)
    page.fill("#password", OPERATOR_PASSWORD)
    page.click("#sign-in")
    page.wait_for_url(lambda url: not url.startswith(server.base_url + "/login"))
    assert page.url == server.base_url + "/", (next_, page.url)


def test_next_parameter_keeps_a_path_query_and_fragment_of_this_site(server, page):
    page.goto(server.base_url + "/login?next=" + "%2Fui%2Ftrials%3Fsource%3Dvirtual%23top")
    page.fill("#password", OPERATOR_PASSWORD)
    page.click("#sign-in")
    page.wait_for_url(server.base_url + "/ui/trials?source=virtual#top")
