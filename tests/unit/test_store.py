"""The store: migrations from an empty database, chunk encodings, the incremental writer (including a
crashed writer process), bulk writes, CSV/npz export."""

from __future__ import annotations

import io
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import zstandard
from sqlalchemy import inspect, select, text

from backend.db import Database
from backend.db.migrate import current_revision, downgrade, head_revision, upgrade_to_head
from backend.db.models import Base, SampleChunk, Task, Trial
from backend.db.sample_codec import decode_chunk, encode_chunk
from backend.db.sample_writer import TrialWriter, encode_samples, write_trial, write_trials
from backend.db.samples import CHANNELS, csv_header, iter_csv, read_trial, trial_npz
from bench.store_synthetic import synthetic_trial
from tests.support import ROOT

C = len(CHANNELS)


@pytest.fixture()
def db(store_url):
    """A started store on each backend: a SQLite file and a PostgreSQL database (tests/pg.py)."""
    d = Database(store_url)
    d.startup()
    return d


def _sqlite(db) -> bool:
    return db.engine.dialect.name == "sqlite"


def _task_id(db) -> int:
    with db.session() as s:
        return s.scalar(select(Task.id).where(Task.kind == "path").order_by(Task.id))


def test_migrations_from_empty_database_create_every_table_and_roundtrip(store_url):
    d = Database(store_url)
    assert inspect(d.engine).get_table_names() == []
    upgrade_to_head(d.engine)
    tables = set(inspect(d.engine).get_table_names())
    assert set(Base.metadata.tables) <= tables
    assert {
        "samples",
        "trials",
        "cohorts",
        "segments",
        "datasets",
        "dataset_segments",
        "fitted_models",
        "evaluations",
        "reports",
    } <= tables
    assert current_revision(d.engine) == head_revision()
    downgrade(d.engine, "base")
    assert set(inspect(d.engine).get_table_names()) <= {"alembic_version"}
    upgrade_to_head(d.engine)
    assert set(Base.metadata.tables) <= set(inspect(d.engine).get_table_names())


def test_startup_loads_defaults_once_and_sets_wal(db):
    with db.session() as s:
        if _sqlite(db):
            assert s.scalar(text("PRAGMA journal_mode")) == "wal"
            assert s.scalar(text("PRAGMA synchronous")) == 1  # NORMAL
            assert s.scalar(text("PRAGMA foreign_keys")) == 1
        else:
            assert s.scalar(text("SELECT current_setting('server_version_num')::int")) >= 150000
        n_tasks = len(s.scalars(select(Task)).all())
    assert n_tasks == 20
    again = db.startup()
    assert again["defaults_loaded"] is False
    with db.session() as s:
        assert len(s.scalars(select(Task)).all()) == 20


@pytest.mark.parametrize("encoding", ["f64", "f64-shuffle", "f64-zlib1", "f64-shuffle-zstd3"])
def test_lossless_encodings_roundtrip_bitwise(encoding):
    a = synthetic_trial(317, seed=3)
    a[5, 14] = np.nan  # odd values survive too
    a[6, 15] = -0.0
    out = decode_chunk(encode_chunk(a, encoding), len(a), C, encoding)
    assert np.array_equal(out.view(np.uint64), a.view(np.uint64))  # bit patterns, NaN and -0.0 included


@pytest.mark.parametrize("encoding", ["f64-shuffle", "f64-shuffle-zstd1", "f64-shuffle-zstd3"])
def test_shuffled_blobs_are_numpys_byte_transpose_of_the_channel_major_chunk(encoding):
    """The shuffled float64 chunk format, against numpy's own transposes: channel-major, byte k of every value together."""
    a = synthetic_trial(250, seed=5)
    a[7, 3] = np.nan
    ref = np.ascontiguousarray(a.T).view(np.uint8).reshape(-1, 8).T.tobytes()
    if encoding.endswith("zstd1") or encoding.endswith("zstd3"):
        ref = zstandard.ZstdCompressor(level=int(encoding[-1])).compress(ref)
    assert encode_chunk(a, encoding) == ref
    assert encode_chunk(a[10:130], encoding) != ref  # a different chunk gives different bytes


