import time
from pathlib import Path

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
    with live_server(tmp_path, wait_servo=False, prewarm=True) as proc:
        seen, deadline = [], time.monotonic() + 120
        while time.monotonic() < deadline:
            seen.append(httpx.get(proc.base_url + "/api/health").json()["servo"])
            if seen[-1] == "warm":
                break
            time.sleep(0.05)
    assert seen[0] == "warming" and seen[-1] == "warm" and set(seen) <= {"warm", "warming"}, seen


def test_a_server_started_with_servo_prewarm_0_warms_no_servo_process_and_health_says_cold(tmp_path):
    """ACLAB_SERVO_PREWARM=0 (a station that only analyses; the suite's servers that run no trial): no servo
    process is spawned at start-up — none among the server's children after a second — and health says
    "cold" (the next trial starts one and waits for its warm-up: tests/unit/test_servo_process.py)."""
    with live_server(tmp_path, wait_servo=False, prewarm=False) as proc:
        time.sleep(1.0)  # a spare would be spawned within ms of the start-up
        assert httpx.get(proc.base_url + "/api/health").json()["servo"] == "cold"
        children = [p for p in Path("/proc").iterdir() if p.name.isdigit() and _ppid(p) == proc.pid]
        cmdlines = [(p / "cmdline").read_bytes().replace(b"\0", b" ") for p in children]
        assert not any(b"spawn_main" in c for c in cmdlines), cmdlines  # a spare would be a spawned child


def _ppid(p: Path) -> int | None:
    try:
        return int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None
