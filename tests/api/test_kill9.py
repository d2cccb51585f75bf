"""kill -9 of the server mid-trial: after a restart (once its lease expired) the trial is marked interrupted,
its samples reach to at most ~1 s before the kill, the database passes PRAGMA integrity_check, and the session resumes there."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import sqlite3
import time

import httpx
import pytest
import websockets

from backend.db.samples import read_samples
from device.recorder import COL
from tests.api.test_runner_fixtures import make_session
from tests.support import live_server, operator_client

pytestmark = pytest.mark.slow
LEASE = {"ACLAB_TRIAL_LEASE_S": "5"}  # a short lease (default 15 s): the restarted server need not wait long


async def _push_then_kill(base, token, cookie, seconds, started, pid) -> float:
    """Drive the hand for `seconds` over the pointer socket, then SIGKILL the server with the socket open
    (so the server gets no chance to end the trial); returns the trial's age at the kill."""
    url = base.replace("http://", "ws://") + f"/ws/s/{token}/pointer"
    async with websockets.connect(url, additional_headers={"Cookie": cookie}) as w:
        seq, t_end = 0, time.monotonic() + seconds
        while time.monotonic() < t_end:
            x = -0.02 + 0.01 * (time.monotonic() - started) / seconds
            await w.send(json.dumps({"type": "pointer", "samples": [[seq, seq * 8.0, x, -0.03]]}))
            seq += 1
            await asyncio.sleep(0.008)
        ran = time.monotonic() - started
        os.kill(pid, signal.SIGKILL)
    return ran


def test_kill9_mid_trial_keeps_samples_up_to_one_second_before_and_the_database_intact(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    with live_server(data, extra_env=LEASE) as proc:
        base = proc.base_url
        with operator_client(base) as op:
            sess = make_session(op, kinds=("path", "path"))
            assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
        with httpx.Client(base_url=base, timeout=30) as subj:
            subj.get(sess["link"])
            subj.post(f"/api/s/{sess['token']}/begin")
            started = time.monotonic()  # before the loop starts: `ran` can only be too long
            r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0})
            assert r.json()["state"] == "running"
            trial_id = r.json()["trial_id"]
            cookie = "; ".join(f"{k}={v}" for k, v in subj.cookies.items())
            ran = asyncio.run(_push_then_kill(base, sess["token"], cookie, 3.0, started, proc.pid))
        proc.wait(10)
        assert proc.returncode == -signal.SIGKILL
    db_path = data / "aclab.db"
    con = sqlite3.connect(db_path)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()
    with live_server(data, extra_env=LEASE, wait_servo=False) as proc:  # (it runs no trial)
        with operator_client(proc.base_url) as op:
            # the dead server's lease runs out (ACLAB_TRIAL_LEASE_S, 5 s here) and the new one ends the trial
            deadline = time.monotonic() + 40
            while (t := op.get(f"/api/trials/{trial_id}").json())[
                "status"
            ] == "running" and time.monotonic() < deadline:
                time.sleep(0.2)
            assert t["status"] == "interrupted"
            a = read_samples(f"sqlite:///{db_path}", trial_id)
            assert len(a) == t["n_samples"] > 0
            print(
                f"kill -9 at trial age {ran:.3f} s; last stored sample t_sim = {a[-1, COL['t_sim']]:.3f} s "
                f"({len(a)} samples)"
            )
            assert a[-1, COL["t_sim"]] >= ran - 1.0  # at most ~1 s lost
            assert a[-1, COL["t_sim"]] <= ran  # and nothing invented
            st = op.get(f"/api/runner/sessions/{sess['id']}").json()
            assert st["state"] == "instructions" and st["progress"]["index"] == 0  # resumes at that trial
