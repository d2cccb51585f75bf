"""Two stations on one real PostgreSQL database (tests/pg.py), station B with a wall clock 40 s fast
(Debian's libfaketime preloaded into B, like a PC without NTP): the store decides (issue 24 §2, issue 29 §1).

* B's lease reaper leaves A's live trial alone (leases are the database's time, not B's) and A keeps
  recording through several of B's reaper passes;
* an abort on B reaches the trial running on A within a lease period: A stops recording, the trial ends as
  aborted with the reason, and A starts no new trial in the aborted session;
* station A dying mid-trial (its server and servo process killed, as a machine losing power): B ends the
  trial once the lease has expired on the database's clock — not earlier, whatever B's clock says —
  interrupted, with the end reason, lease columns cleared; the subject's page at the dead station says
  "this station stopped — reopen your link" and the same session resumes at B.

B runs no trial itself: under libfaketime with only the wall clock shifted, Python 3.11's time.sleep fails
with EINVAL (libfaketime issue 426: absolute clock_nanosleep on CLOCK_MONOTONIC), and shifting the monotonic
clock too hangs threading waits (issue 390) — the servo loop sleeps, so the trials run on A.

Deadlines come from the lease (ACLAB_TRIAL_LEASE_S, short here) and are waited for with retries, never as a
fixed sleep tighter than the work; the measured times are printed.
"""

from __future__ import annotations

import glob
import os
import signal
import time
from contextlib import ExitStack
from email.utils import parsedate_to_datetime

import httpx
import pytest
from sqlalchemy import create_engine, text

from backend.db.bootstrap import LEASE_EXPIRED
from backend.runner.session_store import ABORTED_ELSEWHERE
from tests.api.test_runner_fixtures import make_session
from tests.api.test_runner_integrity import wait_for
from tests.hardening.live import PointerDriver, start_live_trial
from tests.pg import init_lab_database
from tests.support import chromium_page, live_server, operator_client, start_together

pytestmark = pytest.mark.slow
LEASE_S = 8.0
SKEW = "+40s"


def _libfaketime() -> str:
    found = sorted(glob.glob("/usr/lib/*/faketime/libfaketime.so.1"))
    if not found:
        pytest.fail("libfaketime is missing: `make test` installs Debian's faketime package (make faketime)")
    return found[0]


@pytest.fixture(scope="module")
def stations(pg, tmp_path_factory):
    url = pg.new_database("stations")
    env = {"DATABASE_URL": url, "ACLAB_TRIAL_LEASE_S": str(LEASE_S)}
    skewed = {**env, "LD_PRELOAD": _libfaketime(), "FAKETIME": SKEW, "FAKETIME_DONT_FAKE_MONOTONIC": "1"}
    a_dir, b_dir = tmp_path_factory.mktemp("station-a"), tmp_path_factory.mktemp("station-b")
    init_lab_database(url, a_dir, env)
    with ExitStack() as stack:
        a, b = start_together(
            stack, live_server(a_dir, extra_env=env, init=False), live_server(b_dir, extra_env=skewed, init=False)
        )
        ca, cb = stack.enter_context(operator_client(a.base_url)), stack.enter_context(operator_client(b.base_url))
        yield {"url": url, "a": a, "b": b, "ca": ca, "cb": cb}


def _station_clock_offset(base) -> float:
    """The station's wall clock minus this machine's, s (uvicorn's Date header is the station's time)."""
    r = httpx.get(base + "/api/health")
    return parsedate_to_datetime(r.headers["date"]).timestamp() - time.time()


