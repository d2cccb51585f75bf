"""The operator's day in Debian's Chromium at 1400×900 (issue 15): from the start page only by clicking —
sign in, a subject, a session, its copied link opened in a second browser context up to the first
instruction; /docs renders the OpenAPI 3.1 spec; every operator page has the one header and sign-out works;
the trials page filters and pages, a trial page plots and downloads; a dataset that cannot train is refused
at build time with the reason next to the form.  Screenshots go to test-artifacts/."""

from __future__ import annotations

import io

import numpy as np
import pytest

from tests.api.test_analysis import write_synthetic_store
from tests.support import OPERATOR_PASSWORD, chromium_page, live_server, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.usefixtures("one_chromium")]  # one browser launch

VIEW = (1400, 900)
LOADED_MACHINE_MS = 90_000  # waits on a machine shared by several test runs (load ~15 on 2 cores)
PAGES = [
    "/",
    "/ui/workspace",
    "/ui/path",
    "/ui/target",
    "/ui/tasks",
    "/ui/subjects",
    "/ui/sessions",
    "/ui/console",
    "/ui/trials",
    "/ui/analysis",
    "/ui/sweeps",
    "/demo",
    "/docs",
]
OPERATOR_PAGES = [p for p in PAGES if p != "/docs"] + ["/ui/trial?id=1"]


@pytest.fixture(scope="module")
def day(tmp_path_factory):
    data = tmp_path_factory.mktemp("aclab-day-browser")
    with live_server(data) as proc:
        store = write_synthetic_store(proc.database_url, trials_per_kind=7)  # 56 trials: two pages
        yield proc, store


def _nav_ready(page):
    page.wait_for_selector("nav#nav[data-ready='1']")


def test_from_the_start_page_to_the_first_instruction(day):
    proc, _ = day
    base = proc.base_url
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        page.context.grant_permissions(["clipboard-read", "clipboard-write"], origin=base)
        page.goto(base + "/")
        _nav_ready(page)
        assert page.inner_text("#signed-out") == "Not signed in"
        page.click("#nav-sign-in")
        page.fill("#password", OPERATOR_PASSWORD)
        page.click("#sign-in")
        page.wait_for_url(base + "/")
        _nav_ready(page)
        assert page.inner_text("#signed-in") == "Signed in as operator"
        screenshot(page, "day-start-page")

        page.click("nav#nav a[href='/ui/subjects']")
        page.wait_for_selector("#code")
        # the page's first list load ends by clearing the form: type once the stored subjects are listed
        page.wait_for_selector("#subjects tbody tr")
        page.fill("#code", "P07")
        page.click("#create")
        page.wait_for_function("document.querySelector('#subjects tbody')?.textContent.includes('P07')")

        page.click("nav#nav a[href='/ui/sessions']")
        page.wait_for_selector("#subject option:has-text('P07')", state="attached")
        page.select_option("#subject", label="P07")
        page.click("#create-session")
        page.wait_for_selector("#link-panel:not([hidden])")
        url = page.inner_text("#link-url a")
        assert url.startswith(base + "/s/") and len(url) > len(base) + 20  # absolute, not "/s/…"
        page.wait_for_function("document.getElementById('link-qr')?.naturalWidth > 0")  # the QR code loaded
        assert "waiting" in page.inner_text("#link-state") or "created" in page.inner_text("#link-state")
        page.click("#link-url button.copy")
        page.wait_for_function("document.querySelector('#link-url button.copy')?.dataset.copied")
        copied = page.evaluate("navigator.clipboard.readText()")
        assert copied == url
        screenshot(page, "day-sessions")

        subject_ctx = page.context.browser.new_context(viewport={"width": VIEW[0], "height": VIEW[1]})
        subject = subject_ctx.new_page()
        subject.goto(copied)
        subject.wait_for_function("document.body.dataset.state === 'waiting'", timeout=60_000)
        assert subject.inner_text("#panel-title") == "Please wait"

        page.click("#link-console")  # the operator starts it from the console
        page.wait_for_function("document.getElementById('sel-state')?.textContent === 'waiting'", timeout=30_000)
        row = page.locator("#sessions tbody tr.selected")
        assert url in row.inner_text()  # the console shows the absolute link too
        page.fill("#rest-s", "1")
        page.click("#btn-start")
        subject.wait_for_function("document.body.dataset.state === 'instructions'", timeout=30_000)
        assert subject.inner_text("#panel-title").startswith("Task 1 of")
        assert len(subject.inner_text("#panel-text")) > 20
        assert subject.is_visible("#begin")
        screenshot(subject, "day-subject-first-instruction")
        screenshot(page, "day-console")
        page.click("#btn-abort")
        page.wait_for_function("document.getElementById('sel-state')?.textContent === 'aborted'")
        subject_ctx.close()


