"""The servo-loop process (backend/runner/servo_process.py) without a web server: a whole mouse-trial job
recorded by the child into a real SQLite store, consistent seqlock snapshots, the hand's acknowledgement,
and the child stopping by itself when its parent is SIGKILLed."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from backend.db import Database
from backend.db.sample_writer import TrialWriter
from backend.db.samples import read_trial
from backend.runner import device_link
from backend.runner.servo_job import Builder, ServoJob, TrialJob
from backend.runner.servo_process import ServoProcess, WarmPool
from device.recorder import COL
from device.task_flow import DONE
from device.tasks import parse_spec
from device.workspace import DEFAULT_WORKSPACE
from tests.api.test_runner_fixtures import PATH_SPEC

ROOT = Path(__file__).resolve().parents[2]


def test_trial_job_runs_to_done_records_every_sample_and_ends_its_row(tmp_path):
    url = f"sqlite:///{tmp_path / 'store.db'}"
    db = Database(url)
    db.startup(None)
    writer = TrialWriter.open(db.engine, source="mouse", task_snapshot={"kind": "path", "spec": PATH_SPEC})
    (x0, y0, _), (x1, y1, _) = PATH_SPEC["start"], PATH_SPEC["end"]
    servo = ServoProcess(device_link.warm_up, "test-servo")
    try:
        servo.wait_warm(120)
        servo.set_hand(x0, y0, seq=0, client_t=0.0)
        servo.run(
            TrialJob(
                Builder.TRIAL,
                DEFAULT_WORKSPACE,
                spec=parse_spec("path", PATH_SPEC),
                database=url,
                trial_id=writer.trial_id,
                start_end=0,
                input_gap_s=0.1,
                hand_speed_max=0.5,
            )
        )
        snaps, t0 = [], time.monotonic()
        while not servo.ended and time.monotonic() < t0 + 30:
            seq = min(1000, int(1000 * (time.monotonic() - t0)))  # the pointer glides to the far end in 1 s
            servo.set_hand(x0 + seq / 1000 * (x1 - x0), y0, seq=seq, client_t=0.5 * seq)
            snaps.append(servo.read())
            time.sleep(0.001)
        out = servo.stop()
    finally:
        if servo.alive:
            servo.stop()
    assert out["done"] == 1.0 and out["phase"] == DONE and out["final_status"] == 1.0  # ended by itself
    # every snapshot is one publication, never two half-publications: |f| = hypot(fx, fy) exactly
    live = [s for s in snaps if math.isfinite(s["t"])]
    assert len(live) > 50
    assert all(s["f"] == math.hypot(s["fx"], s["fy"]) for s in live)
    # the acknowledged sample is the one the step used (hx), and hand samples are never torn either
    hx_of = lambda seq: x0 + min(1.0, seq / 1000) * (x1 - x0)  # noqa: E731
    assert out["ack_seq"] > 800 and out["hx"] == pytest.approx(hx_of(out["ack_seq"]), abs=1e-12)
    assert all(
        s["ack_client_t"] == 0.5 * s["ack_seq"] and s["hx"] == pytest.approx(hx_of(s["ack_seq"]), abs=1e-12)
        for s in live
    )
    a, meta = read_trial(url, writer.trial_id)
    n = len(a)
    assert meta["status"] == "completed" and n == int(out["written"]) == int(out["samples"]) > 100
    assert np.allclose(a[:, COL["t_sim"]], np.arange(n) * 1e-3)  # no gap, no repeat
    assert np.all(np.diff(a[:, COL["hx"]]) >= 0) and a[-1, COL["hx"]] == out["hx"]
    assert math.hypot(a[-1, COL["x"]] - x1, a[-1, COL["y"]] - y1) < 0.004  # at the end
    assert abs(meta["m"] - 1) < 0.05 and meta["dt_real"] == pytest.approx(meta["m"] * 1e-3)


def _state(pid: int) -> str | None:
    """Process state letter from /proc (None: gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return None


def test_the_servo_process_stops_when_its_parent_is_killed():
    script = textwrap.dedent("""
        import sys, time
        from backend.runner.servo_job import Builder, ServoJob
        from backend.runner.servo_process import ServoProcess
        from device.workspace import DEFAULT_WORKSPACE
        if __name__ == "__main__":
            servo = ServoProcess(name="orphan-test")
            servo.set_hand(-0.08, -0.035)
            servo.run(ServoJob(Builder.DEMO, DEFAULT_WORKSPACE), 120)
            print(servo.process.pid, flush=True)
            time.sleep(120)
    """)
    parent = subprocess.Popen(
        [sys.executable, "-c", script],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    try:
        child = int(parent.stdout.readline())
        assert _state(child) not in (None, "Z")  # the loop runs
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10)
        deadline = time.monotonic() + 5
        while _state(child) not in (None, "Z") and time.monotonic() < deadline:
            time.sleep(0.01)
        assert _state(child) in (None, "Z")  # it noticed within milliseconds and exited
    finally:
        if parent.poll() is None:
            parent.kill()


def test_a_killed_servo_process_is_ended_without_a_final_status_and_a_stop_request_is_obeyed():
    from backend.runner.trial_run import TrialRun

    runs = []
    for kill in (True, False):
        servo = ServoProcess(name="kill-test")
        servo.set_hand(-0.08, -0.035)
        servo.run(ServoJob(Builder.DEMO, DEFAULT_WORKSPACE), 120)
        assert servo.running and not servo.ended
        if kill:
            os.kill(servo.process.pid, signal.SIGKILL)
            servo.process.join(5)
            out = servo.read()
        else:
            out = servo.stop("aborted")
        runs.append((servo.ended, out["final_status"], out["done"]))
        trial = TrialRun.__new__(TrialRun)  # only the servo-state views of a trial
        trial.servo = servo
        assert trial.failed and not trial.done
    (k_ended, k_final, _), (s_ended, s_final, s_done) = runs
    assert k_ended and math.isnan(k_final)  # the parent must mark that trial itself
    assert s_ended and s_final == 3.0 and s_done == 0.0  # "aborted" as asked, flow not done


def test_an_exception_in_the_child_reaches_the_parents_log_with_its_traceback(caplog):
    from tests.unit.servo_builders import failing

    servo = ServoProcess(None, "test-servo-fail")
    try:
        servo.wait_warm(60)
        servo.run(failing("marker-6d1f"))
        time.sleep(0.05)
        with caplog.at_level("ERROR", logger="aclab.servo"):
            out = servo.stop("interrupted")
    finally:
        if servo.alive:
            servo.stop()
    # the child neither ended the trial nor pretended to: the status stays unset for the parent to handle
    assert math.isnan(out["final_status"]) and out["write_failed"] == 1.0
    errors = [r for r in caplog.records if r.name == "aclab.servo" and r.levelname == "ERROR"]
    assert len(errors) == 1 and errors[0].exc_info is not None
    text = caplog.text
    assert "Traceback (most recent call last)" in text and "servo_builders.py" in text
    assert "in finish" in text and "DiskOnFire: cannot end the trial row (interrupted): marker-6d1f" in text
    assert servo.child_errors and "marker-6d1f" in servo.child_errors[0]


def test_the_pool_warms_the_next_servo_process_only_when_asked_after_a_trial_not_during_it():
    """WarmPool.take hands over the warm spare and starts none (a warming interpreter would compete with the
    running trial for the cores); prime() — called when the trial ends — warms the next one."""
    pool = WarmPool(device_link.warm_up, "test-pool")
    try:
        assert pool.state() == "cold" and not pool.ready()  # none started yet (ACLAB_SERVO_PREWARM=0's start)
        pool.prime(wait=120)
        assert pool.ready() and pool.state() == "warm"
        first = pool.take()
        try:
            assert first.warm and not pool.ready() and pool._spare is None  # nothing warming meanwhile
            pool.prime(wait=120)
            assert pool.ready() and pool._spare is not first
        finally:
            first.stop()
        second = pool.take()
        second.stop()
        assert pool._spare is None
    finally:
        pool.close()


def test_a_cold_pool_starts_a_servo_process_when_a_trial_takes_one():
    """With no spare (ACLAB_SERVO_PREWARM=0 and no trial yet) take() starts a servo process and hands it over
    warm: the first trial waits for the warm-up instead of failing."""
    pool = WarmPool(device_link.warm_up, "test-pool")
    try:
        proc = pool.take(timeout=120)
        try:
            assert proc.warm and proc.alive and pool.state() == "cold"  # handed over; no spare started meanwhile
        finally:
            proc.stop()
    finally:
        pool.close()
