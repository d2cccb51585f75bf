"""The operator's loose ends (issue 26 §3) in Debian's Chromium against one real server: the sessions page warns of
a loopback link and a revoked link opens a page in words; the tasks page's "New protocol" and its refusal of an
empty one; the workspace page asks before saved tasks would no longer fit; the trials page lists the newest
first with why each ended, its session and its flags in words, and reattaches to a running cohort job with
Cancel; the sweeps page refuses malformed lists, out-of-range mm values and bootstrap counts beside their fields
and reattaches to a running sweep with Cancel; the analysis page refuses a mix of cohorts beside the field and
lists a sweep's datasets apart; no page overflows 1280 px; every page has the icon."""

from __future__ import annotations

import pytest
from sqlalchemy.orm import Session

from backend.db.engine import get_engine
from backend.db.models import Cohort, Dataset, Trial
from device.workspace import DEFAULT_WORKSPACE
from tests.api.test_analysis import write_synthetic_store
from tests.api.test_runner_fixtures import make_session
from tests.support import chromium_page, live_server, operator_client, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.usefixtures("one_chromium")]
WIDE = (1280, 900)
PAGES = [
    "/",
    "/demo",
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
]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with live_server(tmp_path_factory.mktemp("operator-pages"), wait_servo=False) as proc:
        proc.op = operator_client(proc.base_url)
        store = write_synthetic_store(proc.database_url, trials_per_kind=2)  # 16 virtual trials, 4 subjects
        ids = store["trial_ids"]
        with Session(get_engine(proc.database_url)) as s, s.begin():  # two cohorts, half the trials each
            a, b = (
                Cohort(name="cohort A (seed 1)", params={"preset": "novice"}),
                Cohort(name="sweep 9 point 1", params={}),
            )
            s.add_all([a, b])
            s.flush()
            for k, tid in enumerate(ids):
                t = s.get(Trial, tid)
                t.cohort_id = a.id if k < len(ids) // 2 else b.id
            last = s.get(Trial, ids[-1])
            last.params = {**last.params, "end_reason": "paused by the operator"}
            last.quality = {"flags": ["input_gap", "reconnect"], "reconnects": 1}
            last.flagged = False  # listed without the quality filter
            s.add(
                Dataset(
                    name="sweep 9 point 1 (own r, own K, novice, seed 1): path",
                    kind="path",
                    meta={"sweep": {"id": 9, "point": 1}, "sizes": {}},
                )
            )
            proc.cohorts = (a.id, b.id)
        proc.ids = ids
        yield proc
        proc.op.close()


def open_page(page, lab, path):
    page.set_default_timeout(90_000)
    operator_login(page, lab.base_url)
    page.goto(lab.base_url + path)


def test_sessions_warn_of_a_loopback_link_and_a_revoked_link_opens_a_page_in_words(lab):
    sess = make_session(lab.op, kinds=("path",))
    with chromium_page(WIDE) as page:
        open_page(page, lab, f"/ui/sessions?session={sess['id']}")
        page.wait_for_selector("#link-warning:not([hidden])")
        assert lab.base_url.split("//")[1] in page.inner_text("#link-host")
        assert "ACLAB_PUBLIC_URL" in page.inner_text("#link-warning")
        screenshot(page, "sessions-loopback-warning")
        assert lab.op.post(f"/api/sessions/{sess['id']}/revoke").status_code == 200
        r = page.goto(lab.base_url + sess["link"])
        assert r.status == 404 and page.inner_text("h1") == "This link no longer works"
        assert "revoked" in page.inner_text("#reason") and "{" not in page.inner_text("body")
        icon = page.evaluate("fetch('/favicon.ico').then(r => [r.status, r.headers.get('content-type')])")
        assert icon[0] == 200 and icon[1].startswith("image/svg+xml")


def test_analysis_refuses_a_mix_of_cohorts_beside_the_field_and_lists_sweep_datasets_apart(lab):
    with chromium_page(WIDE) as page:
        open_page(page, lab, "/ui/analysis")
        page.wait_for_selector("#cohorts option")
        page.select_option("#source", "virtual")
        mixed = "#dataset-form [data-error-for='cohorts']"
        page.wait_for_function(f"document.querySelector(\"{mixed}\").textContent.includes('come from 2 cohorts')")
        assert "cohort A (seed 1)" in page.inner_text(mixed) and "sweep 9 point 1" in page.inner_text(mixed)
        page.select_option("#cohorts", [str(lab.cohorts[0])])
        page.wait_for_function("document.getElementById('preview-origins')?.textContent.includes('cohort A')")
        page.wait_for_function(f"document.querySelector(\"{mixed}\").textContent === ''")
        assert "sweep 9" not in page.inner_text("#preview-origins")
        page.select_option("#cohorts", [])
        page.check("#mix")  # asked for: allowed
        page.wait_for_function(f"document.querySelector(\"{mixed}\").textContent === ''")
        swept = page.locator("#sweep-datasets tbody tr")
        assert swept.count() == 1 and "sweep 9 point 1" in swept.inner_text()
        assert page.locator("#datasets tbody tr").count() == 0  # listed apart


