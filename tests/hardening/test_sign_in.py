"""Issue 14, sign-in and links: no rate limit (50 wrong logins in 3.7 s), 1-character passwords, the dev
password served on 0.0.0.0, cookies surviving a password change, a row per anonymous GET /s/{token},
tokens in the access log, links that never expire."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from backend.security.ratelimit import LoginThrottle
from tests.support import OPERATOR_PASSWORD, ROOT, operator_client

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)


def _cli(args, data_dir, stdin=None, env_extra=None, timeout=120):
    import os

    env = dict(os.environ, ACLAB_DATA_DIR=str(data_dir))
    env.pop("ACLAB_OPERATOR_PASSWORD", None)
    env.pop("DATABASE_URL", None)
    env.update(env_extra or {})
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", *args],
        env=env,
        cwd=ROOT,
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_wrong_passwords_back_off_with_429_per_client():
    now = [0.0]
    t = LoginThrottle(free=5, clock=lambda: now[0])
    for _ in range(5):
        assert t.begin("a") == 0
        t.failed("a")
    assert t.begin("a") == pytest.approx(1.0) and t.wait_s("b") == 0  # another client is unaffected
    assert t.wait_s("a") == pytest.approx(1.0)  # a refused attempt is not counted
    now[0] += 1.0
    assert t.begin("a") == 0
    t.failed("a")
    assert t.wait_s("a") == pytest.approx(2.0)  # doubles
    t.succeeded("a")
    assert t.wait_s("a") == 0


def test_concurrent_attempts_are_checked_and_counted_at_once():
    """Issue 24: 50 guesses at once got 21 checked — each read "go ahead" before any had failed.  begin()
    counts the attempt in the same step as the check, so exactly `free` pass however they interleave."""
    import threading

    t, barrier, passed = LoginThrottle(free=5), threading.Barrier(50), []

    def attempt():
        barrier.wait()
        if t.begin("a") == 0:
            passed.append(1)
            time.sleep(0.05)  # the password check (scrypt) of the attempts let through
            t.failed("a")

    threads = [threading.Thread(target=attempt) for _ in range(50)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(passed) == 5


def test_login_flood_is_throttled_and_the_right_password_waits_too(server):
    codes = [
        httpx.post(server.base_url + "/api/auth/login", json={"password": f"guess-{i}"}).status_code for i in range(12)
    ]
    assert codes[:5] == [401] * 5 and codes.count(429) >= 6, codes
    # the right password during the back-off is refused too: sent at once after a 429 that asks for ≥ 2 s
    # (on a loaded machine the 12 guesses above may outlast the first 1 s back-off)
    with httpx.Client(base_url=server.base_url) as c:
        for _ in range(20):
            r = c.post("/api/auth/login", json={"password": "still-guessing"})
            if r.status_code == 429 and int(r.headers["retry-after"]) >= 2:
                break
            time.sleep(int(r.headers.get("retry-after", "0")))
        r = c.post("/api/auth/login", json={"password": OPERATOR_PASSWORD})
    assert r.status_code == 429 and int(r.headers["retry-after"]) >= 1 and "try again" in r.json()["detail"]


def _wait_out_back_off(base: str, client: httpx.Client | None = None) -> None:
    """Sign in once (waiting out a back-off left by an earlier test): the address's record is clear."""
    c = client or httpx.Client(base_url=base)
    for _ in range(30):
        r = c.post(base + "/api/auth/login", json={"password": OPERATOR_PASSWORD})
        if r.status_code == 200:
            break
        time.sleep(int(r.headers.get("retry-after", "1")))
    assert r.status_code == 200, r.text
    if client is None:
        c.close()


def _allowed(free: int, elapsed_s: float) -> int:
    """Wrong passwords one key may have checked within `elapsed_s`: `free`, then one after each back-off
    (1 s, 2 s, 4 s, … after the previous failure)."""
    extra, waited = 0, 0.0
    while waited + 2.0**extra <= elapsed_s:
        waited += 2.0**extra
        extra += 1
    return free + extra


