"""Trial integrity against real servers on a real SQLite file (issue 13 §4, the parts without a browser):
an input gap then a jump (hold, bounded speed, force bound, flag, left out of datasets), pause keeps an
aborted trial that resume re-runs, a second server on the same database, and the release of sessions."""

from __future__ import annotations

import asyncio
import io
import json
import math
import os
import threading
import time

import httpx
import numpy as np
import pytest
import websockets

from backend.runner.device_link import build
from device.loop_runners import run_fast
from device.recorder import COL
from device.tasks import build_task, parse_spec
from device.workspace import DEFAULT_WORKSPACE
from tests.api.test_runner_api import cookie_header, subject_client, ws_url
from tests.api.test_runner_fixtures import make_session
from tests.support import live_server, operator_client

LONG = dict(
    start=[-0.05, -0.03, 0.0],
    end=[0.05, -0.03, 0.0],
    n_middle=1,
    scale=0.0,
    n_obstacles=0,
    obstacle_radius=0.004,
    tube_radius=0.002,
    K=500.0,
    D=0.5,
    seed=1,
)
V_MAX = 0.5  # m/s, the default ACLAB_HAND_SPEED_MAX


def glide(a, b, duration):
    return duration, lambda t: (
        a[0] + (b[0] - a[0]) * min(1.0, t / duration),
        a[1] + (b[1] - a[1]) * min(1.0, t / duration),
    )


def silence(duration):
    return duration, None


async def drive(base, token, cookie, script, hz=100.0, stop: threading.Event | None = None):
    """Send the script's positions over the pointer websocket at `hz` (None: send nothing) until the
    script ends or `stop` is set."""
    async with websockets.connect(ws_url(base, f"/ws/s/{token}/pointer"), additional_headers={"Cookie": cookie}) as w:

        async def drain():
            while True:
                await w.recv()

        reader = asyncio.create_task(drain())
        seq = 0
        for duration, at in script:
            t0 = time.monotonic()
            while (t := time.monotonic() - t0) < duration and not (stop and stop.is_set()):
                if at is not None:
                    await w.send(json.dumps({"type": "pointer", "samples": [[seq, 1e3 * t, *at(t)]]}))
                    seq += 1
                await asyncio.sleep(1.0 / hz)
        reader.cancel()


async def live_health(base, sess, cookie, duration) -> list[dict]:
    """The 'health' figures of the console's live stream over `duration` s."""
    out, t_end = [], time.monotonic() + duration
    async with websockets.connect(
        ws_url(base, f"/ws/sessions/{sess['id']}/live"), additional_headers={"Cookie": cookie}
    ) as w:
        while time.monotonic() < t_end:
            m = json.loads(await asyncio.wait_for(w.recv(), timeout=5))
            if "health" in m:
                out.append(m["health"])
    return out


def drive_in_thread(base, token, cookie, script, stop=None):
    th = threading.Thread(target=lambda: asyncio.run(drive(base, token, cookie, script, stop=stop)))
    th.start()
    return th


def samples(op, trial_id) -> np.ndarray:
    r = op.get(f"/api/trials/{trial_id}/samples.npz")
    assert r.status_code == 200, r.text
    return np.load(io.BytesIO(r.content))["samples"]


def wait_for(pred, timeout=30.0, every=0.2):
    deadline = time.monotonic() + timeout
    while True:
        v = pred()
        if v or time.monotonic() > deadline:
            return v
        time.sleep(every)


def start_trial(base, op, sess, subj):
    assert op.post(f"/api/sessions/{sess['id']}/start", json={"rest_s": 1}).status_code == 200
    assert subj.post(f"/api/s/{sess['token']}/begin").status_code == 200
    r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0})
    assert r.status_code == 200 and r.json()["state"] == "running", r.text
    return r.json()["trial_id"]


def max_force_reference(a, b, v_max):
    """max |f| of the same task and simulated device when the hand goes a → b at v_max (None: at once),
    the tip starting at rest at a — the independent reference of what that speed allows."""
    task = build_task(parse_spec("path", LONG), DEFAULT_WORKSPACE)

    class Ramp:
        def hand(self, t, st):
            k = 1.0 if v_max is None else min(1.0, v_max * t / math.dist(a, b))
            return a[0] + k * (b[0] - a[0]), a[1] + k * (b[1] - a[1]), 0

    loop, flow, rec = build(task, DEFAULT_WORKSPACE, Ramp(), None, start_end=0)
    loop.device.place_tip(a[0], a[1], DEFAULT_WORKSPACE.z_plane)
    loop.device.set_hand(a[0], a[1], DEFAULT_WORKSPACE.z_plane)
    flow.phase, flow.enforce, flow.start_end = 2, True, 0  # following the path, as in the trial
    run_fast(loop, 800)
    r = rec.to_array()
    return float(np.hypot(r[:, COL["fx"]], r[:, COL["fy"]]).max())


