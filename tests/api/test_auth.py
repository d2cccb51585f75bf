"""Auth against a real server: operator password (hashed), cookies, every operator endpoint guarded,
subject links scoped to one session, pages redirect to sign-in."""

from __future__ import annotations

import sqlite3

import httpx
import pytest

from backend.auth import hash_password, verify_password
from tests.support import OPERATOR_PASSWORD, operator_client

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)

# every operator endpoint of the store/service routers, with a body where one is needed
OPERATOR_ENDPOINTS = [
    ("GET", "/api/workspace"),
    ("PUT", "/api/workspace"),
    ("GET", "/api/tasks"),
    ("POST", "/api/tasks"),
    ("POST", "/api/tasks/preview"),
    ("GET", "/api/tasks/1"),
    ("PUT", "/api/tasks/1"),
    ("DELETE", "/api/tasks/1"),
    ("GET", "/api/protocols"),
    ("POST", "/api/protocols"),
    ("GET", "/api/protocols/1"),
    ("PUT", "/api/protocols/1"),
    ("DELETE", "/api/protocols/1"),
    ("GET", "/api/subjects"),
    ("POST", "/api/subjects"),
    ("GET", "/api/subjects/1"),
    ("PUT", "/api/subjects/1"),
    ("DELETE", "/api/subjects/1"),
    ("GET", "/api/sessions"),
    ("POST", "/api/sessions"),
    ("GET", "/api/sessions/1"),
    ("GET", "/api/trials"),
    ("GET", "/api/trials/1"),
    ("GET", "/api/trials/1/samples.csv"),
    ("GET", "/api/trials/1/samples.npz"),
    ("DELETE", "/api/trials/1"),
]


def test_password_hash_is_salted_scrypt():
    a, b = hash_password("secret-one-12"), hash_password("secret-one-12")
    assert a != b and a.startswith("scrypt$16384$8$1$")
    assert verify_password("secret-one-12", a) and verify_password("secret-one-12", b)
    assert not verify_password("secret-two-12", a) and not verify_password("secret-one-12", "garbage")


def test_operator_password_is_stored_hashed(server):
    con = sqlite3.connect(server.data_dir / "aclab.db")
    (stored,) = con.execute("SELECT password_hash FROM operators").fetchone()
    con.close()
    assert OPERATOR_PASSWORD not in stored and verify_password(OPERATOR_PASSWORD, stored)


def test_login_wrong_password_then_right_sets_http_only_cookie_and_logout_ends_it(server):
    with httpx.Client(base_url=server.base_url) as c:
        assert c.get("/api/auth/me").status_code == 401
        r = c.post("/api/auth/login", json={"password": "not-it"})
        assert r.status_code == 401 and "wrong password" in r.json()["detail"]
        r = c.post("/api/auth/login", json={})
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "password"]
        r = c.post("/api/auth/login", json={"password": OPERATOR_PASSWORD})
        assert r.status_code == 200 and r.json() == {"role": "operator", "session_id": None}
        cookie = r.headers["set-cookie"]
        assert "aclab_operator=" in cookie and "HttpOnly" in cookie and "samesite=strict" in cookie.lower()
        token = c.cookies["aclab_operator"]
        assert c.get("/api/auth/me").json()["role"] == "operator"
        assert c.get("/api/workspace").status_code == 200
        assert c.post("/api/auth/logout").status_code == 200
    # the old token is dead server-side even if a client kept it
    with httpx.Client(base_url=server.base_url, cookies={"aclab_operator": token}) as c:
        assert c.get("/api/workspace").status_code == 401


@pytest.mark.parametrize("method,path", OPERATOR_ENDPOINTS)
def test_every_operator_endpoint_needs_the_operator(server, method, path):
    r = httpx.request(method, server.base_url + path, json={})
    assert r.status_code == 401, (method, path, r.status_code)
    r = httpx.request(method, server.base_url + path, json={}, cookies={"aclab_operator": "forged"})
    assert r.status_code == 401


OPERATOR_PREFIXES = ("/api/workspace", "/api/tasks", "/api/protocols", "/api/subjects", "/api/sessions", "/api/trials")


def test_openapi_operator_routes_are_all_guarded(server):
    """Every route the service documents under the operator prefixes (whoever added it) answers 401."""
    import re

    paths = httpx.get(server.base_url + "/openapi.json").json()["paths"]
    routes = [
        (m.upper(), re.sub(r"\{[^}]+\}", "1", p))
        for p, ops in paths.items()
        if p.startswith(OPERATOR_PREFIXES)
        for m in ops
    ]
    assert set(OPERATOR_ENDPOINTS) <= set(routes)
    for method, path in routes:
        r = httpx.request(method, server.base_url + path, json={})
        assert r.status_code == 401, (method, path, r.status_code)


