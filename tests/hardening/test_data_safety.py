"""Issue 14, data safety: deleting a trial shrank a trained dataset (123 → 105 segments), the default
protocol could be deleted, and there was no backup of the whole store."""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
import time

import pytest

from backend.db import Database
from backend.db.sample_writer import write_trial
from bench.store_synthetic import fill_store, synthetic_trial
from tests.hardening.live import PointerDriver, start_live_trial
from tests.support import ROOT, live_server, operator_client


def _dataset_with_trial(db_file, trial_id: int, name: str) -> int:
    con = sqlite3.connect(db_file)
    try:
        cur = con.execute(
            "INSERT INTO datasets (name, kind, meta, created_at) VALUES (?, 'path', '{}', CURRENT_TIMESTAMP)", (name,)
        )
        did = cur.lastrowid
        sid = con.execute(
            'INSERT INTO segments (trial_id, start, "end", t_start, t_end, meta, created_at) '
            "VALUES (?, 0, 10, 0, 0.01, '{}', CURRENT_TIMESTAMP)",
            (trial_id,),
        ).lastrowid
        con.execute("INSERT INTO dataset_segments (dataset_id, segment_id, part) VALUES (?, ?, 'train')", (did, sid))
        con.commit()
        return did
    finally:
        con.close()


def test_a_trial_a_dataset_uses_cannot_be_deleted(op, server):
    task = next(t["id"] for t in op.get("/api/tasks").json() if t["kind"] == "path")
    tid = write_trial(server.database_url, synthetic_trial(300, seed=1), task_id=task, source="virtual")
    free = write_trial(server.database_url, synthetic_trial(300, seed=2), task_id=task, source="virtual")
    did = _dataset_with_trial(server.data_dir / "aclab.db", tid, "kept-set")
    r = op.delete(f"/api/trials/{tid}")
    assert r.status_code == 409 and f"{did} (kept-set)" in r.json()["detail"]
    assert op.get(f"/api/trials/{tid}").status_code == 200
    con = sqlite3.connect(server.data_dir / "aclab.db")
    assert con.execute("SELECT COUNT(*) FROM dataset_segments WHERE dataset_id = ?", (did,)).fetchone()[0] == 1
    con.close()
    assert op.delete(f"/api/trials/{free}").status_code == 204  # an unused trial still goes


def test_the_default_protocol_cannot_be_deleted(op):
    default = next(p for p in op.get("/api/protocols").json() if p["name"] == "thesis-default")
    r = op.delete(f"/api/protocols/{default['id']}")
    assert r.status_code == 409 and "default protocol" in r.json()["detail"]
    assert op.get(f"/api/protocols/{default['id']}").status_code == 200


def _cli(args, data_dir):
    import os

    env = dict(os.environ, ACLAB_DATA_DIR=str(data_dir))
    env.pop("DATABASE_URL", None)
    env.pop("ACLAB_OPERATOR_PASSWORD", None)
    return subprocess.run(
        [sys.executable, "-m", "backend.cli", *args], env=env, cwd=ROOT, capture_output=True, text=True, timeout=300
    )


def _chunks(db_file, trial_id) -> list[tuple[int, bytes]]:
    con = sqlite3.connect(db_file)
    try:
        return con.execute("SELECT chunk, data FROM samples WHERE trial_id = ? ORDER BY chunk", (trial_id,)).fetchall()
    finally:
        con.close()