def test_a_5_s_gap_then_an_80_mm_jump_holds_moves_at_bounded_speed_is_flagged_and_left_out(server, op):
    base = server.base_url
    sess = make_session(op, kinds=("path",), path_spec=LONG)
    a, b = (-0.04, -0.03), (0.04, -0.026)  # 80 mm along the path, 4 mm up (2 mm beyond the tube)
    with subject_client(base, sess) as subj:
        # (the trial may wait for a warm servo process on a loaded machine: drive once it runs)
        trial_id = start_trial(base, op, sess, subj)
        script = [
            glide((-0.05, -0.03), a, 0.5),
            glide(a, a, 0.5),
            silence(5.0),
            glide(b, b, 1.0),
            glide(b, (0.05, -0.03), 0.6),
            glide((0.05, -0.03), (0.05, -0.03), 1.0),
        ]
        t_drive = time.monotonic()
        th = drive_in_thread(base, sess["token"], cookie_header(subj), script)
        time.sleep(max(0.0, t_drive + 0.5 + 0.5 + 3.0 - time.monotonic()))  # 3 s into the silence
        healths = asyncio.run(live_health(base, sess, cookie_header(op), 1.6))
        th.join()
    # the servo process publishes its own input figures live (not only at the end): mid-silence it has
    # held the hand and its running gap is already seconds long
    servo = [h for h in healths if h.get("in_gap_max") is not None]
    assert servo, healths
    assert max(h["in_gap_max"] for h in servo) > 2.5 and servo[-1]["in_holds"] >= 1, servo[-1]
    assert servo[-1]["in_rate_p5"] <= servo[-1]["in_rate_median"]
    st = wait_for(lambda: (s := op.get(f"/api/runner/sessions/{sess['id']}").json())["state"] == "completed" and s)
    assert st and st["last_trial"]["id"] == trial_id and st["last_trial"]["status"] == "completed"
    x = samples(op, trial_id)
    t, hx, hy = x[:, COL["t_sim"]], x[:, COL["hx"]], x[:, COL["hy"]]
    step = np.hypot(np.diff(hx), np.diff(hy))
    assert step.max() <= V_MAX * 1e-3 + 1e-9  # the hand target never jumped
    # the gap: the hand target held still at a for ~5 s (the pointer was silent)
    still = np.flatnonzero(step == 0)
    runs = np.split(still, np.flatnonzero(np.diff(still) > 1) + 1)
    longest = max(runs, key=len)
    assert len(longest) * 1e-3 > 4.5 and abs(hx[longest[0]] - a[0]) < 1e-3
    # then it moved to b at the bounded speed: ≈ 0.08 m / 0.5 m/s = 160 ms of steps of exactly v_max·dt
    after = longest[-1] + 1
    moving = step[after : after + 400]
    n_full = int(np.sum(np.isclose(moving, V_MAX * 1e-3, rtol=1e-6)))
    assert n_full == pytest.approx(math.dist(a, b) / (V_MAX * 1e-3), abs=3)
    # the recorded force stays below what that speed allows (an independent simulation of the ramp); a jump
    # in one sample would have exceeded it
    f = np.hypot(x[:, COL["fx"]], x[:, COL["fy"]])
    f_ramp, f_jump = max_force_reference(a, b, V_MAX), max_force_reference(a, b, None)
    bound = 1.2 * f_ramp + 0.05
    assert f_jump > bound
    assert f[after : after + 800].max() <= bound, (f[after : after + 800].max(), f_ramp, f_jump)
    # the quality record: stored with the trial, listed in the API, flagged
    tr = op.get(f"/api/trials/{trial_id}").json()
    q = tr["quality"]
    assert tr["flagged"] is True and {"input_gap", "jump"} <= set(q["flags"])
    # (on a loaded machine the websocket may stall > 0.1 s elsewhere too: more holds are real, and recorded)
    assert q["input"]["longest_gap_s"] > 4.5 and q["input"]["holds"] >= 1 and q["input"]["jumps"] >= 1, q
    hold = max((e for e in q["events"] if e["kind"] == "hold"), key=lambda e: e["duration"])
    jump = max((e for e in q["events"] if e["kind"] == "rate_limit"), key=lambda e: e["distance"])
    assert hold["duration"] == pytest.approx(5.0 - 0.1, abs=0.2)  # 5 s of silence, held after the 0.1 s gap
    assert jump["distance"] == pytest.approx(math.dist(a, b), abs=2e-3)
    assert jump["t"] == pytest.approx(t[after], abs=0.01) and hold["t"] < jump["t"]
    assert q["loop"]["samples"] == tr["n_samples"] == len(x) and q["settings"] == {"gap_s": 0.1, "v_max": V_MAX}
    assert any(t_["id"] == trial_id for t_ in op.get("/api/trials", params={"flagged": True}).json())
    assert not any(t_["id"] == trial_id for t_ in op.get("/api/trials", params={"flagged": False}).json())
    # a new dataset leaves it out unless the operator includes it
    body = {"trial_ids": [trial_id], "source": "mouse", "task_kind": "path"}
    r = op.post("/api/datasets", json=body)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "include_flagged"], r.text
    r = op.post("/api/datasets/preview", json=body).json()
    assert r["kinds"]["path"]["trials"] == 0 and r["flagged_left_out"] == 1
    r = op.post("/api/datasets/preview", json={**body, "include_flagged": True}).json()
    assert r["kinds"]["path"]["trials"] == 1 and r["flagged_left_out"] == 0  # included when asked