def test_subject_link_reaches_only_its_own_session(server):
    with operator_client(server.base_url) as op:
        protocol = op.get("/api/protocols").json()[0]["id"]
        s1 = op.post("/api/subjects", json={"code": "AUTH-S1"}).json()["id"]
        s2 = op.post("/api/subjects", json={"code": "AUTH-S2"}).json()["id"]
        a = op.post("/api/sessions", json={"subject_id": s1, "protocol_id": protocol}).json()
        b = op.post("/api/sessions", json={"subject_id": s2, "protocol_id": protocol}).json()
        assert a["link"] == f"/s/{a['token']}" and a["token"] != b["token"]
        assert op.get(f"/api/s/{b['token']}/session").status_code == 200  # the operator may look
        assert op.get("/api/auth/me").json()["role"] == "operator"  # and stays the operator
    with httpx.Client(base_url=server.base_url) as subj:
        r = subj.get(f"/api/s/{a['token']}/session")
        assert r.status_code == 200 and r.json()["session_id"] == a["id"] and r.json()["n_tasks"] == 20
        assert b["token"] not in r.text and "token" not in r.json()  # learns no other link
        assert "aclab_subject" in subj.cookies
        assert subj.get("/api/auth/me").json() == {"role": "subject", "session_id": a["id"]}
        assert subj.get("/api/s/not-a-token/session").status_code == 404
        for method, path in OPERATOR_ENDPOINTS:  # e.g. /api/sessions/{b}
            r = subj.request(method, path, json={})
            assert r.status_code == 403, (method, path, r.status_code)
        assert subj.get(f"/api/sessions/{b['id']}").status_code == 403
        assert subj.get("/ui/tasks", follow_redirects=False).status_code == 303
        # the next subject on the same computer opens its own link: the browser switches to that session
        r = subj.get(f"/api/s/{b['token']}/session")
        assert r.status_code == 200, (r.status_code, r.text)
        assert r.json()["session_id"] == b["id"]
        assert subj.get("/api/auth/me").json() == {"role": "subject", "session_id": b["id"]}


def test_pages_redirect_to_sign_in_and_serve_after_it(server):
    r = httpx.get(server.base_url + "/ui/tasks", follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/login?next=/ui/tasks"
    r = httpx.get(server.base_url + "/login")
    assert r.status_code == 200 and 'id="password"' in r.text
    assert httpx.get(server.base_url + "/ui/..%2Fapp").status_code == 404
    with operator_client(server.base_url) as op:
        r = op.get("/ui/tasks")
        assert r.status_code == 200 and "<html" in r.text.lower()
        assert op.get("/ui/no-such-page").status_code == 404
    docs = httpx.get(server.base_url + "/docs")
    assert docs.status_code == 200 and "https://" not in docs.text and "cdn" not in docs.text.lower()
    assert httpx.get(server.base_url + "/docs-assets/swagger-ui-bundle.js").status_code == 200
    assert "/api/tasks/{task_id}" in httpx.get(server.base_url + "/openapi.json").json()["paths"]


def _cli(args, data_dir, stdin=None, env_extra=None):
    import os
    import subprocess
    import sys

    from tests.support import ROOT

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
        timeout=120,
    )


@pytest.mark.slow
def test_cli_init_db_and_create_operator_then_sign_in(tmp_path):
    from tests.support import live_server

    assert "init-db" in _cli(["--help"], tmp_path).stdout
    r = _cli(["init-db"], tmp_path)
    assert r.returncode == 0 and "default workspace and protocol loaded" in r.stdout and "no operator" in r.stdout
    r = _cli(["create-operator", "--password-stdin"], tmp_path, stdin="short\n")
    assert r.returncode == 2 and "password" in r.stderr
    r = _cli(["create-operator", "--password-stdin"], tmp_path, stdin="cli-secret-1\n")
    assert r.returncode == 0 and "created" in r.stdout
    r = _cli(["init-db", "--dev-operator"], tmp_path)  # an operator exists: no dev password
    assert r.returncode == 0 and "sign in with" not in r.stdout and "loaded" not in r.stdout
    with live_server(
        tmp_path, extra_env={"ACLAB_OPERATOR_PASSWORD": "ignored-env"}, init=False, wait_servo=False
    ) as proc:
        assert httpx.post(proc.base_url + "/api/auth/login", json={"password": "ignored-env"}).status_code == 401
        assert httpx.post(proc.base_url + "/api/auth/login", json={"password": "cli-secret-1"}).status_code == 200


def test_cli_dev_operator_on_a_fresh_database(tmp_path):
    r = _cli(["init-db", "--dev-operator"], tmp_path)
    assert r.returncode == 0 and "sign in with the development password 'aclab-dev-password'" in r.stdout
    con = sqlite3.connect(tmp_path / "aclab.db")
    (stored,) = con.execute("SELECT password_hash FROM operators").fetchone()
    con.close()
    assert verify_password("aclab-dev-password", stored)


def test_expired_tokens_are_refused_and_forgotten_at_the_next_sign_in(tmp_path):
    from datetime import timedelta

    from fastapi import Response
    from sqlalchemy import select

    from backend import auth
    from backend.db import Database
    from backend.db.models import AuthToken, utcnow

    db = Database(f"sqlite:///{tmp_path / 'tok.db'}")
    db.startup()
    with db.session() as s:
        s.add(
            AuthToken(token_hash=auth._token_hash("old"), role="operator", expires_at=utcnow() - timedelta(seconds=1))
        )
        s.add(AuthToken(token_hash=auth._token_hash("live"), role="operator", expires_at=utcnow() + timedelta(hours=1)))
        s.commit()
        assert auth._lookup(s, "old", "operator") is None
        assert auth._lookup(s, "live", "operator") is not None
        assert auth._lookup(s, "live", "subject") is None  # a role is not interchangeable
        auth.sign_in_operator(s, Response())
        hashes = set(s.scalars(select(AuthToken.token_hash)))
    assert auth._token_hash("old") not in hashes and auth._token_hash("live") in hashes and len(hashes) == 2