def test_revoking_from_the_sessions_page_ends_the_link(day):
    proc, _ = day
    base = proc.base_url
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        operator_login(page, base)
        page.goto(base + "/ui/sessions")
        page.wait_for_selector("#subject option:nth-child(2)", state="attached")
        page.select_option("#subject", index=1)
        page.click("#create-session")
        page.wait_for_selector("#link-panel:not([hidden])")
        url = page.inner_text("#link-url a")
        assert page.request.get(url).status == 200
        page.once("dialog", lambda d: d.accept())
        page.click("#revoke")
        page.wait_for_function("document.getElementById('link-state')?.textContent === 'revoked'")
        assert page.inner_text("#link-url") == "— (revoked)" and page.is_hidden("#link-qr")
        assert page.request.get(url).status == 404


def test_docs_render_the_operations(day):
    proc, _ = day
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        page.goto(proc.base_url + "/docs")
        page.wait_for_selector(".opblock-summary-description", timeout=60_000)
        assert "Unable to render" not in page.inner_text("body")
        summaries = page.locator(".opblock-summary-description").all_inner_texts()
        assert "List Trials" in summaries and "Revoke Session" in summaries
        screenshot(page, "day-docs")


def test_every_operator_page_has_the_header_and_sign_out_works(day):
    proc, _ = day
    base = proc.base_url
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        operator_login(page, base)
        for path in OPERATOR_PAGES:
            page.goto(base + path)
            _nav_ready(page)
            hrefs = page.locator("nav#nav .nav-links a").evaluate_all("as => as.map(a => a.getAttribute('href'))")
            assert hrefs == PAGES, path
            assert page.inner_text("#signed-in") == "Signed in as operator", path
            assert page.locator("nav#nav a.current").count() == 1, path
            assert page.locator("nav").count() == 1, path  # one header, no leftovers
        page.goto(base + "/ui/trials")
        _nav_ready(page)
        page.click("#sign-out")
        page.wait_for_url("**/login?next=*")
        assert page.request.get(base + "/api/trials").status == 401
        page.goto(base + "/ui/trials")
        assert "/login" in page.url


def test_trials_page_filters_and_a_trial_page_plots_and_downloads(day, tmp_path):
    proc, store = day
    base = proc.base_url
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        operator_login(page, base)
        page.goto(base + "/ui/trials")
        page.wait_for_function("document.getElementById('page-info')?.textContent.includes('of 56')")
        assert page.locator("#trials tbody tr").count() == 50
        page.click("#next")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 51–56 of 56'")
        assert page.locator("#trials tbody tr").count() == 6
        page.select_option("#f-subject", label="S02")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–14 of 14'")
        page.select_option("#f-kind", "target")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–7 of 7'")
        cells = page.locator("#trials tbody tr td:nth-child(2)").all_inner_texts()
        kinds = page.locator("#trials tbody tr td:nth-child(4)").all_inner_texts()
        assert set(cells) == {"S02"} and set(kinds) == {"target"}
        assert "subject_id=" in page.url and "task_kind=target" in page.url
        page.select_option("#f-source", "mouse")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'no trials match'")
        page.select_option("#f-source", "virtual")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–7 of 7'")
        screenshot(page, "day-trials")

        first = page.locator("#trials tbody tr a").first
        tid = int(first.inner_text().lstrip("#"))
        first.click()
        page.wait_for_selector("#task-plot polyline.tip-path")
        assert page.locator("svg.trace path.series").count() == 6  # |f|, pen, x tip/hand, y tip/hand
        assert page.locator("#task-plot line.wall").count() > 0  # the target task's walls
        pts = page.get_attribute("#task-plot polyline.tip-path", "points").split()
        assert len(pts) > 100
        assert page.locator("#meta").inner_text().count("S02") == 1
        screenshot(page, "day-trial")
        with page.expect_download() as dl:
            page.click("#dl-csv")
        csv = tmp_path / "t.csv"
        dl.value.save_as(csv)
        text = csv.read_text().splitlines()
        lines = [x for x in text if not x.startswith("#")]
        detail = page.request.get(f"{base}/api/trials/{tid}").json()
        assert len(lines) == detail["n_samples"] + 1 and "fx [N]" in lines[0]
        assert "# subject: S02" in text and f"# trial: {tid}" in text  # the metadata come with the file
        with page.expect_download() as dl:
            page.click("#dl-npz")
        z = np.load(io.BytesIO(dl.value.path().read_bytes()))
        assert any(z[k].shape[0] == detail["n_samples"] for k in z.files)


