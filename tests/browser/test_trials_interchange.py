"""Import/export and the cohort form on the trials page, in Debian's Chromium against a real server whose store
holds one virtual subject's run of the default protocol (made by `aclab simulate`)."""

from __future__ import annotations

import zipfile

import pytest

from device.virtual.params import DEFAULT_PRESET, PRESETS
from tests.browser.test_analysis_page import cohort_server  # noqa: F401  (the module fixture)
from tests.support import chromium_page, operator_client, operator_login, screenshot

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


def test_trials_page_generates_a_cohort_of_the_chosen_preset(cohort_server):  # noqa: F811
    """The cohort form offers every preset the API accepts (novice first chosen), shows a bad subject count's
    error beside the field with nothing stored, then generates one `learning` subject's run of a two-task
    protocol and lists its trials."""
    proc, _ = cohort_server
    base = proc.base_url
    with operator_client(base) as op:
        tasks = op.get("/api/tasks").json()
        pick = [next(t["id"] for t in tasks if t["kind"] == k) for k in ("path", "target")]
        assert op.post("/api/protocols", json={"name": "form-cohort", "task_ids": pick}).status_code in (200, 201)
        before = op.get("/api/trials", params={"source": "virtual", "limit": 1000}).json()
        with chromium_page() as page:
            operator_login(page, base)
            page.goto(base + "/ui/trials")
            page.wait_for_selector("#preset-field:not([hidden])")
            offered = page.eval_on_selector_all("#c-preset option", "els => els.map(e => e.value)")
            assert sorted(offered) == sorted(PRESETS) and page.input_value("#c-preset") == DEFAULT_PRESET
            page.select_option("#c-protocol", label="form-cohort")
            page.fill("#c-subjects", "0")
            page.click("#generate")
            page.wait_for_function("document.querySelector('[data-error-for=\"subjects\"]')?.textContent.length > 0")
            assert op.get("/api/trials", params={"source": "virtual", "limit": 1000}).json() == before  # nothing stored
            page.fill("#c-subjects", "1")
            page.select_option("#c-preset", "learning")
            page.click("#generate")
            page.wait_for_function(
                "/Cohort \\d+ generated: 2 trials/.test(document.getElementById('status').textContent)", timeout=300_000
            )
        made = [t for t in op.get("/api/trials", params={"source": "virtual", "limit": 1000}).json() if t not in before]
        assert len(made) == 2 and {t["task_kind"] for t in made} == {"path", "target"}
        params = [op.get(f"/api/trials/{t['id']}").json()["params"] for t in made]
        assert {p["preset"] for p in params} == {"learning"}
        assert sorted("model_at_trial" in p for p in params) == [False, True]  # the second trial is practised


def test_trials_page_imports_a_ros_bag_and_a_csv_with_the_mapping_form(cohort_server, tmp_path):  # noqa: F811
    """A stored path trial written as a Phantom Omni rig's ROS 1 bag: choosing the file switches the import box
    to the bag mapping form prefilled with the omni_common topics; with the task picked it is stored as source
    "device".  A CSV with its column mapping typed in the form imports too; a bad axis is shown beside its field."""
    import numpy as np

    from backend.db.samples import read_trial
    from device.contract import COL
    from tests.rig_files import write_bag, write_csv

    proc, _ = cohort_server
    base = proc.base_url
    samples, meta = read_trial(proc.database_url, 1)
    t = samples[:, COL["t_sim"]]
    xyz = np.column_stack([samples[:, [COL["x"], COL["y"]]], np.zeros(len(t))])
    fxyz = np.column_stack([samples[:, [COL["fx"], COL["fy"]]], np.zeros(len(t))])
    bag = write_bag(
        tmp_path / "omni.bag", {"/phantom/pose": ("pose", t, xyz), "/phantom/force_feedback": ("omni", t, fxyz)}
    )
    rows = np.column_stack([t, xyz[:, :2] * 1000, fxyz[:, :2]])[:5000]
    csv = write_csv(tmp_path / "rig.csv", ["time", "px", "py", "Fx", "Fy"], rows)
    with chromium_page() as page:
        operator_login(page, base)
        page.goto(base + "/ui/trials")
        page.wait_for_selector("#rec-task option", state="attached")
        assert page.is_hidden("#recording-mapping")
        page.set_input_files("#import-file", str(bag))
        assert page.input_value("#import-kind") == "bag" and page.is_visible("#recording-mapping")
        assert page.input_value("#rec-pose_topic") == "/phantom/pose"
        assert page.input_value("#rec-force_topic") == "/phantom/force_feedback" and page.is_hidden("#rec-time_column")
        page.select_option("#rec-task", str(meta["task_id"]))
        page.fill("#rec-subject", "RIG-B1")
        page.click("#import-study")
        page.wait_for_function("document.getElementById('import-message')?.textContent.startsWith('imported trial')")
        text = page.inner_text("#import-message")
        assert 'as source "device"' in text and f"{len(samples)} samples at 1 kHz" in text, text
        assert "topic /phantom/pose" in text and "penetration" in text, text
        page.set_input_files("#import-file", str(csv))
        assert page.input_value("#import-kind") == "csv" and page.is_visible("#rec-time_column")
        page.fill("#rec-time_column", "time")
        page.fill("#rec-position_columns", "px, py")
        page.fill("#rec-force_columns", "Fx, Fy")
        page.select_option("#rec-position_unit", "mm")
        page.fill("#rec-axes", "x, q, z")
        page.click("#import-study")
        page.wait_for_function("document.querySelector('[data-error-for=\"mapping.axes\"]')?.textContent.length > 0")
        assert page.inner_text("#import-message") == ""
        page.fill("#rec-axes", "x, y, z")
        page.click("#import-study")
        page.wait_for_function("document.getElementById('import-message')?.textContent.startsWith('imported trial')")
        assert "5000 samples at 1 kHz" in page.inner_text("#import-message")
        screenshot(page, "trials-recording-import")
    with operator_client(base) as op:
        device = op.get("/api/trials", params={"source": "device"}).json()
        assert len(device) == 2 and {t["task_id"] for t in device} == {meta["task_id"]}
