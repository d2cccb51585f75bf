"""The operator console: live sessions, the strip chart of a running trial, loop health, and the buttons."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import httpx
import pytest
import websockets

from tests.api.test_runner_fixtures import make_session
from tests.support import chromium_page, operator_client, operator_login, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def hold_pointer(base, sess, cookie, target, stop: threading.Event):
    async def run():
        url = base.replace("http://", "ws://") + f"/ws/s/{sess['token']}/pointer"
        async with websockets.connect(url, additional_headers={"Cookie": cookie}) as w:
            seq = 0
            while not stop.is_set():
                await w.send(json.dumps({"type": "pointer", "samples": [[seq, seq * 8.0, *target]]}))
                seq += 1
                await asyncio.sleep(0.008)

    asyncio.run(run())


def enabled(page) -> set[str]:
    """The console's control buttons that are enabled now."""
    return set(
        page.evaluate(
            "['start', 'pause', 'resume', 'skip-rest', 'abort'].filter(n => !document.getElementById('btn-' + n).disabled)"
        )
    )


def test_console_starts_watches_pauses_resumes_and_aborts_a_session(server):
    base = server.base_url
    with operator_client(base) as op:
        sess = make_session(op, kinds=("path", "path"))
    stop = threading.Event()
    with chromium_page((1400, 1000)) as page, httpx.Client(base_url=base, timeout=30) as subj:
        operator_login(page, base)
        page.goto(base + "/ui/console")
        row = page.locator(f"#sessions tr[data-id='{sess['id']}']")
        assert row.locator("td.subject").inner_text().startswith("S")  # names first: the subject's code
        assert row.locator("td.protocol").inner_text().startswith("runner-")  # and the protocol's name
        row.locator("button.select").click()
        page.wait_for_function("document.getElementById('sel-state')?.textContent === 'waiting'")
        assert enabled(page) == {"start", "abort"}  # only what the state allows
        assert page.inner_text("#sel-progress") == "task 1 of 2 (path-following)"  # one count, as the subject's
        page.fill("#rest-s", "1")
        page.click("#btn-start")
        page.wait_for_function("document.getElementById('sel-state')?.textContent === 'instructions'")
        # the subject starts a trial and pushes 4 mm beyond the tube edge
        subj.get(sess["link"])
        subj.post(f"/api/s/{sess['token']}/begin")
        assert subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0}).json()["state"] == "running"
        cookie = "; ".join(f"{k}={v}" for k, v in subj.cookies.items())
        pusher = threading.Thread(target=hold_pointer, args=(base, sess, cookie, (-0.015, -0.024), stop))
        pusher.start()
        try:
            page.wait_for_function("document.getElementById('sel-state')?.textContent === 'running'")
            page.wait_for_function(
                "document.getElementById('h-m')?.textContent.startsWith('m 0.99') || "
                "document.getElementById('h-m')?.textContent.startsWith('m 1.00')",
                timeout=15000,
            )
            time.sleep(1.5)
            samples, cols = page.evaluate("[aclabConsole.samples(), aclabConsole.cols().samples]")
            assert len(samples) > 30 and max(r[cols["f"]] for r in samples) > 0.2  # |f| seen live
            assert max(r[cols["pen"]] for r in samples) > 5e-4  # penetration
            assert "misses" in page.inner_text("#h-miss") and "Hz" in page.inner_text("#h-rate")
            rate = float(page.inner_text("#h-rate").split()[2])
            assert rate > 60  # ~125 Hz pushed
            # the chart has drawn: the |f| pane (top quarter) contains red strokes
            red = page.evaluate("""(() => { const c = document.getElementById('chart'), g = c.getContext('2d');
                const d = g.getImageData(70, 0, c.width - 80, c.height / 4).data; let n = 0;
                for (let i = 0; i < d.length; i += 4) if (d[i] > 150 && d[i + 1] < 80 && d[i + 2] < 80) n++;
                return n; })()""")
            assert red > 50
            assert enabled(page) == {"pause", "abort"}
            axis = page.evaluate("aclabConsole.axis")  # the strip chart's time axis: ticks every second, 2 s labels
            assert axis == {"y": axis["y"], "ticks": 11, "labels": 6} and 0 < axis["y"] < 440
            ink = page.evaluate(f"""(() => {{ const c = document.getElementById('chart'), g = c.getContext('2d');
                const d = g.getImageData(70, {axis["y"]} + 8, c.width - 80, 12).data; let n = 0;
                for (let i = 3; i < d.length; i += 4) if (d[i] > 100) n++; return n; }})()""")
            assert ink > 40  # its labels are drawn under the panes
            assert "updates/s" in page.inner_text("#q-live")  # live input quality
            # and what the servo loop itself got (published by the servo process, ~125 updates/s pushed)
            page.wait_for_function("document.getElementById('q-servo')?.textContent.includes('servo loop got')")
            servo = page.inner_text("#q-servo")
            assert float(servo.split("median ")[1].split()[0]) > 20 and "rate-limited jumps" in servo, servo
            screenshot(page, "runner-console")
            asked = []
            page.once("dialog", lambda d: (asked.append(d.message), d.dismiss()))
            page.click("#btn-pause")  # dismissed: nothing happens
            time.sleep(0.5)
            assert page.inner_text("#sel-state") == "running"
            page.once("dialog", lambda d: (asked.append(d.message), d.accept()))
            page.click("#btn-pause")
            page.wait_for_function("document.getElementById('sel-state')?.textContent === 'paused'")
            assert len(asked) == 2 and "aborted" in asked[0] and "re-run" in asked[0] and "task 1 of 2" in asked[0]
            page.wait_for_function("document.getElementById('q-last')?.textContent.includes('paused by the operator')")
        finally:
            stop.set()
            pusher.join(5)
        assert enabled(page) == {"resume", "abort"}
        page.click("#btn-resume")
        page.wait_for_function("document.getElementById('sel-state')?.textContent === 'instructions'")
        assert enabled(page) == {"pause", "abort"}
        page.click("#btn-abort")
        page.wait_for_function("document.getElementById('sel-state')?.textContent === 'aborted'")
        assert enabled(page) == set()  # nothing more can be done with it
    with operator_client(base) as op:
        trials = op.get("/api/trials", params={"session_id": sess["id"]}).json()
        assert [t["status"] for t in trials] == ["aborted"]  # the paused trial is kept, marked
        assert trials[0]["params"]["end_reason"] == "paused by the operator" and trials[0]["n_samples"] > 0
        assert op.get(f"/api/sessions/{sess['id']}").json()["status"] == "aborted"
