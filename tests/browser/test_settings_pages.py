"""Settings pages in headless Chromium against a real server and SQLite file: fill, Plot, save, reload, errors."""

from __future__ import annotations

import pytest

from tests.support import chromium_page, live_server, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]  # one server start + Chromium: ~15–30 s in all
PASSWORD = "browser-test-password"


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    data = tmp_path_factory.mktemp("aclab-settings")
    with live_server(data, extra_env={"ACLAB_OPERATOR_PASSWORD": PASSWORD}, wait_servo=False) as proc:  # no trial
        yield proc.base_url


@pytest.fixture(scope="module")
def page(base):
    """One signed-in Chromium page for the module (signed in through /login, like an operator)."""
    with chromium_page() as pg:
        pg.set_default_timeout(15000)
        pg.goto(base + "/ui/workspace")
        pg.wait_for_url("**/login**")
        pg.fill("input[type=password]", PASSWORD)
        pg.keyboard.press("Enter")
        pg.wait_for_url(lambda url: "/login" not in url and url.endswith("/ui/workspace"))
        yield pg


def _open(page, url, ready):
    page.goto(url)
    page.wait_for_function(ready)


def _status(page, words):
    page.wait_for_function("w => document.getElementById('status')?.textContent.includes(w)", arg=words)


def _error_for(page, key):
    loc = page.locator(f'[data-error-for="{key}"]')
    loc.wait_for()
    page.wait_for_function('k => document.querySelector(`[data-error-for="${k}"]`).textContent.length > 0', arg=key)
    return loc.text_content()


def test_workspace_page(page, base):
    _open(page, base + "/ui/workspace", "document.getElementById('x_max').value !== ''")
    assert page.input_value("#x_min") == "-90" and page.input_value("#y_max") == "5"
    assert page.input_value("#tau0") == "0.35"
    width = page.get_attribute("#preview rect.workspace", "width")
    page.fill("#x_max", "80")
    page.click("#plot")
    _status(page, "Preview")
    assert float(page.get_attribute("#preview rect.workspace", "width")) == pytest.approx(170.0)
    assert page.get_attribute("#preview rect.workspace", "width") != width
    page.fill("#tau1", "0.3")
    asked = []
    page.once("dialog", lambda d: (asked.append(d.message), d.accept()))  # it asks first, and we confirm
    page.click("#save")
    _status(page, "Workspace saved")
    assert asked and "would no longer fit" in asked[0]
    # a default path task reaches x = ±85 mm: the page lists what no longer fits
    assert "no longer fit" in page.text_content("#status")
    stored = page.request.get(base + "/api/workspace").json()
    assert stored["x_max"] == pytest.approx(0.08) and stored["tau_max"][1] == pytest.approx(0.3)  # SI
    page.reload()
    page.wait_for_function("document.getElementById('x_max').value !== ''")
    assert page.input_value("#x_max") == "80" and page.input_value("#tau1") == "0.3"
    page.fill("#tau2", "5")  # above the motor limit: the server refuses
    page.click("#save")
    assert "motor limit" in _error_for(page, "tau_max.2")
    assert "invalid" in page.get_attribute("#tau2", "class")
    page.fill("#tau2", "0.35")
    page.fill("#z_min", "abc")  # not a number: refused before sending
    page.click("#save")
    assert "number" in _error_for(page, "z_min")
    screenshot(page, "settings-workspace")
    page.fill("#z_min", "-30")
    page.fill("#x_max", "90")
    page.click("#save")
    _status(page, "Workspace saved.")


def test_path_page(page, base):
    _open(page, base + "/ui/path", "document.querySelectorAll('#preview circle.obstacle').length > 0")
    assert page.locator("#task-picker option").count() >= 11  # new + the 10 default path tasks
    n0 = page.locator("#preview circle.obstacle").count()
    assert n0 == int(page.input_value("#n_obstacles"))
    path0 = page.get_attribute("#preview polyline.path", "points")
    page.fill("#n_obstacles", str(n0 + 2))
    page.fill("#obstacle_radius", "3")
    page.fill("#seed", "4242")
    page.click("#plot")
    page.wait_for_function("n => document.querySelectorAll('#preview circle.obstacle').length === n", arg=n0 + 2)
    assert page.get_attribute("#preview polyline.path", "points") != path0
    assert float(page.get_attribute("#preview circle.obstacle", "r")) == pytest.approx(3.0)
    task_id = page.url.split("id=")[1]
    assert page.request.get(f"{base}/api/tasks/{task_id}").json()["spec"]["seed"] != 4242  # Plot did not save
    page.click("#update")
    _status(page, " saved.")
    page.reload()
    page.wait_for_function("document.getElementById('n_obstacles').value !== ''")
    assert page.input_value("#n_obstacles") == str(n0 + 2) and page.input_value("#obstacle_radius") == "3"
    assert page.input_value("#seed") == "4242"
    saved = page.request.get(f"{base}/api/tasks/{task_id}").json()["spec"]
    assert saved["obstacle_radius"] == pytest.approx(3e-3) and saved["n_obstacles"] == n0 + 2  # stored in SI
    page.fill("#end-x", "120")  # outside x_max = 90 mm
    page.click("#plot")
    msg = _error_for(page, "spec.end")
    assert "x_max" in msg and "end" in msg
    assert "invalid" in page.get_attribute("#end-x", "class")
    screenshot(page, "settings-path")


