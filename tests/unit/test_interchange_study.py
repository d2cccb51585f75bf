"""A study others can read (issue 30 §3): the BIDS-Motion-style layout beside the Parquet files, a manifest with
each file's task, kind, status, source and recording times and its JSON Schema, and an import that keeps the
recording times and source, warns on files outside the manifest and refuses the changes it can detect (a
flipped byte in a single file, float32, forces × 1000).  One small virtual cohort per module."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil

import jsonschema_rs
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from backend.cohorts import run_cohort
from backend.db.engine import Database
from backend.db.models import Protocol, ProtocolTask, Task, Trial
from backend.db.samples import read_trial
from backend.interchange import bids
from backend.interchange.export import export_study
from backend.interchange.importer import import_path
from backend.interchange.manifest import manifest_schema
from backend.interchange.trial_file import InterchangeError, read_trial_file, trial_bytes
from device import contract
from tests.support import ROOT

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A store with a one-subject cohort on a two-task protocol (path, target) and its export."""
    tmp = tmp_path_factory.mktemp("study")
    url = f"sqlite:///{tmp / 'source.db'}"
    db = Database(url)
    db.startup()
    with db.session() as s, s.begin():
        path = s.query(Task).filter_by(kind="path").order_by(Task.id).first()
        target = s.query(Task).filter_by(kind="target").order_by(Task.id).first()
        p = Protocol(name="two")
        p.items = [ProtocolTask(position=0, task_id=path.id), ProtocolTask(position=1, task_id=target.id)]
        s.add(p)
    run_cohort(url, 1, 5, "two", workers=1)
    folder = tmp / "study"
    return {"url": url, "tmp": tmp, "folder": folder, "manifest": export_study(url, folder, protocol="two")}


def _fresh(tmp_path, name="dest"):
    url = f"sqlite:///{tmp_path / f'{name}.db'}"
    Database(url).startup()
    return url


def _trial_entries(manifest):
    return [f for f in manifest["files"] if f.get("role") == "trial"]


def test_manifest_tells_each_trial_file_and_validates_against_the_committed_schema(study):
    manifest, folder = study["manifest"], study["folder"]
    committed = json.loads((ROOT / "docs" / "manifest.schema.json").read_text())
    assert committed == manifest_schema()  # regenerate with: python -m backend.interchange.manifest
    assert json.loads((folder / "manifest.schema.json").read_text()) == committed
    validator = jsonschema_rs.validator_for(committed)
    assert validator.is_valid(manifest)
    for f in manifest["files"]:
        assert hashlib.sha256((folder / f["path"]).read_bytes()).hexdigest() == f["sha256"]
        assert f["role"] in ("trial", "tasks", "subjects", "schema", "bids")
    entries = _trial_entries(manifest)
    assert [e["kind"] for e in entries] == ["path", "target"]
    for e in entries:
        _, meta = read_trial(study["url"], e["trial_id"])
        assert e["status"] == meta["status"] and e["source"] == "virtual" == meta["source"]
        assert e["task"] == {"id": meta["task_id"], "name": e["task"]["name"], "kind": meta["task_snapshot"]["kind"]}
        assert e["started_at"] == meta["started_at"].isoformat() and e["ended_at"] == meta["ended_at"].isoformat()
        assert e["dtype"] == "float64" and e["samples"] == meta["n_samples"] and e["subject_code"] == "C1-V01"
    broken = json.loads(json.dumps(manifest))
    del broken["files"][0]["sha256"]
    assert not validator.is_valid(broken)
    broken["files"][0]["sha256"] = "xyz"
    assert not validator.is_valid(broken)


def _read_tsv(path):
    with open(path, newline="") as f:
        return list(csv.reader(f, delimiter="\t"))


def test_bids_layout_holds_every_trial_with_units_and_code_tables(study):
    folder, manifest = study["folder"] / "bids", study["manifest"]
    desc = json.loads((folder / "dataset_description.json").read_text())
    assert desc["BIDSVersion"] and desc["DatasetType"] == "raw" and desc["Name"].startswith("aclab study")
    part = _read_tsv(folder / "participants.tsv")
    assert part[0] == ["participant_id", "aclab_code", "age_band", "handedness"] and part[1][:2] == [
        "sub-C1V01",
        "C1-V01",
    ]
    for e, task in zip(_trial_entries(manifest), ("path", "target")):
        samples, meta = read_trial(study["url"], e["trial_id"])
        stem = folder / bids.stem("C1V01", f"{task}{meta['task_id']}", 1)
        rows = _read_tsv(f"{stem}_motion.tsv")
        channels = _read_tsv(f"{stem}_channels.tsv")
        assert channels[0][:3] == ["name", "units", "type"] and len(rows) == len(samples)
        names = [c[0] for c in channels[1:]]
        assert len(rows[0]) == len(names) and names[0] == "t_sim"
        units = dict(contract.CHANNELS)
        for name, unit in ((c[0], c[1]) for c in channels[1:]):
            assert unit == {"1": "n/a", "N·m": "N.m"}.get(units[name], units[name])
        got = np.array([[np.nan if v == "n/a" else float(v) for v in r] for r in rows])
        want = samples[:, [contract.COL[n] for n in names]]
        assert np.array_equal(got.view(np.uint64), want.view(np.uint64))  # bit for bit through text
        codes = json.loads(open(f"{stem}_channels.json").read())
        assert codes["phase"]["Levels"] == {str(int(p)): p.label for p in contract.Phase}
        assert codes["intent"]["Levels"]["1"] == "intentional" and codes["fx"]["Units"] == "N"
        side = json.loads(open(f"{stem}_motion.json").read())
        assert side["SamplingFrequency"] == 1000 and side["RecordingDuration"] == len(samples) / 1000
        assert side["aclab"]["id"] == e["trial_id"] and side["TaskName"] == f"{task}{meta['task_id']}"