def test_a_station_with_a_fast_clock_leaves_the_others_trial_alone_and_its_abort_reaches_it(stations):
    ca, cb, a = stations["ca"], stations["cb"], stations["a"]
    assert _station_clock_offset(stations["b"].base_url) > 30  # B's clock really runs fast
    live = start_live_trial(a.base_url, ca)
    tid, sid = live["trial_id"], live["sess"]["id"]
    with PointerDriver(a.base_url, live) as drive:
        n0 = ca.get(f"/api/trials/{tid}").json()["n_samples"]
        time.sleep(LEASE_S + LEASE_S / 2)  # B's reaper runs every LEASE_S/4: six passes over A's lease
        tr = cb.get(f"/api/trials/{tid}").json()
        assert tr["status"] == "running" and tr["n_samples"] > n0 + 1000, tr  # still A's, still recording
        # B runs no trial of it (the store leases it to A)
        r = cb.post(f"/api/sessions/{sid}/pause")
        assert r.status_code == 409 and "another station" in r.json()["detail"], r.text
        # the operator aborts at B: the trial on A ends within a lease period
        t0 = time.monotonic()
        assert cb.post(f"/api/sessions/{sid}/abort").status_code == 200
        st = wait_for(
            lambda: (s := ca.get(f"/api/runner/sessions/{sid}").json())["state"] == "aborted" and s, 3 * LEASE_S
        )
        took = time.monotonic() - t0
        assert st, ca.get(f"/api/runner/sessions/{sid}").json()
        assert drive.error is None
    live["subject"].close()
    tr = ca.get(f"/api/trials/{tid}").json()
    assert tr["status"] == "aborted" and tr["params"]["end_reason"] == ABORTED_ELSEWHERE, tr
    assert took <= LEASE_S, f"the abort took {took:.2f} s to reach station A (lease {LEASE_S} s)"
    n_end = tr["n_samples"]
    # A starts no new trial in the aborted session, and records nothing more
    with httpx.Client(base_url=a.base_url, timeout=30, cookies=live["subject"].cookies) as subj:
        r = subj.post(f"/api/s/{live['sess']['token']}/begin")
        assert r.status_code == 409 and "aborted" in r.json()["detail"], r.text
    time.sleep(1.0)
    assert ca.get(f"/api/trials/{tid}").json()["n_samples"] == n_end
    running = ca.get("/api/trials", params={"session_id": sid, "status": "running"}).json()
    assert running == []
    # a session B loaded before A started it: B's copy is stale, and B does not start it again
    other = make_session(ca, kinds=("path",))
    assert cb.get(f"/api/runner/sessions/{other['id']}").json()["state"] == "waiting"
    assert ca.post(f"/api/sessions/{other['id']}/start", json={"rest_s": 1}).status_code == 200
    r = cb.post(f"/api/sessions/{other['id']}/start", json={"rest_s": 1})
    assert r.status_code == 409 and "running in the store" in r.json()["detail"], r.text
    print(f"\nabort on B reached A in {took:.2f} s (lease {LEASE_S:g} s); load {os.getloadavg()[0]:.1f}")


def _lease_row(url: str, trial_id: int) -> tuple:
    """(lease_owner, lease_until, ended_at) of a trial, read from PostgreSQL itself."""
    eng = create_engine(url)
    try:
        with eng.connect() as c:
            q = text("SELECT lease_owner, lease_until, ended_at FROM trials WHERE id = :t")
            return tuple(c.execute(q, {"t": trial_id}).one())
    finally:
        eng.dispose()


def _descendants(pid: int) -> list[int]:
    kids = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        for k in kids.get(todo.pop(), []):
            out.append(k)
            todo.append(k)
    return out


def test_a_station_that_dies_mid_trial_is_ended_by_the_other_and_its_subject_is_told(stations):
    """Last in the module: station A is killed."""
    ca, cb, a = stations["ca"], stations["cb"], stations["a"]
    live = start_live_trial(a.base_url, ca)
    tid, sess = live["trial_id"], live["sess"]
    with chromium_page() as page, PointerDriver(a.base_url, live):
        page.goto(a.base_url + sess["link"])
        page.wait_for_function("document.getElementById('conn').textContent === 'connected'", timeout=60_000)
        time.sleep(LEASE_S / 2)  # B's reaper passes over the live trial meanwhile
        assert cb.get(f"/api/trials/{tid}").json()["status"] == "running"
        lease_before = _lease_row(stations["url"], tid)[1]  # A's lease as the store holds it before the kill
        # the station's machine stops: its servo process and its server at once, nothing ends the trial there
        for pid in [*_descendants(a.pid), a.pid]:
            os.kill(pid, signal.SIGKILL)
        t_kill = time.monotonic()
        tr = wait_for(lambda: (t := cb.get(f"/api/trials/{tid}").json())["status"] != "running" and t, 4 * LEASE_S)
        took = time.monotonic() - t_kill
        assert tr and tr["status"] == "interrupted" and tr["params"]["end_reason"] == LEASE_EXPIRED, tr
        # the page at the dead station moves on instead of retrying forever
        page.wait_for_function("document.body.dataset.station === 'stopped'", timeout=60_000)
        assert page.text_content("#conn") == "this station stopped — reopen your link"
        assert "reopen your link" in page.text_content("#panel-text")
    live["subject"].close()
    owner, until, ended = _lease_row(stations["url"], tid)
    assert (owner, until) == (None, None)  # the lease columns are cleared
    # ended once the lease ran out on the database's clock — not before, whatever B's clock says
    assert ended >= lease_before, (ended, lease_before)
    assert took <= LEASE_S + LEASE_S / 4 + 5.0, f"{took:.2f} s to end a dead station's trial (lease {LEASE_S} s)"
    # the same session resumes at station B, at the interrupted task
    with httpx.Client(base_url=cb.base_url, timeout=30) as subj:
        assert subj.get(sess["link"]).status_code == 200
        st = subj.get(f"/api/s/{sess['token']}/state").json()
        assert st["state"] == "instructions" and st["progress"]["index"] == 0, st
        assert subj.post(f"/api/s/{sess['token']}/begin").json()["state"] == "choose_start"
    assert cb.post(f"/api/sessions/{sess['id']}/abort").status_code == 200
    print(f"\nstation A killed: its trial ended by B after {took:.2f} s (lease {LEASE_S:g} s)")