def test_pause_keeps_the_trial_as_aborted_with_its_samples_and_resume_reruns_it(server, op):
    base = server.base_url
    sess = make_session(op, kinds=("path", "path"))
    with subject_client(base, sess) as subj:
        trial_id = start_trial(base, op, sess, subj)
        cookie = cookie_header(subj)
        th = drive_in_thread(base, sess["token"], cookie, [glide((-0.02, -0.03), (-0.01, -0.03), 2.5)])
        time.sleep(1.5)
        st = op.post(f"/api/sessions/{sess['id']}/pause").json()
        th.join()
        assert st["state"] == "paused" and st["last_trial"]["id"] == trial_id
        assert st["last_trial"]["status"] == "aborted" and st["last_trial"]["reason"] == "paused by the operator"
        tr = op.get(f"/api/trials/{trial_id}").json()
        assert tr["status"] == "aborted" and tr["params"]["end_reason"] == "paused by the operator"
        assert tr["n_samples"] > 800 and len(samples(op, trial_id)) == tr["n_samples"]
        st = op.post(f"/api/sessions/{sess['id']}/resume").json()
        assert st["state"] == "instructions" and st["progress"]["index"] == 0  # the same task again
        assert subj.post(f"/api/s/{sess['token']}/begin").status_code == 200
        r = subj.post(f"/api/s/{sess['token']}/start-end", json={"end": 0}).json()
        assert r["state"] == "running" and r["trial_id"] != trial_id
        rerun = op.get(f"/api/trials/{r['trial_id']}").json()
        assert rerun["params"]["protocol_index"] == tr["params"]["protocol_index"] == 0
        assert op.post(f"/api/sessions/{sess['id']}/abort").status_code == 200


def test_a_second_server_on_the_same_database_leaves_the_live_trial_alone_and_refuses_a_second(server, op):
    base = server.base_url
    sess = make_session(op, kinds=("path", "path"))
    with subject_client(base, sess) as subj:
        trial_id = start_trial(base, op, sess, subj)
        cookie = cookie_header(subj)
        stop = threading.Event()  # the subject keeps driving until the end of the test
        th = drive_in_thread(base, sess["token"], cookie, [glide((-0.02, -0.03), (-0.015, -0.03), 600.0)], stop)
        try:
            # `aclab init-db` and a whole second server start on the same data folder while the trial runs
            with live_server(server.data_dir) as second:
                n0 = op.get(f"/api/trials/{trial_id}").json()["n_samples"]
                with operator_client(second.base_url) as op2:
                    tr = op2.get(f"/api/trials/{trial_id}").json()
                    assert tr["status"] == "running", (tr["params"], tr["ended_at"], tr["started_at"], tr["n_samples"])
                    with httpx.Client(base_url=second.base_url, timeout=30, cookies=subj.cookies) as subj2:
                        assert subj2.get(f"/api/s/{sess['token']}/state").json()["state"] == "instructions"
                        # the store says the first server holds the trial's lease: the second does not act on it
                        r = subj2.post(f"/api/s/{sess['token']}/begin")
                        assert r.status_code == 409 and "another station" in r.json()["detail"], r.text
                        assert op2.post(f"/api/sessions/{sess['id']}/pause").status_code == 409
                time.sleep(1.0)
                tr = op.get(f"/api/trials/{trial_id}").json()
                assert tr["status"] == "running" and tr["n_samples"] > n0  # still recording
                running = op.get("/api/trials", params={"session_id": sess["id"], "status": "running"}).json()
                assert [t["id"] for t in running] == [trial_id]  # one live trial, not two
        finally:
            assert op.post(f"/api/sessions/{sess['id']}/abort").status_code == 200
            stop.set()
            th.join()
    tr = op.get(f"/api/trials/{trial_id}").json()
    assert tr["status"] == "aborted" and tr["params"]["end_reason"] == "the operator aborted the session"