def test_a_spoofed_forwarded_for_does_not_skip_the_back_off(server):
    """Issue 24: from loopback, X-Forwarded-For was believed (uvicorn's default), so a new header per guess
    got every guess checked (40 of 40).  Without ACLAB_TRUSTED_PROXIES the peer address counts."""
    _wait_out_back_off(server.base_url)
    t0, codes = time.monotonic(), []
    with httpx.Client(base_url=server.base_url) as c:
        for i in range(20):
            r = c.post("/api/auth/login", json={"password": f"guess-{i}"}, headers={"X-Forwarded-For": f"10.7.{i}.1"})
            codes.append(r.status_code)
    checked = codes.count(401)
    print(f"spoofed X-Forwarded-For: {checked} of 20 guesses checked in {time.monotonic() - t0:.1f} s")
    assert checked <= _allowed(5, time.monotonic() - t0) and codes.count(429) >= 20 - checked


def test_trusted_proxies_are_only_the_configured_ones():
    from backend.cli.serve import proxy_options
    from backend.config import get_settings

    assert proxy_options(get_settings()) == {"proxy_headers": False}
    assert proxy_options(get_settings(trusted_proxies="10.0.0.2, 192.168.0.0/24")) == {
        "proxy_headers": True,
        "forwarded_allow_ips": ["10.0.0.2", "192.168.0.0/24"],
    }


def test_a_burst_of_50_guesses_has_only_the_free_ones_checked(server):
    """Issue 24: 50 guesses at once had 21 checked (each passed the check before any had failed)."""
    _wait_out_back_off(server.base_url)
    clients = [httpx.Client(base_url=server.base_url, timeout=60) for _ in range(50)]
    barrier = threading.Barrier(50)

    def guess(i):
        barrier.wait()
        return clients[i].post("/api/auth/login", json={"password": f"burst-{i}"}).status_code

    t0 = time.monotonic()
    with ThreadPoolExecutor(50) as pool:
        codes = list(pool.map(guess, range(50)))
    elapsed = time.monotonic() - t0
    for c in clients:
        c.close()
    checked = codes.count(401)
    print(f"burst of 50 at once: {checked} guesses checked, {codes.count(429)} × 429 in {elapsed:.1f} s")
    assert set(codes) <= {401, 429} and checked <= _allowed(5, elapsed)


def test_a_browser_that_signed_in_before_is_not_locked_out_by_others(server):
    """Others' wrong passwords from the same address put the address in back-off; the operator's browser,
    which signed in before (its device cookie), signs in at once.  A browser that never did waits (the
    documented trade-off, docs/security.md)."""
    operator = httpx.Client(base_url=server.base_url)
    _wait_out_back_off(server.base_url, operator)
    assert "aclab_device" in operator.cookies
    with httpx.Client(base_url=server.base_url) as attacker:
        codes = [attacker.post("/api/auth/login", json={"password": f"x-{i}"}).status_code for i in range(12)]
    assert codes.count(429) >= 6
    r = operator.post("/api/auth/login", json={"password": OPERATOR_PASSWORD})
    assert r.status_code == 200, r.text
    with httpx.Client(base_url=server.base_url) as fresh:
        assert fresh.post("/api/auth/login", json={"password": OPERATOR_PASSWORD}).status_code == 429
    # the device cookie is its own bucket: wrong passwords with it back off too
    codes = [operator.post("/api/auth/login", json={"password": f"y-{i}"}).status_code for i in range(8)]
    assert codes[:5] == [401] * 5 and 429 in codes[5:]
    operator.close()
    _wait_out_back_off(server.base_url)  # the address's record clear again for the tests that follow


def test_password_policy_cli_and_env(tmp_path):
    r = _cli(["create-operator", "--password-stdin"], tmp_path, stdin=" " * 6 + "\n")
    assert r.returncode == 2 and "at least 12 characters" in r.stderr
    r = _cli(["create-operator", "--password-stdin"], tmp_path, stdin="x\n")
    assert r.returncode == 2 and "at least 12 characters" in r.stderr
    r = _cli(["init-db"], tmp_path / "env", env_extra={"ACLAB_OPERATOR_PASSWORD": "x"})
    assert r.returncode == 2 and "ACLAB_OPERATOR_PASSWORD" in r.stderr and "12 characters" in r.stderr
    r = _cli(["serve", "--port", "1"], tmp_path / "env2", env_extra={"ACLAB_OPERATOR_PASSWORD": "short"})
    assert r.returncode == 2 and "12 characters" in r.stderr