@pytest.mark.slow
def test_backup_during_a_live_trial_restores_intact(op, server, tmp_path):
    live = start_live_trial(server.base_url, op)
    db_file = server.data_dir / "aclab.db"
    with PointerDriver(server.base_url, live) as drive:
        time.sleep(1.5)
        before = len(_chunks(db_file, live["trial_id"]))
        r = _cli(["backup", str(tmp_path / "b" / "copy.db")], server.data_dir)
        assert r.returncode == 0 and "integrity ok" in r.stdout, r.stderr
        time.sleep(0.5)
        assert drive.error is None and drive.sent > 100
    backup = tmp_path / "b" / "copy.db"
    con = sqlite3.connect(backup)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()
    copied = _chunks(backup, live["trial_id"])
    assert before > 0 and len(copied) >= before  # every chunk committed before it
    assert [c for c, _ in copied] == list(range(len(copied)))  # a prefix, no gap
    now = dict(_chunks(db_file, live["trial_id"]))
    assert all(now[c] == blob for c, blob in copied)  # byte for byte what the server wrote
    # restore over the store the server is running on: refused, the store untouched
    r = _cli(["restore", str(backup)], server.data_dir)
    assert r.returncode == 2 and "a server is running" in r.stderr, (r.returncode, r.stderr)
    assert dict(_chunks(db_file, live["trial_id"])).keys() >= now.keys()
    # restore into a fresh data folder: the same store
    target = tmp_path / "restored"
    r = _cli(["restore", str(backup)], target)
    assert r.returncode == 0, r.stderr
    assert _chunks(target / "aclab.db", live["trial_id"]) == copied
    con = sqlite3.connect(target / "aclab.db")
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    n_trials = con.execute("SELECT COUNT(*) FROM trials").fetchone()[0]
    con.close()
    assert n_trials >= 1
    bad = tmp_path / "garbage.db"
    bad.write_bytes(b"not a database" * 100)
    r = _cli(["restore", str(bad)], tmp_path / "other")
    assert r.returncode == 2 and "restore" in r.stderr
    live["subject"].close()


@pytest.mark.slow
def test_a_backup_of_a_300_mb_store_during_a_live_trial_is_one_pass_and_finishes_while_it_records(tmp_path):
    """The stepwise online backup restarted on every chunk a live trial committed (a 370 MB store: 150.9 s,
    done only when recording stopped); VACUUM INTO copies one committed state in one pass: it finishes
    while the trial still records, the trial goes on storing chunks meanwhile, and the copy is intact."""
    # the store, its WAL and the copy take ~0.7 GB: on a machine without that much free disk the test cannot
    # say anything about backups, and filling the disk would fail every test after it
    free_gb = shutil.disk_usage(tmp_path).free / 1e9
    if free_gb < 1.5:
        pytest.skip(f"needs 1.5 GB of free disk for a 300 MB store and its copy; {free_gb:.2f} GB free")
    data = tmp_path / "big"
    data.mkdir()
    url = f"sqlite:///{data / 'aclab.db'}"
    Database(url).startup()
    fill_store(url, 310)
    size_mb = (data / "aclab.db").stat().st_size / 1e6
    assert size_mb >= 300
    with live_server(data) as srv, operator_client(srv.base_url) as op:
        live = start_live_trial(srv.base_url, op)
        tid = live["trial_id"]
        with PointerDriver(srv.base_url, live) as drive:
            time.sleep(1.0)
            n0 = op.get(f"/api/trials/{tid}").json()["n_samples"]
            t0 = time.monotonic()
            r = _cli(["backup", str(tmp_path / "copy.db")], data)
            took = time.monotonic() - t0
            assert r.returncode == 0 and "integrity ok" in r.stdout, r.stderr
            tr = op.get(f"/api/trials/{tid}").json()
            # done while the trial records: it is still running and stored chunks during the backup
            assert tr["status"] == "running" and tr["n_samples"] > n0, (tr["status"], tr["n_samples"], n0)
            assert drive.error is None
            assert op.post(f"/api/sessions/{live['sess']['id']}/abort").status_code == 200
        live["subject"].close()
    copied = _chunks(tmp_path / "copy.db", tid)
    assert copied and [c for c, _ in copied] == list(range(len(copied)))
    con = sqlite3.connect(tmp_path / "copy.db")
    assert con.execute("SELECT COUNT(*) FROM trials WHERE source = 'virtual'").fetchone()[0] >= 48
    con.close()
    print(f"\nbackup of a {size_mb:.0f} MB store during a live trial: {took:.1f} s; load {os.getloadavg()[0]:.1f}")
