"""/api/interchange against a real server: export as a zip download, multipart import (round trip exact),
the upload limit, and bad / hostile uploads (4xx naming the field, nothing stored)."""

from __future__ import annotations

import io
import json
import zipfile

import httpx
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from sqlalchemy import select

from backend.db.engine import Database
from backend.db.models import Task
from backend.db.sample_writer import write_trial
from backend.db.samples import read_trial
from backend.interchange.export import study_zip
from bench.store_synthetic import synthetic_trial
from tests.support import live_server, operator_client

RUNS_TRIALS = False  # the module's server runs no trial (tests/conftest.py `server`)


@pytest.fixture(scope="module")
def stored(server, op):
    tasks = op.get("/api/tasks").json()
    path_id = next(t["id"] for t in tasks if t["kind"] == "path")
    subj = op.post("/api/subjects", json={"code": "IX-1"}).json()["id"]
    ids = [
        write_trial(
            server.database_url,
            synthetic_trial(1300 + 100 * k, seed=k),
            task_id=path_id,
            source="mouse",
            subject_id=subj,
        )
        for k in range(2)
    ]
    return ids


def _count(op) -> int:
    return int(op.get("/api/trials", params={"limit": 1}).headers["x-total-count"])


def test_export_zip_then_import_round_trips_exactly(server, op, tmp_path):
    """Trials of another store (a temporary SQLite file of this test) exported as a zip, uploaded to the
    server: stored bit for bit as source "imported"."""
    other = f"sqlite:///{tmp_path / 'other-lab.db'}"
    Database(other).startup()
    with Database(other).session() as s:
        path_id = s.scalar(select(Task.id).where(Task.kind == "path").order_by(Task.id))
    orig = [
        write_trial(other, synthetic_trial(1500 + 100 * k, seed=10 + k), task_id=path_id, source="mouse")
        for k in range(2)
    ]
    data = study_zip(other, trial_ids=orig)
    before = _count(op)
    up = op.post("/api/interchange/import", files={"file": ("study.zip", data, "application/zip")})
    assert up.status_code == 200, up.text
    out = up.json()
    assert out["trials"] == 2 and out["derived"] == [] and out["skipped"] == [] and _count(op) == before + 2
    for o, new in zip(orig, out["trial_ids"]):
        a, _ = read_trial(other, o)
        b, mb = read_trial(server.database_url, new)
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64)) and mb["source"] == "imported"
    assert {t["id"] for t in op.get("/api/trials", params={"source": "imported"}).json()} >= set(out["trial_ids"])


def test_reimport_of_stored_trials_is_skipped_naming_each_file(server, op, stored):
    """The server's own trials exported and uploaded back (zip and single file): nothing added, each file
    listed with the stored trial it duplicates."""
    r = op.get("/api/interchange/export", params={"trial_ids": ",".join(map(str, stored))})
    assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
    assert "attachment" in r.headers["content-disposition"]
    z = zipfile.ZipFile(io.BytesIO(r.content))
    manifest = json.loads(z.read("manifest.json"))
    names = [f"trials/trial-{i:06d}.parquet" for i in stored]
    assert manifest["n_trials"] == 2 and {f["path"] for f in manifest["files"]} >= set(names)
    before = _count(op)
    up = op.post("/api/interchange/import", files={"file": ("study.zip", r.content, "application/zip")})
    assert up.status_code == 200, up.text
    out = up.json()
    assert out["trials"] == 0 and out["trial_ids"] == [] and _count(op) == before
    assert [(s["file"], s["trial_id"]) for s in out["skipped"]] == list(zip(names, stored))
    one = op.post("/api/interchange/import", files={"file": ("again.parquet", z.read(names[1]))})
    assert one.status_code == 200, one.text
    assert one.json()["skipped"] == [
        {"file": "again.parquet", "trial_id": stored[1], "reason": f"already in the store as trial {stored[1]}"}
    ]
    assert _count(op) == before


