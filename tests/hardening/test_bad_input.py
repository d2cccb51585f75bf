"""Issue 14, bad input: each case answered 500 (or echoed megabytes) before the hardening; now 4xx."""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path

import httpx
import pytest

BIG = 2**63
RUNS_TRIALS = False  # no live trial: the server warms no servo process


def _raw(op, method, url, text):
    return op.request(
        method, url, content=text.encode("utf-8", "surrogatepass"), headers={"content-type": "application/json"}
    )


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_non_finite_numbers_in_an_invalid_field_422_also_anonymous(server, literal):
    r = httpx.post(
        server.base_url + "/api/auth/login",
        content=f'{{"password": {literal}}}',
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 422, r.text
    body = json.loads(r.text)  # strict JSON: no NaN literal in the answer
    assert body["detail"][0]["loc"] == ["body", "password"] and body["detail"][0]["type"]


def test_nan_in_operator_body_422(op):
    r = _raw(op, "POST", "/api/subjects", '{"code": "S-nan", "age_band": NaN}')
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "age_band"]


def test_lone_surrogate_422_and_nothing_stored(op):
    r = _raw(op, "POST", "/api/subjects", '{"code": "S-sur", "notes": "\\ud800"}')
    assert r.status_code == 422, r.text
    assert all(x["code"] != "S-sur" for x in op.get("/api/subjects").json())


@pytest.mark.parametrize(
    "url",
    [
        f"/api/trials/{BIG}",
        f"/api/sessions/{BIG}",
        f"/api/tasks/{BIG}",
        f"/api/subjects/{BIG}",
        f"/api/protocols/{BIG}",
        f"/api/trials?offset={BIG}",
        f"/api/trials?subject_id={BIG}",
        f"/api/datasets/{BIG}",
        f"/api/models/{BIG}",
    ],
)
def test_integers_beyond_int64_in_ids_and_queries(op, url):
    r = op.get(url)
    assert r.status_code in (404, 422), (url, r.status_code, r.text)


def test_integers_beyond_int64_in_task_ids(op):
    r = op.post("/api/protocols", json={"name": "huge", "task_ids": [BIG]})
    assert r.status_code in (404, 422), r.text
    r = op.post("/api/sessions", json={"subject_id": BIG, "protocol_id": 1})
    assert r.status_code in (404, 422), r.text


def test_odd_spec_key_422(op):
    r = op.post("/api/tasks/preview", json={"kind": "path", "spec": {"³": 1}})
    assert r.status_code == 422, r.text
    r = op.post("/api/tasks/preview", json={"kind": "path", "spec": {"start": {"\u00b2": 1}}})
    assert r.status_code == 422, r.text


def test_nul_byte_in_a_report_file_name_404(op, server, tmp_path):
    from sqlalchemy import create_engine, text

    folder = tmp_path / "rep"
    folder.mkdir()
    (folder / "index.html").write_text("<p>x</p>")
    eng = create_engine(server.database_url)
    with eng.begin() as c:
        rid = c.execute(
            text("INSERT INTO reports (title, meta, created_at) VALUES ('t', :m, CURRENT_TIMESTAMP) RETURNING id"),
            {"m": json.dumps({"status": "done", "files": {"folder": str(folder)}})},
        ).scalar()
    eng.dispose()
    assert op.get(f"/api/reports/{rid}/index.html").status_code == 200
    assert op.get(f"/api/reports/{rid}/a%00b").status_code == 404


def test_422_never_echoes_a_huge_input(server):
    r = httpx.post(server.base_url + "/api/auth/login", json={"password": "x" * 900_000})
    assert r.status_code == 422 and len(r.content) < 5000


def _peak_rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    raise AssertionError("no VmHWM")


def _post_streamed(base_url: str, path: str, total: int, declare: bool) -> tuple[bytes, int]:
    """Send `total` bytes to `path` (chunked, or with a declared Content-Length) while reading the answer."""
    host, port = base_url.rsplit("//", 1)[1].split(":")
    sock = socket.create_connection((host, int(port)), timeout=30)
    head = f"POST {path} HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: application/json\r\n"
    head += f"Content-Length: {total}\r\n\r\n" if declare else "Transfer-Encoding: chunked\r\n\r\n"
    sent = 0
    sock.sendall(head.encode())

    def pump():
        nonlocal sent
        chunk = b"[" + b"1," * (1 << 19)
        try:
            while sent < total:
                piece = chunk if declare else b"%x\r\n%s\r\n" % (len(chunk), chunk)
                sock.sendall(piece)
                sent += len(chunk)
        except OSError:
            pass

    t = threading.Thread(target=pump, daemon=True)
    t.start()
    answer = b""
    deadline = time.monotonic() + 60
    while b"\r\n\r\n" not in answer and time.monotonic() < deadline:
        try:
            part = sock.recv(65536)
        except OSError:
            break
        if not part:
            break
        answer += part
    sock.close()
    t.join(5)
    return answer, sent


@pytest.mark.parametrize("declare", [True, False], ids=["content-length", "chunked"])
@pytest.mark.parametrize("path", ["/api/auth/login", "/api/demo/hand"])
def test_200_mb_body_413_without_the_server_growing(server, path, declare):
    before = _peak_rss_kb(server.pid)
    answer, sent = _post_streamed(server.base_url, path, 200 * 2**20, declare)
    assert answer.startswith(b"HTTP/1.1 413"), answer[:200]
    assert sent < 200 * 2**20 or declare  # a streamed body is cut off, never read to the end
    grown_mb = (_peak_rss_kb(server.pid) - before) / 1024
    assert grown_mb < 40, f"server peak RSS grew {grown_mb:.0f} MB"
    assert httpx.get(server.base_url + "/api/health").status_code == 200


def test_security_headers(server):
    for url in ("/", "/api/health", "/static/console.js"):
        h = httpx.get(server.base_url + url).headers
        assert h["x-content-type-options"] == "nosniff" and h["referrer-policy"] == "no-referrer"
        assert h["x-frame-options"] == "SAMEORIGIN" and "frame-ancestors 'self'" in h["content-security-policy"]


def test_cross_origin_state_change_refused(op, server):
    other = "http://127.0.0.1:1"
    r = op.post("/api/subjects", json={"code": "S-csrf"}, headers={"Origin": other})
    assert r.status_code == 403 and "cross-origin" in r.json()["detail"]
    r = op.post("/api/subjects", json={"code": "S-csrf"}, headers={"Referer": other + "/evil.html"})
    assert r.status_code == 403
    assert all(x["code"] != "S-csrf" for x in op.get("/api/subjects").json())
    r = op.post("/api/subjects", json={"code": "S-csrf"}, headers={"Origin": server.base_url})
    assert r.status_code == 201