def test_float32_encoding_keeps_times_exact_and_the_rest_to_float32_precision():
    a = synthetic_trial(400, seed=4)
    out = decode_chunk(encode_chunk(a, "f32-shuffle-zstd3"), len(a), C, "f32-shuffle-zstd3")
    assert np.array_equal(out[:, :2], a[:, :2])
    np.testing.assert_array_equal(out[:, 2:], a[:, 2:].astype(np.float32).astype(np.float64))
    assert not np.array_equal(out[:, 2:], a[:, 2:])  # it really is lossy beyond float32


def test_unknown_encoding_and_bad_shape_are_refused(db):
    with pytest.raises(ValueError, match="encoding"):
        encode_chunk(np.zeros((2, C)), "f16-lz4")
    w = TrialWriter.open(db, task_id=_task_id(db), source="mouse")
    with pytest.raises(ValueError, match=r"samples: expected an array of shape \(n, 33\)"):
        w.write_chunk(np.zeros((10, C - 1)))
    with pytest.raises(ValueError, match="source"):
        TrialWriter.open(db, task_id=_task_id(db), source="keyboard")


def test_writer_commits_each_chunk_and_reads_back(db):
    a = synthetic_trial(1234, seed=1)
    tid = _task_id(db)
    w = TrialWriter.open(db.url, task_id=tid, source="mouse", params={"note": "x"})
    for i in range(0, len(a), 250):
        w.write_chunk(a[i : i + 250])
        with db.session() as s:  # visible to another connection right after each chunk
            assert s.get(Trial, w.trial_id).n_samples == min(i + 250, len(a))
    w.finish("completed", m=1.001, q=-0.002, dt_real=1.2e-3)
    out, meta = read_trial(db.url, w.trial_id)
    assert out.shape == a.shape and np.array_equal(out, a)
    assert meta["status"] == "completed" and meta["n_samples"] == 1234 and meta["task_kind"] == "path"
    assert (meta["m"], meta["q"], meta["dt_real"]) == (1.001, -0.002, 1.2e-3)
    with db.session() as s:
        chunks = s.scalars(
            select(SampleChunk).where(SampleChunk.trial_id == w.trial_id).order_by(SampleChunk.chunk)
        ).all()
        assert [c.n for c in chunks] == [250, 250, 250, 250, 234]
        assert [c.t_first for c in chunks] == [a[i, 0] for i in range(0, 1234, 250)]


def test_trial_keeps_its_task_snapshot_when_the_task_is_edited(db):
    tid = _task_id(db)
    with db.session() as s:
        spec_before = dict(s.get(Task, tid).spec)
    trial = write_trial(db, synthetic_trial(10), task_id=tid, source="virtual")
    with db.session() as s, s.begin():
        t = s.get(Task, tid)
        t.spec = {**t.spec, "tube_radius": 0.003}
    _, meta = read_trial(db, trial)
    assert meta["task_spec"] == spec_before and meta["task_snapshot"]["workspace"]["x_max"] == 0.09


CRASHING_WRITER = textwrap.dedent("""
    import os, signal, sys
    sys.path.insert(0, {root!r})
    from backend.db.sample_writer import TrialWriter
    from bench.store_synthetic import synthetic_trial
    a = synthetic_trial(2000, seed=7)
    w = TrialWriter.open({url!r}, task_id={task_id}, source="virtual")
    print(w.trial_id, flush=True)
    for i in range(0, 1000, 250):
        w.write_chunk(a[i:i + 250])
    os.kill(os.getpid(), signal.SIGKILL)      # crash mid-trial: no finish(), no clean exit
""")