def test_target_page(page, base):
    _open(page, base + "/ui/target", "document.querySelectorAll('#preview circle.target').length > 0")
    page.select_option("#task-picker", "")  # a new task from the page's defaults
    page.wait_for_function("document.getElementById('n_targets')?.value === '4'")
    page.fill("#name", "browser target task")
    page.fill("#n_targets", "7")
    page.fill("#radius", "28")
    page.fill("#seed", "11")
    page.click("#plot")
    page.wait_for_function("document.querySelectorAll('#preview circle.target').length === 7")
    assert page.locator("#preview line.wall").count() == 7
    assert page.locator("#preview polygon.forbidden").count() == 7
    helpful = page.locator("#preview line.wall.helpful").count()
    assert 0 < helpful < 7  # seed 11 draws both kinds: drawn differently
    assert page.get_attribute("#preview line.wall.not-helpful", "stroke-dasharray") not in ("", None)
    page.click("#save")
    _status(page, " saved.")
    assert "?id=" in page.url
    page.reload()
    page.wait_for_function("document.getElementById('n_targets').value !== ''")
    assert page.input_value("#name") == "browser target task"
    assert page.input_value("#n_targets") == "7" and page.input_value("#radius") == "28"
    page.wait_for_function("document.querySelectorAll('#preview circle.target').length === 7")
    page.fill("#d_not_helpful", "30")  # ≥ R: the centre would be forbidden
    page.click("#update")
    assert "radius" in _error_for(page, "spec.d_not_helpful")
    screenshot(page, "settings-target")


def test_tasks_page(page, base):
    _open(page, base + "/ui/tasks", "document.querySelectorAll('#protocol-tasks li').length > 0")
    assert "thesis-default" in page.text_content("#protocol-picker")
    ids = lambda: page.eval_on_selector_all("#protocol-tasks li", "els => els.map(e => +e.dataset.taskId)")  # noqa: E731
    before = ids()
    assert len(before) == 20
    page.locator("#protocol-tasks li").nth(1).locator("button", has_text="↑").click()
    page.locator("#protocol-tasks li").nth(19).locator("button", has_text="✕").click()
    expected = [before[1], before[0], *before[2:19]]
    assert ids() == expected
    n_svg = page.locator("#preview *").count()
    page.locator("#protocol-tasks li").nth(0).locator("button", has_text="show").click()
    page.wait_for_function("n => document.querySelectorAll('#preview *').length > n", arg=n_svg)
    page.click("#save-protocol")
    _status(page, "saved with 19 tasks")
    page.reload()
    page.wait_for_function("document.querySelectorAll('#protocol-tasks li').length > 0")
    assert ids() == expected
    page.fill("#protocol-name", "")
    page.click("#save-protocol")
    assert _error_for(page, "name")
    screenshot(page, "settings-tasks")


def test_subjects_page(page, base):
    _open(page, base + "/ui/subjects", "document.getElementById('code') !== null")
    page.wait_for_function("document.getElementById('status') !== null")
    page.fill("#code", "S01")
    page.fill("#age_band", "20-30")
    page.select_option("#handedness", "left")
    page.fill("#notes", "first pilot")
    page.click("#create")
    _status(page, "created")
    page.wait_for_function("document.querySelectorAll('#subjects tbody tr').length === 1")
    page.reload()
    page.wait_for_function("document.querySelectorAll('#subjects tbody tr').length === 1")
    row = page.locator("#subjects tbody tr").first
    assert "S01" in row.text_content() and "left" in row.text_content()
    row.click()
    assert page.input_value("#age_band") == "20-30" and page.input_value("#handedness") == "left"
    page.fill("#notes", "second visit")
    page.click("#update")
    _status(page, "updated")
    page.wait_for_function("document.querySelector('#subjects tbody tr')?.textContent.includes('second visit')")
    page.click("#clear")
    page.fill("#code", "John Smith")  # a name, not a code: the server refuses
    page.click("#create")
    assert _error_for(page, "code")
    assert page.locator("#subjects tbody tr").count() == 1
    screenshot(page, "settings-subjects")
    page.once("dialog", lambda d: d.accept())
    page.locator("#subjects tbody tr").first.click()
    page.click("#delete")
    _status(page, "deleted")
    page.wait_for_function("document.querySelectorAll('#subjects tbody tr').length === 0")


def test_subjects_page_keeps_what_was_typed_before_the_list_arrived(page, base):
    """The first list load only fills the table: a code typed while the list is still on its way stays (it
    used to be cleared by the load's reset of the form)."""
    made = page.request.post(base + "/api/subjects", data={"code": "S76"})
    assert made.status == 201, made.text()
    held = []
    page.route(
        "**/api/subjects", lambda route: held.append(route) if route.request.method == "GET" else route.continue_()
    )
    try:
        page.goto(base + "/ui/subjects")
        page.wait_for_function("document.getElementById('code') !== null")
        while not held:
            page.wait_for_timeout(20)
        page.fill("#code", "S77")
        held[0].continue_()
        page.wait_for_function("document.querySelector('#subjects tbody tr')?.textContent.includes('S76')")
        assert page.input_value("#code") == "S77"
        assert page.locator("#update").is_disabled()  # still a new subject, nothing selected
    finally:
        page.unroute("**/api/subjects")
    assert page.request.delete(base + f"/api/subjects/{made.json()['id']}").status == 204
