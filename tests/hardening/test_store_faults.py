"""Faults of the store during a live trial, against real servers (issue 24 §1): SQLite's write lock held by
another process for 15 s — one slow write, inserting rows all the while — loses no sample (the write path waits, queues and catches up; the console's live
stream says the store is not answering meanwhile); a full disk — a small tmpfs this test mounts and removes —
ends the trial as interrupted with the reason, answers 507 with a message, counts the samples that could not
be stored in the trial's quality record, and once space is freed the trial row and the operator's abort
reach the store (nothing stays "running")."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import sqlite3
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from websockets.sync.client import connect

from backend.runner.session_store import DISK_FULL
from device.recorder import COL
from tests.api.test_runner_integrity import wait_for
from tests.hardening.live import PointerDriver, cookie_of, start_live_trial
from tests.support import chromium_page, live_server, operator_client, operator_login

pytestmark = pytest.mark.slow
LOCK_S = 15.0


def _samples(op, trial_id) -> np.ndarray:
    import io

    r = op.get(f"/api/trials/{trial_id}/samples.npz")
    assert r.status_code == 200, r.text
    return np.load(io.BytesIO(r.content))["samples"]


class HealthWatch:
    """The console's live stream (/ws/sessions/{id}/live) in a thread: every 'health' message it carries."""

    def __init__(self, base, op, session_id):
        self.url = base.replace("http://", "ws://") + f"/ws/sessions/{session_id}/live"
        self.cookie, self.health, self._stop = cookie_of(op), [], threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        with connect(self.url, additional_headers={"Cookie": self.cookie}) as w:
            while not self._stop.is_set():
                with contextlib.suppress(TimeoutError):
                    m = json.loads(w.recv(timeout=2))
                    if m.get("health"):
                        self.health.append((time.monotonic(), m["health"]))

    def __enter__(self):
        self._t.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._t.join(10)


def _slow_write(db_file: Path, seconds: float) -> subprocess.Popen:
    """Another process makes one slow write: it takes SQLite's write lock (BEGIN IMMEDIATE), inserts 16 KB
    cohort rows for `seconds` (a big import or save: the lock, not the bytes, is what is tested), then
    commits; prints "held" once it has the lock."""
    code = (
        "import os, sqlite3, time\n"
        f"c = sqlite3.connect({str(db_file)!r}, isolation_level=None, timeout=30)\n"
        "c.execute('BEGIN IMMEDIATE'); print('held', flush=True)\n"
        f"t_end = time.monotonic() + {seconds}\n"
        "while time.monotonic() < t_end:\n"
        "    c.execute(\"INSERT INTO cohorts (name, params, data, created_at) VALUES ('slow-write', '{}', ?, "
        'CURRENT_TIMESTAMP)", (os.urandom(1 << 14),)); time.sleep(0.02)\n'
        "c.execute('COMMIT'); print('committed', flush=True)\n"
    )
    import sys

    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    return p


def test_the_write_lock_held_15_s_during_a_live_trial_loses_no_sample(server, op):
    live = start_live_trial(server.base_url, op)
    tid, sid = live["trial_id"], live["sess"]["id"]
    with (
        PointerDriver(server.base_url, live) as drive,
        HealthWatch(server.base_url, op, sid) as watch,
        chromium_page((1400, 1000)) as page,
    ):
        operator_login(page, server.base_url)  # the console, watching the session (sign-in writes: before)
        page.goto(server.base_url + "/ui/console")
        page.locator(f"#sessions tr[data-id='{sid}'] button.select").click()
        page.wait_for_function("document.getElementById('sel-state')?.textContent === 'running'")
        time.sleep(1.0)
        t_lock = time.monotonic()
        holder = _slow_write(server.data_dir / "aclab.db", LOCK_S)
        # the console says the store is not answering, with what is queued, while the write holds it
        page.wait_for_function(
            "document.getElementById('q-store').textContent.includes('store: not answering for')",
            timeout=1e3 * LOCK_S,
        )
        store_line = page.text_content("#q-store")
        assert holder.wait(LOCK_S + 60) == 0
        t_free = time.monotonic()
        # caught up: the stored count moves again and the queue empties
        assert wait_for(lambda: (h := watch.health[-1][1]) and h["st_backlog"] < 500 and h["st_wait"] < 1, 60), (
            watch.health[-1]
        )
        time.sleep(1.0)
        assert drive.error is None
        r = op.post(f"/api/sessions/{sid}/abort")  # while the subject still drives (a closed page interrupts)
        assert r.status_code == 200, r.text
        page.wait_for_function("document.getElementById('q-last').textContent.includes('kept writes waiting up to')")
        assert "LOST" not in page.text_content("#q-last")
        page.goto(f"{server.base_url}/ui/trial?id={tid}")  # the trial's page shows the write path's record
        page.wait_for_selector("#quality tbody tr")
        rows = dict(
            (r.locator("th, td").nth(0).inner_text(), r.locator("th, td").nth(1).inner_text())
            for r in page.locator("#quality tbody tr").all()
        )
        assert rows["samples lost before the store"] == "0" and float(rows["longest store wait [s]"]) > LOCK_S - 5
    live["subject"].close()
    # meanwhile the console said so: the store kept a write waiting for seconds, samples queued
    during = [h for t, h in watch.health if t_lock + 3 < t < t_free]
    assert during and max(h["st_wait"] for h in during) > LOCK_S - 5 and max(h["st_backlog"] for h in during) > 5000
    assert all(not h["st_lost"] and not h["st_full"] for _, h in watch.health), [h for _, h in watch.health][-3:]
    tr = op.get(f"/api/trials/{tid}").json()
    assert tr["status"] == "aborted" and tr["params"]["end_reason"] == "the operator aborted the session"
    x = _samples(op, tid)
    t = x[:, COL["t_sim"]]
    # every sample of the trial's duration at 1 kHz, none lost: as many rows as the loop ran steps, 1 ms apart
    assert len(x) == tr["n_samples"] == tr["quality"]["loop"]["samples"], (len(x), tr["quality"])
    assert np.allclose(np.diff(t), 1e-3) and round((t[-1] - t[0]) * 1e3) + 1 == len(x)
    assert t[-1] - t[0] > LOCK_S + 1.5  # the trial ran through the whole lock
    st = tr["quality"]["store"]
    assert st["lost_samples"] == 0 and st["longest_wait_s"] > LOCK_S - 5 and st["retries"] >= 1, st
    assert "samples_lost" not in tr["quality"]["flags"]
    assert "samples queued" in store_line and "0 lost" in store_line, store_line
    print(
        f"\nlock held {LOCK_S:.0f} s: {len(x)} samples stored of {tr['quality']['loop']['samples']} recorded "
        f"over {t[-1] - t[0]:.3f} s (expected {round((t[-1] - t[0]) * 1e3) + 1} at 1 kHz); longest store wait "
        f"{st['longest_wait_s']:.1f} s; load {os.getloadavg()[0]:.1f}"
    )