def test_crashed_writer_process_leaves_committed_chunks_and_startup_marks_interrupted(db):
    code = CRASHING_WRITER.format(root=str(ROOT), url=db.url, task_id=_task_id(db))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -9, proc.stderr
    trial_id = int(proc.stdout.split()[0])
    fresh = Database(db.url)  # as a new server process would
    with fresh.session() as s:
        assert s.get(Trial, trial_id).status == "running"
        if _sqlite(db):
            assert s.scalar(text("PRAGMA integrity_check")) == "ok"
    report = fresh.startup()
    assert report["interrupted"] == 1
    out, meta = read_trial(fresh, trial_id)
    assert meta["status"] == "interrupted" and meta["n_samples"] == 1000
    assert np.array_equal(out, synthetic_trial(2000, seed=7)[:1000])


def test_bulk_write_of_a_cohort_in_one_transaction(db):
    tid = _task_id(db)
    arrays = [synthetic_trial(n, seed=n) for n in (0, 1, 777, 2500)]
    ids = write_trials(
        db, [dict(samples=a, task_id=tid, source="virtual", params={"seed": k}) for k, a in enumerate(arrays)]
    )
    for k, (i, a) in enumerate(zip(ids, arrays)):
        out, meta = read_trial(db, i)
        assert out.shape == (len(a), C) and np.array_equal(out, a)
        assert meta["params"] == {"seed": k} and meta["status"] == "completed"
    with pytest.raises(ValueError, match="task_id"):  # one bad trial → nothing of the batch stored
        write_trials(db, [dict(samples=arrays[2], task_id=tid), dict(samples=arrays[2], task_id=999999)])
    with db.session() as s:
        assert len(s.scalars(select(Trial)).all()) == 4


def test_pre_encoded_trials_store_the_same_samples_and_a_mismatch_is_refused(db):
    """A worker's encode_samples result stores exactly what the raw array would (same chunks, bit for bit);
    chunks encoded with another chunk size or encoding are refused naming `samples`, and nothing is stored."""
    tid = _task_id(db)
    a = synthetic_trial(1234, seed=5)
    raw, pre = write_trials(db, [dict(samples=a, task_id=tid), dict(samples=encode_samples(a), task_id=tid)])
    assert np.array_equal(read_trial(db, pre)[0], a) and read_trial(db, pre)[1]["n_samples"] == 1234
    with db.session() as s:
        blobs = [
            [
                c.data
                for c in s.scalars(select(SampleChunk).where(SampleChunk.trial_id == i).order_by(SampleChunk.chunk))
            ]
            for i in (raw, pre)
        ]
    assert blobs[0] == blobs[1] and len(blobs[0]) == 5
    for bad in (encode_samples(a, chunk_samples=100), encode_samples(a, encoding="f64-shuffle-zstd3")):
        with pytest.raises(ValueError, match="samples: encoded as"):
            write_trials(db, [dict(samples=a, task_id=tid), dict(samples=bad, task_id=tid)])
    with db.session() as s:
        assert len(s.scalars(select(Trial)).all()) == 2


def test_csv_has_one_row_per_sample_and_named_columns_with_units(db):
    a = synthetic_trial(600, seed=2)
    trial = write_trial(db, a, task_id=_task_id(db), source="mouse")
    text_ = b"".join(iter_csv(db, trial)).decode("utf-8")
    every = text_.splitlines()
    meta = [ln for ln in every if ln.startswith("# ")]
    assert every[: len(meta)] == meta and f"# trial: {trial}" in meta  # the metadata lines come first
    lines = every[len(meta) :]
    assert lines[0] == csv_header() and lines[0].startswith("t_sim [s],t_cpu [s],q0 [rad]")
    assert "tau_cmd0 [N·m]" in lines[0].split(",") and "vx [m/s]" in lines[0].split(",")
    assert len(lines) == 1 + 600
    back = np.loadtxt(io.StringIO(text_), delimiter=",", skiprows=len(meta) + 1)
    assert np.array_equal(back, a)  # %.17g is exact for float64
    npz = np.load(io.BytesIO(trial_npz(db, trial)))
    assert np.array_equal(npz["samples"], a) and list(npz["channels"]) == [n for n, _ in CHANNELS]