def _threads_and_listening_ports(pid: int) -> tuple[int, int]:
    threads = len(os.listdir(f"/proc/{pid}/task"))
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    listening = 0
    for table in ("tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{table}") as fh:
            for line in fh.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:  # state LISTEN, owned by the process
                    listening += 1
    return threads, listening


def test_sessions_release_their_threads_and_ports_and_a_bounded_number_is_live(tmp_path):
    env = {"ACLAB_MAX_LIVE_SESSIONS": "3", "ACLAB_SESSION_IDLE_S": "600"}
    with live_server(tmp_path, extra_env=env) as proc, operator_client(proc.base_url) as op:
        base = proc.base_url

        def run_one():
            sess = make_session(op, kinds=("path",))
            with subject_client(base, sess) as subj:
                start_trial(base, op, sess, subj)
                drive_in_thread(
                    base, sess["token"], cookie_header(subj), [glide((-0.02, -0.03), (-0.019, -0.03), 0.3)]
                ).join()
            assert op.post(f"/api/sessions/{sess['id']}/abort").status_code == 200
            return sess

        run_one()  # warm every lazily made pool once
        time.sleep(7.0)  # the finished session is released after ~5 s
        base_threads, base_ports = _threads_and_listening_ports(proc.pid)
        peak = (0, 0)
        # each a session with a trial: a leak of even one thread or port per session would grow past the
        # allowance below (+4 threads, +1 port) well before the tenth
        for _ in range(10):
            run_one()
            peak = max(peak, _threads_and_listening_ports(proc.pid))
        settled = wait_for(
            lambda: (
                (c := _threads_and_listening_ports(proc.pid))[0] <= base_threads + 4 and c[1] <= base_ports + 1 and c
            ),
            timeout=40,
        )
        now = _threads_and_listening_ports(proc.pid)
        print(
            f"threads {base_threads} → peak {peak[0]} → {now[0]}; listening ports {base_ports} → {peak[1]} → {now[1]}"
        )
        assert settled, (base_threads, base_ports, now)
        _links_hold_nothing_and_the_cap_counts_started_sessions(base, op, proc.pid, cap=3)


def _links_hold_nothing_and_the_cap_counts_started_sessions(base, op, pid, cap):
    """Issue 24: opening subject links of sessions nobody started used to make them live (a viser view:
    threads and a port each), so cap links opened blocked every new session for ACLAB_SESSION_IDLE_S.  Now
    cap + 1 opened links (page, polled state, pointer socket) hold no thread or port and take nothing from
    the cap; the cap counts started sessions: the (cap+1)-th start is refused until one finishes."""
    threads0, ports0 = _threads_and_listening_ports(pid)
    opened = [make_session(op, kinds=("path",)) for _ in range(cap + 1)]
    for s in opened:
        with subject_client(base, s) as subj:
            st = subj.get(f"/api/s/{s['token']}/state")
            assert st.status_code == 200 and st.json()["state"] == "waiting"
            drive_in_thread(base, s["token"], cookie_header(subj), [silence(0.2)]).join()
        assert op.get(f"/api/runner/sessions/{s['id']}").status_code == 200  # the console may look at it
    threads1, ports1 = _threads_and_listening_ports(pid)
    print(f"{cap + 1} opened links: threads {threads0} → {threads1}, listening ports {ports0} → {ports1}")
    assert threads1 <= threads0 + 2 and ports1 <= ports0  # no view, no monitor per opened link
    for s in opened[:cap]:  # a new session starts at once although cap + 1 links are open
        assert op.post(f"/api/sessions/{s['id']}/start", json={"rest_s": 1}).status_code == 200
    r = op.post(f"/api/sessions/{opened[cap]['id']}/start", json={"rest_s": 1})
    assert r.status_code == 409 and f"{cap} live sessions" in r.json()["detail"]
    assert op.post(f"/api/sessions/{opened[0]['id']}/abort").status_code == 200  # finish one: room again
    assert wait_for(
        lambda: op.post(f"/api/sessions/{opened[cap]['id']}/start", json={"rest_s": 1}).status_code == 200,
        timeout=20,
    )