# ---------------------------------------------------------------- a full disk
@contextlib.contextmanager
def small_tmpfs(size_mb: int):
    """A tmpfs of `size_mb` MiB mounted on a fresh folder (root: the test machine and CI run as root), removed
    afterwards.  Skipped where mounting is not allowed (an unprivileged sandbox)."""
    folder = Path(tempfile.mkdtemp(prefix="aclab-full-"))
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "tmpfs", str(folder)], capture_output=True)
    if r.returncode != 0:
        folder.rmdir()
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)
        folder.rmdir()


def _fill(folder: Path) -> Path:
    """Write a file until the filesystem says ENOSPC (unbuffered: every write reaches it, down to 512-byte
    blocks for the last bit); returns it (delete it to free the space)."""
    filler = folder / "filler.bin"
    with open(filler, "wb", buffering=0) as f:
        for size in (1 << 16, 512):
            block = os.urandom(size)
            try:
                while True:
                    f.write(block)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
    return filler


def test_a_full_disk_ends_the_trial_as_interrupted_answers_507_and_nothing_stays_running():
    with small_tmpfs(48) as data, live_server(data) as srv, operator_client(srv.base_url) as op:
        live = start_live_trial(srv.base_url, op)
        tid, sid = live["trial_id"], live["sess"]["id"]
        with PointerDriver(srv.base_url, live):
            time.sleep(1.5)
            filler = _fill(data)
            # the write path finds the disk full: the trial ends as interrupted, the reason on the console
            st = wait_for(
                lambda: (
                    (s := op.get(f"/api/runner/sessions/{sid}").json())["last_trial"]
                    and s["last_trial"]["id"] == tid
                    and s
                ),
                90,
            )
            assert st and st["state"] == "instructions" and st["last_trial"]["status"] == "interrupted", st
            assert st["last_trial"]["reason"] == DISK_FULL
            # a write asked of the API meanwhile: 507 with a message, never a 500
            r = op.post("/api/subjects", json={"code": "FULL-DISK-1"})
            assert r.status_code == 507 and "disk is full" in r.json()["detail"], (r.status_code, r.text)
            # the operator aborts: done at the station, and said to wait for the store
            r = op.post(f"/api/sessions/{sid}/abort")
            assert r.status_code in (200, 507), r.text
            assert op.get(f"/api/runner/sessions/{sid}").json()["state"] == "aborted"
        live["subject"].close()
        filler.unlink()  # space is freed: the kept writes land
        tr = wait_for(
            lambda: (t := op.get(f"/api/trials/{tid}").json())["status"] != "running" and t.get("quality") and t, 60
        )
        assert tr and tr["status"] == "interrupted" and tr["params"]["end_reason"] == DISK_FULL, tr
        con = sqlite3.connect(f"file:{data / 'aclab.db'}?mode=ro", uri=True)
        assert con.execute("SELECT lease_owner, lease_until FROM trials WHERE id = ?", (tid,)).fetchone() == (
            None,
            None,
        )
        con.close()
        q = tr["quality"]
        stored = len(_samples(op, tid))
        # every sample the loop recorded is either stored or counted lost, with why
        assert stored == tr["n_samples"] and q["loop"]["samples"] == stored + q["store"]["lost_samples"], q
        if q["store"]["lost_samples"]:
            assert "samples_lost" in q["flags"] and tr["flagged"] and q["store"]["lost_reason"]
        sess = op.get(f"/api/sessions/{sid}").json()
        assert sess["status"] == "aborted"
        assert op.post("/api/subjects", json={"code": "FULL-DISK-2"}).status_code == 201
        print(
            f"\ndisk full: {stored} samples stored, {q['store']['lost_samples']} lost "
            f"({q['store']['lost_reason']}); load {os.getloadavg()[0]:.1f}"
        )
