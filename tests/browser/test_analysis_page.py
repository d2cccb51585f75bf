"""The analysis page from trials to a downloaded ZIP, in Debian's Chromium against a real server whose store
holds a small virtual cohort made by `aclab simulate` (the real servo loop and virtual subjects)."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile

import pytest

from tests.support import ROOT, chromium_page, live_server, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture(scope="module")
def cohort_server(tmp_path_factory):
    data = tmp_path_factory.mktemp("aclab-analysis-page")
    env = dict(os.environ, ACLAB_DATA_DIR=str(data))
    env.pop("DATABASE_URL", None)
    subprocess.run(
        [sys.executable, "-m", "backend.cli", "simulate", "--subjects", "1", "--seed", "3", "--workers", "1"],
        env=env,
        cwd=ROOT,
        check=True,
        capture_output=True,
        timeout=600,
    )
    with live_server(data, wait_servo=False) as proc:  # jobs only, no trial
        yield proc, data


def test_analysis_page_dataset_to_zip(cohort_server, tmp_path):
    proc, _ = cohort_server
    base = proc.base_url
    with chromium_page() as page:
        operator_login(page, base)
        page.goto(base + "/ui/analysis")
        page.wait_for_selector("#subjects option")
        assert "20 completed trials" not in page.inner_text("#trial-counts")  # per kind, not a total
        assert "10 path-following, 10 target-reaching" in page.inner_text("#trial-counts")

        # a bad seed shows the error next to its field and builds nothing
        page.fill("#dataset-seed", "-4")
        page.click("#build-dataset")
        page.wait_for_function("document.querySelector('[data-error-for=\"seed\"]')?.textContent.length > 0")
        assert page.locator("#datasets tbody tr").count() == 0

        page.fill("#dataset-seed", "5")
        page.select_option("#subjects", [page.locator("#subjects option").first.get_attribute("value")])
        page.select_option("#source", "virtual")
        page.click("#build-dataset")
        page.wait_for_function("document.querySelectorAll('#datasets tbody tr').length === 2", timeout=120_000)
        assert page.locator("#datasets tbody input:checked").count() == 2
        kinds = sorted(page.locator("#datasets tbody tr td:nth-child(4)").all_inner_texts())
        assert kinds == ["path", "target"]

        # train StNN and the baseline on both (quick), watching the progress bar move
        page.uncheck('input[name="classifier"][value="hmm"]')
        page.uncheck('input[name="classifier"][value="spnn"]')
        page.uncheck('input[name="classifier"][value="contact_time"]')
        page.click("#train")
        page.wait_for_function("document.getElementById('train-progress')?.value > 0", timeout=120_000)
        page.wait_for_function(
            "document.getElementById('status')?.textContent.includes('Training done')", timeout=300_000
        )
        assert page.locator("#datasets tbody td.models").all_inner_texts() == ["2", "2"]

        page.fill("#report-title", "browser study")
        page.fill("#report-boot", "200")  # (fewer resamples than the default 1000: a quicker test)
        page.click("#build-report")
        page.wait_for_function(  # done (links shown) or failed (the message says so): no 5-minute wait on a failure
            "!document.getElementById('report-links').hidden"
            " || document.getElementById('report-message').classList.contains('error')",
            timeout=300_000,
        )
        assert "failed" not in page.inner_text("#report-message"), page.inner_text("#report-message")
        assert page.locator("#headline-table tr").count() == 11  # header + 5 levels × 2 kinds
        frame = page.frame_locator("#report-frame")
        frame.locator("#fig-path_roc").scroll_into_view_if_needed()  # figures are drawn as they come into view
        frame.locator("#fig-path_roc .main-svg").first.wait_for(timeout=60_000)  # plotly drew (local JS)
        screenshot(page, "analysis_page")

        with page.expect_download() as dl:
            page.click("#download-zip")
        path = tmp_path / "report.zip"
        dl.value.save_as(path)
        report_id = page.inner_text("#report-id")
        # after a reload the latest report is shown again (it said "No report yet" before)
        page.reload()
        page.wait_for_function("!document.getElementById('report-links').hidden", timeout=60_000)
        assert page.inner_text("#report-id") == report_id and page.locator("#headline-table tr").count() == 11
    with zipfile.ZipFile(path) as z:
        assert z.testzip() is None
        names = set(z.namelist())
    assert {
        "index.html",
        "plotly.min.js",
        "report.pdf",
        "study.json",
        "csv/headline_trigger.csv",
        "csv/thesis_tmin.csv",
        "csv/path_tmin_stnn.csv",
        "csv/target_tmin_baseline.csv",
    } <= names
