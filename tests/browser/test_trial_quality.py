"""The input-quality record in the operator's pages (issues 13 and 15), in Debian's Chromium at 1400×900:
the trials page's quality filter (flagged / not flagged / any, kept in the address) narrows the list to the
flagged trials and shows each row's flags; the trial page shows the stored record as a table, and says so
for a virtual trial that has none.  Test setup writes the records straight into the database (no API path
sets them: the servo process does, at the end of a mouse trial).  Screenshots go to test-artifacts/."""

from __future__ import annotations

import pytest
from sqlalchemy.orm import Session

from backend.db.engine import get_engine
from backend.db.models import Trial
from backend.runner.input_health import flags_of
from tests.api.test_analysis import write_synthetic_store
from tests.support import chromium_page, live_server, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.usefixtures("one_chromium")]  # one browser launch

VIEW = (1400, 900)
LOADED_MACHINE_MS = 90_000


def _record(median, p5, gap, holds, jumps, misses, lag, reconnects) -> dict:
    rec = {
        "input": {
            "updates": 3000,
            "rate_median_hz": median,
            "rate_p5_hz": p5,
            "longest_gap_s": gap,
            "holds": holds,
            "jumps": jumps,
        },
        "loop": {"samples": 60000.0, "misses": misses, "lag_max": lag, "lag_p99": 0.0004},
        "reconnects": reconnects,
        "events": [],
        "settings": {"gap_s": 0.1, "v_max": 0.5},
    }
    rec["flags"] = flags_of(rec)
    return rec


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    data = tmp_path_factory.mktemp("aclab-quality-browser")
    with live_server(data) as proc:
        ids = write_synthetic_store(proc.database_url, trials_per_kind=2)["trial_ids"]  # 16 virtual trials
        records = {
            ids[1]: _record(58.2, 12.5, 0.2374, 2, 1, 3.0, 0.0612, 1),  # four flags
            ids[4]: _record(60.0, 47.0, 0.0512, 0, 1, 0.0, 0.0021, 0),  # a jump only
            ids[6]: _record(61.3, 55.9, 0.0318, 0, 0, 0.0, 0.0012, 0),
        }  # clean: not flagged
        with Session(get_engine(proc.database_url)) as s, s.begin():
            for tid, rec in records.items():
                t = s.get(Trial, tid)
                t.source, t.quality, t.flagged = "mouse", rec, bool(rec["flags"])
        yield proc, ids, records


def test_the_quality_filter_narrows_the_list_to_the_flagged_trials(store):
    proc, ids, records = store
    base = proc.base_url
    flagged = sorted(t for t, r in records.items() if r["flags"])
    assert records[ids[1]]["flags"] == ["input_gap", "jump", "low_rate", "loop_lag", "reconnect"]
    assert len(flagged) == 2 and len(ids) == 16
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        operator_login(page, base)
        page.goto(base + "/ui/trials")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–16 of 16'")
        page.select_option("#f-flagged", "true")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–2 of 2'")
        rows = page.locator("#trials tbody tr")
        assert [int(r) for r in rows.evaluate_all("rs => rs.map(r => r.dataset.id)")] == flagged[::-1]  # newest first
        words = {f: d["label"] for f, d in page.request.get(base + "/api/contract").json()["quality_flags"].items()}
        assert page.locator("#trials tbody td.flags").all_inner_texts() == [
            ", ".join(words[f] for f in records[t]["flags"]) for t in flagged[::-1]
        ]  # the flags in words
        assert page.locator("#trials tbody td.flags").first.get_attribute("data-flags") == ",".join(
            records[flagged[-1]]["flags"]
        )
        assert "flagged=true" in page.url
        screenshot(page, "quality-trials-flagged")
        page.reload()  # the filter lives in the address
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–2 of 2'")
        assert page.input_value("#f-flagged") == "true"
        page.select_option("#f-flagged", "false")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–14 of 14'")
        shown = [int(r) for r in rows.evaluate_all("rs => rs.map(r => r.dataset.id)")]
        assert shown == [t for t in ids if t not in flagged][::-1]  # newest first
        assert set(page.locator("#trials tbody td.flags").all_inner_texts()) == {""}
        page.select_option("#f-source", "mouse")  # combined with another filter: the clean mouse trial
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–1 of 1'")
        assert rows.first.get_attribute("data-id") == str(ids[6])
        page.select_option("#f-flagged", "")
        page.wait_for_function("document.getElementById('page-info')?.textContent === 'trials 1–3 of 3'")
        assert "flagged=" not in page.url and "source=mouse" in page.url


def _quality_table(page) -> dict[str, str]:
    rows = page.locator("#quality tbody tr")
    return {r.locator("th").inner_text(): r.locator("td").inner_text() for r in rows.all()}


def test_the_trial_page_shows_the_stored_quality_record(store):
    proc, ids, records = store
    base = proc.base_url
    tid = ids[1]
    with chromium_page(VIEW) as page:
        page.set_default_timeout(LOADED_MACHINE_MS)
        operator_login(page, base)
        stored = page.request.get(f"{base}/api/trials/{tid}").json()["quality"]
        assert stored == records[tid]  # what the database holds, through the API
        page.goto(f"{base}/ui/trial?id={tid}")
        page.wait_for_selector("#quality tbody tr")
        inp, loop = stored["input"], stored["loop"]
        assert _quality_table(page) == {
            "distinct input updates/s, median": f"{inp['rate_median_hz']:.1f}",
            "distinct input updates/s, 5th percentile": f"{inp['rate_p5_hz']:.1f}",
            "longest input gap [ms]": f"{1e3 * inp['longest_gap_s']:.1f}",
            "holds": str(inp["holds"]),
            "rate-limited jumps": str(inp["jumps"]),
            "servo loop misses": f"{loop['misses']:.0f}",
            "servo loop max lag [ms]": f"{1e3 * loop['lag_max']:.2f}",
            "reconnects": str(stored["reconnects"]),
            "flags": ", ".join(stored["flags"]),
        }
        assert _quality_table(page)["longest input gap [ms]"] == "237.4"  # SI stored, ms shown
        assert page.inner_text("#quality-info").startswith("Flagged")
        page.wait_for_selector("#task-plot polyline.tip-path")
        screenshot(page, "quality-trial")

        page.goto(f"{base}/ui/trial?id={ids[6]}")  # a clean record: no flags
        page.wait_for_selector("#quality tbody tr")
        assert _quality_table(page)["flags"] == "none" and page.inner_text("#quality-info") == "No flags."

        page.goto(f"{base}/ui/trial?id={ids[0]}")  # a virtual trial has no record
        page.wait_for_function("document.getElementById('quality-info')?.textContent.length > 0")
        assert "Virtual trials have no input-quality record" in page.inner_text("#quality-info")
        assert page.locator("#quality tbody tr").count() == 0 and page.is_hidden("#quality")
