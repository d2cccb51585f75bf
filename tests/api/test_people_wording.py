"""Refusals in people's words and one set of rules everywhere (issue 26 §3), against a real server: no regex
and no 2^63 in a 422's message, bounds in plain words; one bootstrap range for reports and sweeps; malformed
lists refused by the CLI; sessions on the LAN name of ACLAB_PUBLIC_URL, a loopback URL said to be one; a
friendly page for a link that no longer works; the favicon."""

from __future__ import annotations

import subprocess
import sys

import pytest

from backend.security.wording import people_msg
from models.evaluation.bootstrap import B_MAX, B_MIN
from tests.api.test_runner_fixtures import make_session
from tests.support import ROOT, live_server, operator_client

RUNS_TRIALS = False


def _detail(r, loc):
    assert r.status_code == 422, r.text
    d = [e for e in r.json()["detail"] if e["loc"] == loc]
    assert d, r.json()
    return d[0]["msg"]


def test_422_messages_are_words_not_regex_or_storage_limits(op):
    msg = _detail(op.post("/api/subjects", json={"code": "Anna Rossi"}), ["body", "code"])
    assert "letters, digits" in msg and "^" not in msg and "pattern" not in msg
    msg = _detail(op.post("/api/simulate", json={"subjects": 2, "seed": 2**63}), ["body", "seed"])
    assert msg == "is too large" and "922337" not in msg
    assert _detail(op.post("/api/simulate", json={"subjects": 0}), ["body", "subjects"]) == "must be at least 1"
    assert (
        _detail(op.post("/api/simulate", json={"subjects": "four"}), ["body", "subjects"]) == "must be a whole number"
    )
    assert _detail(op.post("/api/subjects", json={}), ["body", "code"]) == "is required"
    # the machine-readable parts stay for clients
    r = op.post("/api/subjects", json={"code": "a b"}).json()["detail"][0]
    assert r["type"] == "string_pattern_mismatch" and r["ctx"]["pattern"].startswith("^")


def test_wording_rules_one_by_one():
    assert people_msg({"type": "less_than_equal", "ctx": {"le": 2**63 - 1}, "msg": "x"}) == "is too large"
    assert people_msg({"type": "less_than_equal", "ctx": {"le": 0.02}, "msg": "x"}) == "must be at most 0.02"
    assert people_msg({"type": "greater_than", "ctx": {"gt": 0.0}, "msg": "x"}) == "must be more than 0"
    assert people_msg({"type": "too_short", "ctx": {"min_length": 1}, "msg": "x"}) == "needs at least 1 item(s)"
    assert people_msg({"type": "value_error", "msg": "Value error, no task 7"}) == "no task 7"
    assert people_msg({"type": "something_new", "msg": "as pydantic says"}) == "as pydantic says"


def test_one_bootstrap_range_for_reports_and_sweeps_and_zero_task_protocols_refused(op):
    for b in (B_MIN - 95, B_MAX + 1):  # 5: accepted by sweeps before
        msg = _detail(op.post("/api/sweeps", json={"n_boot": b, "subjects": 2}), ["body", "n_boot"])
        assert str(B_MIN if b < B_MIN else B_MAX) in msg
        assert _detail(op.post("/api/reports", json={"dataset_ids": [1], "boot": b}), ["body", "boot"])
    assert op.get("/api/sweeps").json() == []  # nothing stored
    msg = _detail(op.post("/api/protocols", json={"name": "nothing", "task_ids": []}), ["body", "task_ids"])
    assert "at least one task" in msg


def test_the_sweep_cli_refuses_a_list_with_an_empty_entry(tmp_path):
    from backend.cli.sweep import _list
    from backend.sweeps import SweepError

    for text, kind in (("300,,800", float), ("0.001,", float), ("1,,2", int), (" ", int)):
        with pytest.raises(SweepError, match="without empty entries"):
            _list(text, kind, "stiffness")
    assert _list("300, 800", float, "stiffness") == [300.0, 800.0]
    r = subprocess.run(  # and the command says so, exit code 2, before anything is stored
        [sys.executable, "-m", "backend.cli", "sweep", "--stiffness", "300,,800"],
        cwd=ROOT,
        env={"ACLAB_DATA_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "stiffness" in r.stderr and "empty entries" in r.stderr, r.stderr
    assert not (tmp_path / "aclab.db").exists()


def _qr(url: str, session_id: int) -> bytes:
    """segno's own SVG of `url`, made as the server makes it (backend/api/sessions.py session_qr)."""
    import io

    import segno

    buf = io.BytesIO()
    segno.make(url, error="m").save(
        buf, kind="svg", scale=4, border=2, xmldecl=False, title=f"aclab session {session_id}"
    )
    return buf.getvalue()


def test_links_on_the_lan_name_and_loopback_said_and_a_friendly_page_for_a_dead_link(op, server, tmp_path):
    sess = make_session(op, kinds=("path",))
    assert sess["url_loopback"] is True and sess["url"].startswith(server.base_url)  # 127.0.0.1: this computer only
    listed = next(s for s in op.get("/api/sessions").json() if s["id"] == sess["id"])
    assert listed["subject_code"].startswith("S") and listed["protocol_name"].startswith("runner-")  # names
    assert op.post(f"/api/sessions/{sess['id']}/revoke").status_code == 200
    r = op.get(sess["link"])
    assert r.status_code == 404 and r.headers["content-type"].startswith("text/html")
    assert "This link no longer works" in r.text and "revoked" in r.text and "detail" not in r.text
    fav = op.get("/favicon.ico")
    assert fav.status_code == 200 and fav.headers["content-type"].startswith("image/svg+xml")
    with live_server(tmp_path, {"ACLAB_PUBLIC_URL": "http://lab-pc.example:8000"}, wait_servo=False) as lab:
        with operator_client(lab.base_url) as lab_op:
            s2 = make_session(lab_op, kinds=("path",))
            assert s2["url"] == f"http://lab-pc.example:8000{s2['link']}" and s2["url_loopback"] is False
            qr = lab_op.get(f"/api/sessions/{s2['id']}/qr.svg")
            assert qr.status_code == 200 and qr.content == _qr(s2["url"], s2["id"])  # the code holds the LAN URL