def test_import_keeps_recording_times_and_the_original_source(study, tmp_path):
    dest = _fresh(tmp_path)
    out = import_path(dest, study["folder"])
    assert out["trials"] == 2 and out["warnings"] == []
    for e, new in zip(_trial_entries(study["manifest"]), out["trial_ids"]):
        _, a = read_trial(study["url"], e["trial_id"])
        _, b = read_trial(dest, new)
        assert (b["started_at"], b["ended_at"]) == (a["started_at"], a["ended_at"])
        assert b["source"] == "imported" and b["params"]["import"]["original_source"] == "virtual"


def test_a_file_outside_the_manifest_is_named_in_a_warning(study, tmp_path):
    folder = tmp_path / "study"
    shutil.copytree(study["folder"], folder)
    (folder / "trials" / "notes.txt").write_text("extra")
    shutil.copy(folder / "trials" / "trial-000001.parquet", folder / "trials" / "trial-000099.parquet")
    out = import_path(_fresh(tmp_path), folder)
    assert out["trials"] == 2 and out["warnings"] == [
        "trials/notes.txt: not listed in the manifest (ignored, not imported)",
        "trials/trial-000099.parquet: not listed in the manifest (ignored, not imported)",
    ]


def test_one_flipped_byte_in_a_single_trial_file_is_refused(study, tmp_path):
    """Single-byte flips across a lone trial file (no manifest to check it against): every flip that changes
    what would be stored — a sample, the metadata, the structure — is refused (page CRC32, the file's own
    samples/metadata sha256); the only flips a lone file cannot reveal leave the stored content identical
    (e.g. a letter of the footer's `created_by` string), and nothing is stored for a refused one."""
    original = study["folder"] / "trials" / "trial-000001.parquet"
    data = original.read_bytes()
    cols0, doc0 = read_trial_file(original)
    dest = _fresh(tmp_path)
    refused = 0
    for k, pos in enumerate(np.linspace(8, len(data) - 9, 48).astype(int)):
        bad = bytearray(data)
        bad[pos] ^= 0x10
        try:
            cols, doc = read_trial_file(bytes(bad), f"flip-{k}")
        except InterchangeError as exc:
            assert exc.file == f"flip-{k}"
            refused += 1
            continue
        assert doc == doc0 and all(np.array_equal(cols[n].view(np.uint64), cols0[n].view(np.uint64)) for n in cols0)
    assert refused >= 46, refused
    path = tmp_path / "flip.parquet"
    bad = bytearray(data)
    bad[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(bad))
    with pytest.raises(InterchangeError, match="flip.parquet"):
        import_path(dest, path)
    out = import_path(dest, original)
    assert out["trials"] == 1 and out["trial_ids"] == [1]  # the intact file imports (the first trial stored)


def test_float32_and_forces_times_1000_are_refused_naming_the_column(study, tmp_path):
    dest = _fresh(tmp_path)
    src = study["folder"] / "trials" / "trial-000001.parquet"
    table = pq.read_table(src)
    f32 = pa.table(
        [pa.array(c.to_numpy().astype(np.float32)) for c in table.columns],
        schema=pa.schema([f.with_type(pa.float32()) for f in table.schema], metadata=table.schema.metadata),
    )
    pq.write_table(f32, tmp_path / "f32.parquet")
    with pytest.raises(InterchangeError) as err:
        import_path(dest, tmp_path / "f32.parquet")
    assert err.value.column == "t_sim" and "type float, expected double" in err.value.reason
    samples, meta = read_trial(study["url"], 1)
    doc = json.loads(table.schema.metadata[b"aclab.trial"])
    scaled = samples.copy()
    scaled[:, [contract.COL["fx"], contract.COL["fy"]]] *= 1000  # mN written as N, the file rewritten properly
    (tmp_path / "kilo.parquet").write_bytes(trial_bytes(scaled, {k: doc[k] for k in ("task", "subject_code", "trial")}))
    with pytest.raises(InterchangeError) as err:
        import_path(dest, tmp_path / "kilo.parquet")
    assert err.value.column == "fx" and "1e+03 × K·penetration" in err.value.reason
    milli = samples.copy()
    milli[:, contract.COL["penetration"]] *= 1000  # penetration in mm
    (tmp_path / "mm.parquet").write_bytes(trial_bytes(milli, {k: doc[k] for k in ("task", "subject_code", "trial")}))
    with pytest.raises(InterchangeError, match="0.001 × K·penetration"):
        import_path(dest, tmp_path / "mm.parquet")
    with Database(dest).session() as s:
        assert s.query(Trial).count() == 0
