"""Import/export on the trials page, in Debian's Chromium against a real server whose store holds one virtual
subject's run of the default protocol (made by `aclab simulate`)."""

from __future__ import annotations

import zipfile

import pytest

from tests.browser.test_analysis_page import cohort_server  # noqa: F401  (the module fixture)
from tests.support import chromium_page, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_trials_page_exports_and_imports_a_study(cohort_server, tmp_path):  # noqa: F811
    """Download the protocol's study zip, upload it back through the file input (every trial already stored:
    skipped, each file named), and see a bad file's error."""
    proc, _ = cohort_server
    base = proc.base_url
    with chromium_page() as page:
        operator_login(page, base)
        page.goto(base + "/ui/trials")
        page.wait_for_selector("#export-protocol option", state="attached")
        assert page.get_attribute("#export-study", "href") == "/api/interchange/export?protocol=thesis-default"
        with page.expect_download(timeout=300_000) as dl:
            page.click("#export-study")
        study = tmp_path / "study.zip"
        dl.value.save_as(study)
        with zipfile.ZipFile(study) as z:
            assert "manifest.json" in z.namelist() and len([n for n in z.namelist() if n.endswith(".parquet")]) == 20
        page.set_input_files("#import-file", str(study))
        page.click("#import-study")
        page.wait_for_function(
            "document.getElementById('import-message')?.textContent.startsWith('imported')", timeout=300_000
        )
        text = page.inner_text("#import-message")  # the server's own trials: each already stored, skipped
        assert "imported 0 trial(s)" in text and "skipped 20 file(s) already in the store" in text, text
        assert "trials/trial-000001.parquet (already in the store as trial 1)" in text, text
        bad = tmp_path / "bad.parquet"
        bad.write_bytes(b"not parquet")
        page.set_input_files("#import-file", str(bad))
        page.click("#import-study")
        page.wait_for_function("document.querySelector('[data-error-for=\"file\"]')?.textContent.length > 0")
        assert "bad.parquet" in page.inner_text('[data-error-for="file"]')
        assert "not a readable Parquet file" in page.inner_text('[data-error-for="file"]')
        screenshot(page, "trials-interchange")
