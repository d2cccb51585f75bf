"""The sweeps page in Debian's Chromium against a real server: a bad grid shows its error beside the field
(the page's own check and the API's 422), then a 2-point stiffness sweep (3 virtual subjects × 3 path tasks,
shown in N/mm, sent in N/m) runs with its points' progress in the table and links its report."""

from __future__ import annotations

import pytest

from device.virtual.params import PRESETS
from tests.support import chromium_page, live_server, operator_client, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def test_sweeps_page_validates_then_runs_a_two_point_sweep(tmp_path):
    # the sweep runs as a job in its own process: no trial on the server's servo processes
    with live_server(tmp_path, wait_servo=False) as proc, operator_client(proc.base_url) as op:
        ids = [t["id"] for t in op.get("/api/tasks").json() if t["kind"] == "path"][:3]
        assert op.post("/api/protocols", json={"name": "sweep-page", "task_ids": ids}).status_code in (200, 201)
        base = proc.base_url
        with chromium_page() as page:
            page.set_default_timeout(120_000)
            operator_login(page, base)
            page.goto(base + "/ui/sweeps")
            page.wait_for_selector("#sweep-protocol option[value]", state="attached")
            page.select_option("#sweep-protocol", label="sweep-page")
            offered = page.eval_on_selector_all("input[name=preset]", "els => els.map(e => e.value)")
            assert sorted(offered) == sorted(PRESETS)  # a box for every population preset the API accepts
            page.fill("#sweep-radius", "1, wide")
            page.click("#start-sweep")
            assert '"wide" is not a number' in page.inner_text('[data-error-for="tube_radius"]')
            page.fill("#sweep-radius", "1, 500")  # 500 mm: beyond the API's limit, said in the field's unit
            page.click("#start-sweep")
            page.wait_for_function("document.querySelector('[data-error-for=\"tube_radius\"]').textContent.length > 0")
            assert "500 mm is outside 0.1–10 mm" in page.inner_text('[data-error-for="tube_radius"]')
            assert "0.01" not in page.inner_text('[data-error-for="tube_radius"]')  # never the SI limit on a mm field
            assert op.get("/api/sweeps").json() == []  # nothing stored
            page.fill("#sweep-radius", "")
            page.fill("#sweep-stiffness", "0.3, 0.9")
            page.fill("#sweep-subjects", "3")
            page.fill("#sweep-boot", "100")
            page.uncheck("input[name=classifier][value=hmm]")
            page.click("#start-sweep")
            page.wait_for_function(
                "document.querySelectorAll('#sweep-points tbody tr[data-status=\"done\"]').length === 2",
                timeout=300_000,
            )
            cells = [page.locator(f"#sweep-points tbody tr:nth-child({i}) td").all_inner_texts() for i in (1, 2)]
            assert [c[:6] for c in cells] == [
                ["1", "own", "0.3", "novice", "1", "done"],
                ["2", "own", "0.9", "novice", "1", "done"],
            ]
            assert all("path baseline:" in c[7] and "path contact_time:" in c[7] and " · AUC " in c[7] for c in cells)
            page.wait_for_selector("#sweep-report a")
            sweep = op.get("/api/sweeps").json()[0]
            assert page.get_attribute("#sweep-report a", "href") == f"/api/sweeps/{sweep['id']}/report.html"
            assert [p["params"]["stiffness"] for p in op.get(f"/api/sweeps/{sweep['id']}").json()["points"]] == [
                300.0,
                900.0,
            ]
            screenshot(page, "sweeps-page")
