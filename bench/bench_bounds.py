"""Issue 24's figures on a real server (`aclab serve`, SQLite file): how fast a 200,000-item body is refused
and what another client sees meanwhile; how many guesses a spoofed X-Forwarded-For and a burst of 50 get
checked; whether a new session starts with 8 subject links opened and not started.

    .venv/bin/python bench/bench_bounds.py

bench/results/bounds.txt is this revision's output; bench/results/bounds_before.txt the same script with
backend/ and frontend/ checked out from main 1fee1e2 (before issue 24's fixes).  Status 0: the connection
was dropped.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import httpx  # noqa: E402

from bench.header import header  # noqa: E402
from tests.support import OPERATOR_PASSWORD, live_server, operator_client  # noqa: E402

N = 200_000


def huge_bodies(op: httpx.Client, base: str) -> None:
    tid = op.get("/api/tasks").json()[0]["id"]
    seen: list[tuple[int, float]] = []
    stop = threading.Event()

    def others():
        with httpx.Client(base_url=base, cookies=op.cookies, timeout=600) as c:
            k = 0
            while not stop.is_set():
                k += 1
                t0 = time.monotonic()
                try:
                    status = c.post("/api/subjects", json={"code": f"S-bench-{k}"}).status_code
                except httpx.HTTPError:  # the connection dropped: counted as status 0
                    status = 0
                seen.append((status, time.monotonic() - t0))
                time.sleep(0.1)

    th = threading.Thread(target=others)
    th.start()
    print("200,000-item bodies (compact JSON, < 1 MiB), another client creating subjects meanwhile:")
    for path, body in [
        ("/api/protocols", {"name": "huge", "task_ids": [tid] * N}),
        ("/api/evaluations", {"model_ids": [1] * N}),
        ("/api/datasets/preview", {"source": "virtual", "trial_ids": [1] * N}),
    ]:
        text = json.dumps(body, separators=(",", ":"))
        t0 = time.monotonic()
        r = op.post(path, content=text, headers={"content-type": "application/json"}, timeout=600)
        print(f"  POST {path:24s} {len(text) / 1e3:6.0f} kB → {r.status_code} in {time.monotonic() - t0:6.2f} s")
    stop.set()
    th.join()
    codes = sorted({c for c, _ in seen})
    print(
        f"  the other client: {len(seen)} requests, statuses {codes}, max {max(s for _, s in seen):.2f} s, "
        f"median {statistics.median(s for _, s in seen):.3f} s"
    )


def guesses(base: str) -> None:
    time.sleep(2.0)
    with httpx.Client(base_url=base) as c:
        t0 = time.monotonic()
        codes = [
            c.post(
                "/api/auth/login", json={"password": f"g{i}"}, headers={"X-Forwarded-For": f"10.0.{i}.1"}
            ).status_code
            for i in range(40)
        ]
    print(
        f"spoofed X-Forwarded-For from loopback: {codes.count(401)} of 40 guesses checked "
        f"({codes.count(429)} × 429) in {time.monotonic() - t0:.1f} s"
    )
    _clear(base)
    clients = [httpx.Client(base_url=base, timeout=60) for _ in range(50)]
    barrier = threading.Barrier(50)

    def guess(i):
        barrier.wait()
        return clients[i].post("/api/auth/login", json={"password": f"b{i}"}).status_code

    t0 = time.monotonic()
    with ThreadPoolExecutor(50) as pool:
        codes = list(pool.map(guess, range(50)))
    print(
        f"burst of 50 wrong passwords at once: {codes.count(401)} checked, {codes.count(429)} × 429, "
        f"in {time.monotonic() - t0:.1f} s"
    )
    for c in clients:
        c.close()
    _clear(base)


def _clear(base: str) -> None:
    for _ in range(60):
        r = httpx.post(base + "/api/auth/login", json={"password": OPERATOR_PASSWORD})
        if r.status_code == 200:
            return
        time.sleep(int(r.headers.get("retry-after", "1")))


def links(op: httpx.Client, base: str) -> None:
    made = []
    for i in range(9):
        subj = op.post("/api/subjects", json={"code": f"S-link-{i}"}).json()
        made.append(op.post("/api/sessions", json={"subject_id": subj["id"], "protocol_id": 1}).json())
    for s in made[:8]:
        with httpx.Client(base_url=base) as c:
            c.get(s["link"])
            c.get(f"/api/s/{s['token']}/state")
    r = op.post(f"/api/sessions/{made[8]['id']}/start", json={"rest_s": 1})
    print(
        f"8 subject links opened, none started; a 9th session's start: {r.status_code} "
        f"{r.json().get('state') or r.json().get('detail')}"
    )


def main() -> None:
    print(header())
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp), wait_servo=False) as proc:
        op = operator_client(proc.base_url)
        huge_bodies(op, proc.base_url)
        guesses(proc.base_url)
        op = operator_client(proc.base_url)
        links(op, proc.base_url)


if __name__ == "__main__":
    main()