def test_dev_password_refused_off_loopback(tmp_path):
    from backend.cli.db import DEV_PASSWORD

    assert len(DEV_PASSWORD) >= 12
    assert _cli(["init-db", "--dev-operator"], tmp_path).returncode == 0
    r = _cli(["serve", "--host", "0.0.0.0", "--port", "1"], tmp_path)
    assert r.returncode == 2 and "development password" in r.stderr and "0.0.0.0" in r.stderr


def test_docker_compose_has_no_default_password():
    text = (ROOT / "docker-compose.yml").read_text()
    assert "change-me" not in text and ":?" in text  # compose refuses to start without a password


def test_password_change_revokes_every_sign_in(server):
    c1 = operator_client(server.base_url)
    assert c1.get("/api/workspace").status_code == 200
    new = "a-brand-new-password"
    r = _cli(["create-operator", "--password-stdin"], server.data_dir, stdin=new + "\n")
    assert r.returncode == 0, r.stderr
    assert c1.get("/api/workspace").status_code == 401  # the old cookie is dead
    c2 = operator_client(server.base_url, password=new)
    assert c2.get("/api/workspace").status_code == 200
    r = _cli(["create-operator", "--password-stdin"], server.data_dir, stdin=OPERATOR_PASSWORD + "\n")
    assert r.returncode == 0 and c2.get("/api/workspace").status_code == 401
    c1.close(), c2.close()


def _count_tokens(db_file) -> int:
    con = sqlite3.connect(db_file)
    try:
        return con.execute("SELECT COUNT(*) FROM auth_tokens").fetchone()[0]
    finally:
        con.close()


def _session(op) -> dict:
    subj = op.post("/api/subjects", json={"code": f"S-link-{id(op) % 9999}-{len(op.get('/api/sessions').json())}"})
    assert subj.status_code == 201, subj.text
    r = op.post("/api/sessions", json={"subject_id": subj.json()["id"], "protocol_id": 1})
    assert r.status_code == 201, r.text
    return r.json()


def test_anonymous_link_opens_write_no_rows_and_tokens_stay_out_of_the_log(op, server):
    sess = _session(op)
    db_file = server.data_dir / "aclab.db"
    before = _count_tokens(db_file)
    for _ in range(20):
        assert httpx.get(server.base_url + f"/api/s/{sess['token']}/session").status_code == 200
    r = httpx.get(server.base_url + sess["link"])
    assert r.status_code == 200 and "aclab_subject=" in r.headers["set-cookie"]
    assert _count_tokens(db_file) == before
    with httpx.Client(base_url=server.base_url) as c:  # the cookie still works as a subject grant
        c.get(sess["link"])
        assert c.get("/api/auth/me").json() == {"role": "subject", "session_id": sess["id"]}
    log = (server.data_dir / "server.log").read_text(errors="replace")
    assert "/api/s/" in log and sess["token"] not in log


def test_links_expire_and_can_be_revoked(op, server):
    sess = _session(op)
    url = server.base_url + f"/api/s/{sess['token']}/session"
    with httpx.Client() as subject:
        assert subject.get(url).status_code == 200
        r = op.post(f"/api/sessions/{sess['id']}/revoke")
        assert r.status_code == 200 and r.json()["status"] == "revoked"
        assert subject.get(url).status_code == 404  # the old link is dead
        assert subject.get(server.base_url + "/api/auth/me").status_code == 401  # and so is its cookie
    other = _session(op)
    assert other["link_expires_at"] is not None
    con = sqlite3.connect(server.data_dir / "aclab.db")
    con.execute("UPDATE sessions SET link_expires_at = '2000-01-01 00:00:00' WHERE id = ?", (other["id"],))
    con.commit()
    con.close()
    r = httpx.get(server.base_url + f"/api/s/{other['token']}/session")
    assert r.status_code == 404 and "expired" in r.json()["detail"]


def test_secure_cookies_when_configured_for_https(tmp_path):
    from fastapi import Response

    from backend import auth
    from backend.config import get_settings
    from backend.db import Database

    assert get_settings(https="1").https and not get_settings().https  # ACLAB_HTTPS=1
    db = Database(f"sqlite:///{tmp_path / 'https.db'}")
    db.startup()
    for secure in (True, False):
        resp = Response()
        with db.session() as s:
            auth.sign_in_operator(s, resp, secure=secure)
        cookie = resp.headers["set-cookie"].lower()
        assert ("secure" in cookie) == secure and "samesite=strict" in cookie and "httponly" in cookie
