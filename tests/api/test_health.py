import time

import httpx

from tests.support import live_server


def test_health_and_start_page(server):
    r = httpx.get(server.base_url + "/api/health")
    assert r.status_code == 200 and r.json()["status"] == "ok"
    r = httpx.get(server.base_url + "/")
    assert r.status_code == 200 and "aclab" in r.text


def test_the_server_answers_while_its_first_servo_process_warms_up_and_health_says_when_it_is_warm(tmp_path):
    """The first servo process warms up in the background (seconds of imports and kernel loads), not before
    the server answers: health reports "warming" until a spare is ready, then "warm"."""
    with live_server(tmp_path, wait_servo=False) as proc:
        seen, deadline = [], time.monotonic() + 120
        while time.monotonic() < deadline:
            seen.append(httpx.get(proc.base_url + "/api/health").json()["servo"])
            if seen[-1] == "warm":
                break
            time.sleep(0.05)
    assert seen[0] == "warming" and seen[-1] == "warm" and set(seen) <= {"warm", "warming"}, seen