def test_bad_selection_and_bad_files_are_422_naming_the_field(op, stored):
    r = op.get("/api/interchange/export", params={"protocol": "no-such"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "protocol"]
    r = op.get("/api/interchange/export", params={"trial_ids": "1,x"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "trial_ids"]
    r = op.get("/api/interchange/export")
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "selection"]
    before = _count(op)
    bad = pa.table(
        {
            "time [s]": np.arange(10) * 1e-3,
            "x [mm]": np.zeros(10),
            "y [m]": np.zeros(10),
            "fx [N]": np.zeros(10),
            "fy [N]": np.zeros(10),
        }
    )
    task = op.get("/api/tasks").json()[0]
    bad = bad.replace_schema_metadata(
        {
            b"aclab.trial": json.dumps(
                {"format": "aclab-trial", "format_version": 1, "task": {"kind": task["kind"], "spec": task["spec"]}}
            ).encode()
        }
    )
    buf = io.BytesIO()
    pq.write_table(bad, buf)
    for name, data, words in [
        ("ext.parquet", buf.getvalue(), "ext.parquet, column 'x [mm]'"),
        ("junk.zip", b"not a zip", "not a zip archive"),
        ("notes.txt", b"hello", "must be a .zip study or a .parquet"),
        ("huge-name" * 50 + ".parquet", b"\x00" * 1000, "not a readable Parquet"),
    ]:
        r = op.post("/api/interchange/import", files={"file": (name, data)})
        assert r.status_code == 422, (name, r.text)
        d = r.json()["detail"][0]
        assert d["loc"] == ["body", "file"] and words in d["msg"], d
    r = op.post("/api/interchange/import", data={"other": "1"})
    assert r.status_code == 422
    r = op.post(
        "/api/interchange/import",
        content=b"--x\r\ngarbage",
        headers={"content-type": "multipart/form-data; boundary=x"},
    )
    assert r.status_code == 422
    r = op.post("/api/interchange/import", json={"file": "x"})
    assert r.status_code == 422
    assert _count(op) == before


def test_import_requires_the_operator(server):
    with httpx.Client(base_url=server.base_url) as c:
        assert c.post("/api/interchange/import", files={"file": ("a.zip", b"x")}).status_code == 401
        assert c.get("/api/interchange/export", params={"cohort": 1}).status_code == 401


def test_upload_over_the_limit_is_413_before_parsing(tmp_path):
    env = {"ACLAB_IMPORT_MAX_MB": "0.01"}
    with live_server(tmp_path, extra_env=env, wait_servo=False) as srv, operator_client(srv.base_url) as c:
        r = c.post("/api/interchange/import", files={"file": ("big.zip", b"\x00" * 20_000)})
        assert r.status_code == 413 and "limit 10000 bytes" in r.json()["detail"]  # ACLAB_IMPORT_MAX_MB=0.01

        def chunks():
            yield b"--x\r\n"

        r = c.post(
            "/api/interchange/import", content=chunks(), headers={"content-type": "multipart/form-data; boundary=x"}
        )
        assert r.status_code == 411


def _still_csv(op) -> tuple[bytes, int]:
    """A CSV of a tip resting at a path task's start for 2 s (no contact: nothing for the force check)."""
    task = next(t for t in op.get("/api/tasks").json() if t["kind"] == "path")
    x0, y0 = task["spec"]["start"][:2]
    t = np.arange(2000) * 1e-3
    rows = "\n".join(f"{float(ti)!r},{float(x0 + 1e-4 * np.sin(ti)) * 1000!r},{y0 * 1000!r},0.0,0.0" for ti in t)
    return ("t,px,py,fx,fy\n" + rows + "\n").encode(), task["id"]


def test_a_rig_recording_upload_is_stored_as_a_device_trial_and_bad_fields_are_named(op):
    """POST /api/interchange/recording: a CSV with a column mapping → a trial with source "device" and its
    provenance; a bad mapping field, a missing task and a bad column are each a 422 naming the field."""
    data, task = _still_csv(op)
    defaults = op.get("/api/interchange/recording/defaults").json()
    assert defaults["bag"]["pose_topic"] == "/phantom/pose" and defaults["csv"]["time_column"] == "t"
    mapping = {"position_columns": ["px", "py"], "position_unit": "mm"}
    before = _count(op)
    r = op.post(
        "/api/interchange/recording",
        files={"file": ("still.csv", data)},
        data={"task_id": str(task), "mapping": json.dumps(mapping), "subject_code": "RIG-9"},
    )
    assert r.status_code == 200, r.text
    out = r.json()
    assert out["samples"] == 2000 and "penetration" in out["derived"] and _count(op) == before + 1
    trial = op.get(f"/api/trials/{out['trial_id']}").json()
    assert trial["source"] == "device" and trial["task_id"] == task
    for fields, loc, words in [
        (
            {"task_id": str(task), "mapping": json.dumps({"position_unit": "km"})},
            ["body", "mapping", "position_unit"],
            "mm",
        ),
        ({"task_id": "999999", "mapping": json.dumps(mapping)}, ["body", "task_id"], "no task 999999"),
        ({"mapping": json.dumps(mapping)}, ["body", "task_id"], "is required"),
        ({"task_id": str(task)}, ["body", "file"], "column 'x'"),
        (
            {"task_id": str(task), "mapping": json.dumps(mapping), "subject_code": "<img>"},
            ["body", "subject_code"],
            "pattern",
        ),
    ]:
        r = op.post("/api/interchange/recording", files={"file": ("still.csv", data)}, data=fields)
        assert r.status_code == 422, (fields, r.text)
        d = r.json()["detail"][0]
        assert d["loc"] == loc and words in d["msg"], d
    r = op.post("/api/interchange/recording", files={"file": ("notes.txt", b"x")}, data={"task_id": str(task)})
    assert r.status_code == 422 and "not a recording aclab reads" in r.json()["detail"][0]["msg"]
    assert _count(op) == before + 1