def test_new_protocol_refuses_no_tasks_and_saves_one(lab):
    with chromium_page(WIDE) as page:
        open_page(page, lab, "/ui/tasks")
        page.wait_for_selector("#all-tasks tbody tr")
        page.click("#start-protocol")
        assert page.input_value("#protocol-name") == "" and page.locator("#protocol-tasks li").count() == 0
        assert page.is_disabled("#save-protocol")  # nothing stored to update yet
        page.fill("#protocol-name", "browser-made")
        page.click("#new-protocol")
        err = page.locator("#protocol-form [data-error-for='task_ids']")
        page.wait_for_function("document.querySelector(\"#protocol-form [data-error-for='task_ids']\").textContent")
        assert "at least one task" in err.inner_text()
        page.locator("#all-tasks tbody tr").first.locator("button", has_text="add").click()
        page.click("#new-protocol")
        page.wait_for_function("document.getElementById('status').textContent.includes('saved with 1 tasks')")
    made = [p for p in lab.op.get("/api/protocols").json() if p["name"] == "browser-made"]
    assert len(made) == 1 and len(made[0]["task_ids"]) == 1


def test_the_workspace_page_asks_before_saved_tasks_would_no_longer_fit(lab):
    before = lab.op.get("/api/workspace").json()
    asked = []
    with chromium_page(WIDE) as page:
        open_page(page, lab, "/ui/workspace")
        page.wait_for_function("document.getElementById('x_min').value !== ''")
        page.fill("#x_min", "-60")  # the default tasks reach x = −80 mm
        page.once("dialog", lambda d: (asked.append(d.message), d.dismiss()))
        page.click("#save")
        page.wait_for_function("document.getElementById('status').textContent.includes('Not saved')")
        assert lab.op.get("/api/workspace").json() == before  # nothing stored
        page.once("dialog", lambda d: (asked.append(d.message), d.accept()))
        page.click("#save")
        page.wait_for_function("document.getElementById('status').textContent.includes('no longer fit')")
    assert len(asked) == 2 and "would no longer fit" in asked[0] and "#" in asked[0]
    assert lab.op.get("/api/workspace").json()["x_min"] == pytest.approx(-0.06)
    r = lab.op.put("/api/workspace", params={"confirm": "true"}, json=DEFAULT_WORKSPACE.to_dict())
    assert r.status_code == 200 and r.json()["tasks_outside"] == []


def test_trials_newest_first_with_reason_session_and_flags_in_words_and_the_cohort_job_reattaches(lab):
    # a cohort job started elsewhere (the default protocol: minutes of work; it is cancelled here)
    job = lab.op.post("/api/simulate", json={"subjects": 12, "seed": 5, "workers": 1}).json()["job"]
    with chromium_page(WIDE) as page:
        open_page(page, lab, "/ui/trials")
        page.wait_for_selector("#trials tbody tr")
        ids = [int(x) for x in page.locator("#trials tbody tr").evaluate_all("rs => rs.map(r => r.dataset.id)")]
        assert ids == sorted(ids, reverse=True) and ids[0] >= lab.ids[-1]  # the newest first
        row = page.locator(f"#trials tbody tr[data-id='{lab.ids[-1]}']")
        assert row.locator("td.reason").inner_text() == "paused by the operator"
        assert row.locator("td.session").inner_text().startswith("cohort ")
        assert row.locator("td.flags").inner_text() == "input paused, page reconnected"  # words, not codes
        assert "reconnected during the trial" in row.locator("td.flags").get_attribute("title")
        # the cohort job started elsewhere: its progress here, and Cancel beside it
        cancel = page.locator("#cohort-form button.job-cancel")
        cancel.wait_for()
        cancel.click()
        page.wait_for_function("document.getElementById('cohort-message').textContent === 'cancelled'")
        screenshot(page, "trials-newest-first")
    assert lab.op.get(f"/api/jobs/{job}").json()["status"] == "cancelled"


def test_sweeps_page_refuses_bad_lists_mm_ranges_and_b_beside_the_fields_and_reattaches(lab):
    with chromium_page(WIDE) as page:
        open_page(page, lab, "/ui/sweeps")
        page.wait_for_function("document.querySelector('[data-range-for=\"tube_radius\"]').textContent === '0.1–10 mm'")
        for radius, boot, words in (
            ("0.3,, 0.8", "200", "empty entry"),
            ("20", "200", "outside 0.1–10 mm"),
            ("1", "5", "from 100 to 10000"),
        ):
            page.fill("#sweep-radius", radius)
            page.fill("#sweep-boot", boot)
            page.click("#start-sweep")
            field = "tube_radius" if boot == "200" else "n_boot"
            sel = f"#sweep-form [data-error-for='{field}']"
            page.wait_for_function(f'document.querySelector("{sel}").textContent.length > 0')
            assert words in page.inner_text(sel), page.inner_text(sel)
        assert lab.op.get("/api/sweeps").json() == []  # nothing started
        started = lab.op.post(
            "/api/sweeps",
            json={
                "seeds": [1, 2],
                "subjects": 6,  # the default protocol: minutes
                "classifiers": ["baseline"],
                "n_boot": 100,
            },
        ).json()
        page.reload()
        cancel = page.locator("#sweep-form button.job-cancel")
        cancel.wait_for()
        cancel.click()
        page.wait_for_function("document.getElementById('sweep-message').textContent === 'cancelled'")
    assert lab.op.get(f"/api/jobs/{started['job']}").json()["status"] == "cancelled"


def test_no_page_overflows_1280_px_and_each_has_the_icon(lab):
    over = {}
    with chromium_page(WIDE) as page:
        open_page(page, lab, "/")
        for path in [*PAGES, f"/ui/trial?id={lab.ids[-1]}"]:
            page.goto(lab.base_url + path)
            page.wait_for_load_state("networkidle")
            over[path] = page.evaluate("document.documentElement.scrollWidth - document.documentElement.clientWidth")
            assert page.locator("link[rel=icon]").count() == 1, path
    assert {p: px for p, px in over.items() if px > 0} == {}