def test_csv_rows_are_the_shortest_exact_text_of_every_value():
    """csv_rows value by value: each text reads back to the same float64 bit for bit (negative zero and
    subnormals too) and is no longer than Python's repr (the shortest such text); NaN and infinities
    survive, and numpy's parser reads the whole text back."""
    from backend.db.samples import csv_rows

    rng = np.random.default_rng(7)
    a = rng.standard_normal((300, 5)) * 10.0 ** rng.integers(-300, 300, size=(300, 5))
    a[0] = [0.0, -0.0, 1.0, 1e-320, 2.0**-1074]  # zero, negative zero, integer-valued, subnormals
    a[1, 2] = np.nan
    text = csv_rows(a).decode("ascii")
    cells = [line.split(",") for line in text.splitlines()]
    assert len(cells) == 300 and text.endswith("\n")
    got = np.array([[float(c) for c in row] for row in cells])
    assert np.array_equal(got.view(np.int64)[~np.isnan(a)], a.view(np.int64)[~np.isnan(a)])  # bit for bit, -0.0 too
    assert cells[1][2] == "nan"
    assert all(len(c) <= len(repr(float(v))) for row, vals in zip(cells, a) for c, v in zip(row, vals))  # shortest
    assert np.array_equal(np.loadtxt(io.StringIO(text), delimiter=","), a, equal_nan=True)
    b = a.copy()
    b[3, 1], b[4, 4] = np.inf, -np.inf  # JSON has no infinity: numpy writes this chunk
    back = np.loadtxt(io.BytesIO(csv_rows(b)), delimiter=",")
    assert np.array_equal(back, b, equal_nan=True) and np.isposinf(back[3, 1]) and np.isneginf(back[4, 4])
    assert csv_rows(np.empty((0, 5))) == b"" and csv_rows(a[:1, :1]) == b"0.0\n"


def test_trial_writer_as_the_device_recorder_sink(db):
    from device.recorder import Recorder

    w = TrialWriter.open(db, task_id=_task_id(db), source="mouse")
    rec = Recorder(sink=w, chunk_samples=250)
    rows = synthetic_trial(640, seed=9)
    for row in rows:
        rec.append(tuple(float(v) for v in row))
        if len(rec.to_array()) == 500:
            assert read_trial(db, w.trial_id)[1]["n_samples"] == 500  # two full chunks already stored
    rec.flush()
    w.finish("completed")
    out, meta = read_trial(db, w.trial_id)
    assert meta["n_samples"] == 640 and np.array_equal(out, rec.to_array()) and np.array_equal(out, rows)


def test_migration_renders_for_postgresql_without_sqlite_only_sql():
    """DATABASE_URL may point at PostgreSQL: the migration's offline DDL for that dialect must build."""
    from alembic import command

    from backend.db.migrate import alembic_config

    buf = io.StringIO()
    cfg = alembic_config("postgresql://aclab@localhost/aclab")
    cfg.output_buffer = buf
    command.upgrade(cfg, "head", sql=True)
    ddl = buf.getvalue()
    for table in Base.metadata.tables:
        assert f"CREATE TABLE {table} " in ddl
    assert "BYTEA" in ddl and "TIMESTAMP WITH TIME ZONE" in ddl and "PRAGMA" not in ddl


def test_numba_byte_shuffle_matches_the_numpy_transpose_definition():
    from backend.db.sample_codec import _pack, _unpack

    cols = np.ascontiguousarray(synthetic_trial(123, seed=8).T)
    ref = np.ascontiguousarray(cols.view(np.uint8).reshape(-1, 8).T).tobytes()  # byte k of every value
    assert _pack(cols, True) == ref
    back = _unpack(np.frombuffer(ref, dtype=np.uint8), "<f8", True)
    assert np.array_equal(back.view(np.uint64), cols.ravel().view(np.uint64))
    c32 = cols.astype("<f4")
    assert _pack(c32, True) == np.ascontiguousarray(c32.view(np.uint8).reshape(-1, 4).T).tobytes()
