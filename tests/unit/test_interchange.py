"""Open data in and out: the Parquet trial file, `aclab export` / `aclab import` (docs/interchange.md).

One small virtual cohort (2 subjects x 2 tasks) is simulated per module; every test reads it or its export."""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from sqlalchemy import func, select

from backend.analysis.datasets import build_datasets
from backend.analysis.progress import no_progress
from backend.analysis.segmenting import segments_of_trials
from backend.cohorts import run_cohort
from backend.db.engine import Database, Store
from backend.db.models import Protocol, ProtocolTask, Task, Trial
from backend.db.samples import read_trial
from backend.interchange.export import export_study, study_zip
from backend.interchange.importer import import_path, import_upload
from backend.interchange.trial_file import InterchangeError, read_trial_file
from device import contract
from tests.support import ROOT

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A store with a 'tiny' protocol (one path, one target task) and a 2-subject cohort on it; its export."""
    tmp = tmp_path_factory.mktemp("interchange")
    url = f"sqlite:///{tmp / 'source.db'}"
    db = Database(url)
    db.startup()
    with db.session() as s, s.begin():
        path = s.query(Task).filter_by(kind="path").order_by(Task.id).first()
        target = s.query(Task).filter_by(kind="target").order_by(Task.id).offset(4).first()
        p = Protocol(name="tiny")
        p.items = [ProtocolTask(position=0, task_id=path.id), ProtocolTask(position=1, task_id=target.id)]
        s.add(p)
    run_cohort(url, 2, 4, "tiny", workers=1)
    study = tmp / "study"
    manifest = export_study(url, study, protocol="tiny")
    return {"url": url, "tmp": tmp, "study": study, "manifest": manifest}


def _fresh(tmp_path, name="dest"):
    url = f"sqlite:///{tmp_path / f'{name}.db'}"
    Database(url).startup()
    return url


def _n_trials(url) -> int:
    with Database(url).session() as s:
        return s.scalar(select(func.count(Trial.id)))


def test_export_writes_tasks_subjects_trials_and_a_manifest_with_checksums(source):
    study, manifest = source["study"], source["manifest"]
    assert manifest["format"] == "aclab-study" and manifest["n_trials"] == 4 and manifest["protocol"] == "tiny"
    for f in manifest["files"]:
        assert hashlib.sha256((study / f["path"]).read_bytes()).hexdigest() == f["sha256"]
    tasks = json.loads((study / "tasks.json").read_text())
    assert [t["kind"] for t in tasks] == ["path", "target"]
    assert [s["code"] for s in json.loads((study / "subjects.json").read_text())] == ["C1-V01", "C1-V02"]
    table = pq.read_table(study / "trials" / "trial-000001.parquet")
    assert table.column_names == list(contract.CHANNEL_NAMES)
    assert [table.schema.field(n).metadata[b"unit"].decode() for n in table.column_names] == [
        u for _, u in contract.CHANNELS
    ]
    doc = json.loads(table.schema.metadata[b"aclab.trial"])
    assert doc["format_version"] == 1 and doc["subject_code"] == "C1-V01"
    assert doc["protocol"] == {"name": "tiny", "position": 0} and doc["task"]["kind"] == "path"


def test_round_trip_is_exact(source, tmp_path):
    dest = _fresh(tmp_path)
    out = import_path(dest, source["study"])
    assert out["trials"] == 4 and out["derived"] == []
    for orig, new in zip([1, 2, 3, 4], out["trial_ids"]):
        a, ma = read_trial(source["url"], orig)
        b, mb = read_trial(dest, new)
        assert a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))  # bit for bit
        assert mb["task_snapshot"] == ma["task_snapshot"] and mb["subject_code"] == ma["subject_code"]
        assert mb["source"] == "imported" and mb["status"] == ma["status"]
        assert (mb["m"], mb["q"], mb["dt_real"]) == (ma["m"], ma["q"], ma["dt_real"])
        assert mb["params"]["model"] == ma["params"]["model"]
        assert mb["params"]["import"]["original_trial_id"] == orig
        assert mb["task_id"] is not None  # the default protocol's task with the same spec


def test_reimport_skips_every_trial_already_stored_and_names_the_files(source, tmp_path):
    """Same samples (content hash) = the same trial: a second import of a study, or an import back into the
    store it came from, adds nothing and lists each skipped file with the stored trial it duplicates."""
    dest = _fresh(tmp_path)
    first = import_path(dest, source["study"])
    assert first["trials"] == 4 and first["skipped"] == []
    again = import_path(dest, source["study"])
    assert again["trials"] == 0 and again["trial_ids"] == [] and _n_trials(dest) == 4
    assert [s["file"] for s in again["skipped"]] == [f"trials/trial-{i:06d}.parquet" for i in (1, 2, 3, 4)]
    assert [s["trial_id"] for s in again["skipped"]] == first["trial_ids"]
    assert all(f"trial {t}" in s["reason"] for s, t in zip(again["skipped"], first["trial_ids"]))
    back = import_path(source["url"], source["study"])  # into the source store: the originals are there
    assert back["trials"] == 0 and [s["trial_id"] for s in back["skipped"]] == [1, 2, 3, 4]
    assert _n_trials(source["url"]) == 4


def test_a_duplicate_within_one_import_is_stored_once(source, tmp_path):
    folder = tmp_path / "twice"
    folder.mkdir()
    for name in ("a.parquet", "b.parquet"):
        shutil.copy(source["study"] / "trials" / "trial-000002.parquet", folder / name)
    shutil.copy(source["study"] / "trials" / "trial-000003.parquet", folder / "c.parquet")
    dest = _fresh(tmp_path)
    out = import_path(dest, folder)
    assert out["trials"] == 2 and _n_trials(dest) == 2
    assert out["skipped"] == [
        {"file": "b.parquet", "trial_id": None, "reason": "same samples as a.parquet in this import"}
    ]
    a, _ = read_trial(dest, out["trial_ids"][0])
    assert np.array_equal(a.view(np.uint64), read_trial(source["url"], 2)[0].view(np.uint64))


def test_study_zip_imports_like_the_folder(source, tmp_path):
    dest = _fresh(tmp_path)
    out = import_upload(dest, io.BytesIO(study_zip(source["url"], cohort=1)), "study.zip")
    assert out["trials"] == 4 and out["samples"] == sum(read_trial(source["url"], i)[0].shape[0] for i in range(1, 5))


def test_imported_study_builds_a_dataset_with_the_originals_segments(source, tmp_path):
    dest = _fresh(tmp_path)
    ids = import_path(dest, source["study"])["trial_ids"]
    out = build_datasets(no_progress, Store(dest), {"source": "imported"}, method="random", seed=0)
    assert sorted(d["kind"] for d in out["datasets"]) == ["path", "target"]
    orig = segments_of_trials(Store(source["url"]), [1, 2, 3, 4])
    new = segments_of_trials(Store(dest), ids)
    assert [(s.start, s.end, s.label, s.truth) for s in new] == [(s.start, s.end, s.label, s.truth) for s in orig]


def _minimal(source, trial_id: int, tmp_path, names=("t_sim", "x", "y", "fx", "fy"), units=None, mutate=None):
    """A 'foreign' file: only some channels of a stored trial, units in the column names ("x [m]")."""
    a, meta = read_trial(source["url"], trial_id)
    cols = {n: a[:, contract.COL[n]].copy() for n in names}
    if mutate:
        mutate(cols)
    units = {**dict(contract.CHANNELS), **(units or {})}
    table = pa.table({("time" if n == "t_sim" else n) + f" [{units[n]}]": v for n, v in cols.items()})
    doc = {"format": "aclab-trial", "format_version": 1, "task": meta["task_snapshot"], "subject_code": "EXT-01"}
    table = table.replace_schema_metadata({b"aclab.trial": json.dumps(doc).encode()})
    path = tmp_path / f"foreign-{trial_id}.parquet"
    pq.write_table(table, path)
    return path, a


def test_minimal_foreign_recording_is_completed_from_the_task_geometry(source, tmp_path):
    dest = _fresh(tmp_path)
    path_file, orig = _minimal(source, 1, tmp_path)  # trial 1: the path task
    out = import_path(dest, path_file)
    b, meta = read_trial(dest, out["trial_ids"][0])
    assert meta["subject_code"] == "EXT-01" and set(out["derived"]) >= {"penetration", "vx", "vy", "t_cpu"}
    col = contract.COL
    for n in ("t_sim", "x", "y", "fx", "fy"):
        assert np.array_equal(b[:, col[n]], orig[:, col[n]])
    follow = orig[:, col["phase"]] == contract.Phase.FOLLOW  # the servo loop enforced the tube there
    assert follow.sum() > 1000
    np.testing.assert_allclose(b[follow, col["penetration"]], orig[follow, col["penetration"]], atol=1e-12)
    np.testing.assert_allclose(b[:, col["vx"]], np.gradient(orig[:, col["x"]], orig[:, col["t_sim"]]))
    assert np.isnan(b[:, col["q0"]]).all() and (b[:, col["intent"]] == 0).all()
    # the force alone decides the segments: the same cuts as the original trial
    orig_segs = segments_of_trials(Store(source["url"]), [1])
    assert [(s.start, s.end) for s in segments_of_trials(Store(dest), out["trial_ids"])] == [
        (s.start, s.end) for s in orig_segs
    ]
    target_file, torig = _minimal(source, 2, tmp_path)  # trial 2: the target task
    tb, _ = read_trial(dest, import_path(dest, target_file)["trial_ids"][0])
    inside = torig[:, col["penetration"]] > 0  # pushing into the active wall
    assert inside.sum() > 100
    assert np.array_equal(tb[inside, col["element"]], torig[inside, col["element"]])
    np.testing.assert_allclose(tb[inside, col["penetration"]], torig[inside, col["penetration"]], atol=1e-12)


def _set(name, row, value):
    def mutate(cols):
        cols[name][row] = value

    return mutate


@pytest.mark.parametrize(
    "kwargs, column, row, words",
    [
        ({"units": {"x": "mm"}}, "x [mm]", None, "unit 'mm', expected 'm'"),
        ({"names": ("t_sim", "x", "y", "fx")}, "fy", None, "required channel missing"),
        ({"mutate": _set("t_sim", 500, 0.1)}, "t_sim", 500, "time not increasing"),
        ({"mutate": lambda c: c.__setitem__("t_sim", c["t_sim"] * 2)}, "t_sim", 1, "expected 0.001 s"),
        ({"mutate": _set("fx", 77, np.nan)}, "fx", 77, "not a finite number"),
    ],
)
def test_bad_foreign_files_name_file_column_and_row_and_store_nothing(source, tmp_path, kwargs, column, row, words):
    dest = _fresh(tmp_path)
    path, _ = _minimal(source, 1, tmp_path, **kwargs)
    with pytest.raises(InterchangeError) as err:
        import_path(dest, path)
    e = err.value
    assert e.file == str(path) and e.column == column and e.row == row and words in e.reason
    assert str(path) in str(e) and _n_trials(dest) == 0


def test_a_damaged_study_imports_nothing(source, tmp_path):
    dest = _fresh(tmp_path)
    study = tmp_path / "study"
    shutil.copytree(source["study"], study)
    last = study / "trials" / "trial-000004.parquet"
    data = bytearray(last.read_bytes())
    data[len(data) // 2] ^= 0xFF
    last.write_bytes(bytes(data))
    with pytest.raises(InterchangeError, match="trial-000004.parquet.*sha256"):
        import_path(dest, study)
    assert _n_trials(dest) == 0
    # a study whose files all match the manifest but one is not valid: checked before anything is written
    bad = study / "trials" / "trial-000004.parquet"
    shutil.copy(source["study"] / "trials" / "trial-000004.parquet", bad)
    (study / "trials" / "trial-000003.parquet").unlink()
    with pytest.raises(InterchangeError, match="trial-000003.parquet.*missing"):
        import_path(dest, study)
    assert _n_trials(dest) == 0


def test_garbage_file_and_missing_metadata_are_refused(source, tmp_path):
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"PAR1 not really")
    with pytest.raises(InterchangeError, match="not a readable Parquet file"):
        read_trial_file(junk)
    plain = tmp_path / "plain.parquet"
    pq.write_table(pa.table({"t [s]": [0.0, 0.001]}), plain)
    with pytest.raises(InterchangeError, match="no aclab.trial metadata"):
        read_trial_file(plain)


def test_cli_export_and_import(source, tmp_path):
    env = dict(os.environ, ACLAB_DATA_DIR=str(tmp_path / "data"), DATABASE_URL=source["url"])

    def run(*a):
        return subprocess.run(
            [sys.executable, "-m", "backend.cli", *a],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )

    r = run("export", "--trials", "1,3", "--out", str(tmp_path / "s2"))
    assert r.returncode == 0, r.stderr
    assert "exported 2 trials" in r.stdout
    assert sorted(p.name for p in (tmp_path / "s2" / "trials").iterdir()) == [
        "trial-000001.parquet",
        "trial-000003.parquet",
    ]
    r = run("export", "--protocol", "no-such", "--out", str(tmp_path / "s3"))
    assert r.returncode == 2 and "no-such" in r.stderr and "protocol" in r.stderr
    env["DATABASE_URL"] = _fresh(tmp_path, "cli")
    r = run("import", str(tmp_path / "s2"))
    assert r.returncode == 0, r.stderr
    assert "imported 2 trials" in r.stdout and _n_trials(env["DATABASE_URL"]) == 2
    r = run("import", str(tmp_path / "s2"))  # again: skipped, each file named, nothing added
    assert r.returncode == 0, r.stderr
    assert "imported 0 trials" in r.stdout and "skipped 2 file(s)" in r.stdout
    assert "trials/trial-000001.parquet: already in the store as trial 1" in r.stdout
    assert "trials/trial-000003.parquet: already in the store as trial 2" in r.stdout
    assert _n_trials(env["DATABASE_URL"]) == 2
    bad, _ = _minimal(source, 1, tmp_path, units={"fx": "kN"})
    r = run("import", str(bad))
    assert r.returncode == 2 and "column 'fx [kN]'" in r.stderr and str(bad) in r.stderr
    assert _n_trials(env["DATABASE_URL"]) == 2