def test_a_dataset_that_cannot_train_is_refused_with_the_reason_next_to_the_form(day):
    proc, _ = day
    base = proc.base_url
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        operator_login(page, base)
        page.goto(base + "/ui/analysis")
        page.wait_for_selector("#subjects option", state="attached")
        assert page.locator("#source option[value='']").inner_text().startswith("— pick")  # no "any"
        page.select_option("#task_kind", "path")
        page.select_option("#subjects", ["S01", "S02"])
        page.fill("#label_margin", "0")  # the detours run at R_o + 0.5 mm: none is intentional
        page.select_option("#source", "virtual")
        page.wait_for_selector("#preview-table tr[data-kind='path']")
        row = page.locator("#preview-table tr[data-kind='path'] td").all_inner_texts()
        assert row[:4] == ["path-following", "14", "0", row[3]] and int(row[3]) > 0
        with page.expect_response(lambda r: r.url == base + "/api/datasets" and r.request.method == "POST") as resp:
            page.click("#build-dataset")
        assert resp.value.status == 422
        msg = page.locator("#dataset-form [data-error-for='subjects']")
        page.wait_for_function("document.querySelector(\"#dataset-form [data-error-for='subjects']\")?.textContent")
        assert "0 intentional" in msg.inner_text() and "≥ 4 of each class" in msg.inner_text()
        assert page.locator("#datasets tbody tr").count() == 0
        screenshot(page, "day-analysis-refused")
        page.fill("#label_margin", "")  # the default labeller: the preview says it can train
        page.wait_for_function(
            "document.getElementById('preview-verdict') && "
            "document.getElementById('preview-verdict').className === 'status ok'"
        )
        assert msg.inner_text() == ""  # the stale error went with the change


def test_forms_quote_mm_name_saves_alike_and_drop_stale_errors(day):
    proc, _ = day
    base = proc.base_url
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        operator_login(page, base)
        for path in ("/ui/path", "/ui/target"):
            page.goto(base + path)
            page.wait_for_function("document.getElementById('task-picker').value !== ''")
            assert page.inner_text("#update") == "Update" and page.inner_text("#save") == "Save as new", path
            page.select_option("#task-picker", "")  # a new task: nothing to update
            assert page.is_disabled("#update"), path
        page.goto(base + "/ui/path")
        page.wait_for_function("document.getElementById('task-picker').value !== ''")
        err = "#task-form [data-error-for='spec.obstacle_radius']"
        page.fill("#obstacle_radius", "-2")
        page.click("#plot")
        page.wait_for_function(f'document.querySelector("{err}")?.textContent.length > 0')
        assert page.inner_text(err) == "must be > 0 and ≤ 100 mm"  # the form's unit, not SI
        page.fill("#obstacle_radius", "3")  # fixed: the stale error goes
        assert page.inner_text(err) == "" and "invalid" not in (page.get_attribute("#obstacle_radius", "class") or "")
        page.fill("#K", "9")
        page.click("#plot")
        page.wait_for_function("document.querySelector(\"#task-form [data-error-for='spec.K']\")?.textContent")
        assert page.inner_text("#task-form [data-error-for='spec.K']") == "must be > 0 and ≤ 3 N/mm"
        other = page.locator("#task-picker option").nth(2).get_attribute("value")
        page.select_option("#task-picker", other)  # another task: no stale error
        page.wait_for_function("document.getElementById('status')?.textContent.includes('loaded')")
        assert page.inner_text("#task-form [data-error-for='spec.K']") == ""
        screenshot(page, "day-path-form")
