"""Issue 24 §3, the import: bounded work and the API's own rules for every imported row, on a real server.

Each hostile upload gets a 4xx naming the file and the field, stores nothing, keeps the server's memory flat
(VmHWM, the peak RSS of the server process, read from /proc before and after) and never stalls the event
loop (/api/health keeps answering while the import runs)."""

from __future__ import annotations

import hashlib
import io
import json
import threading
import time
import zipfile

import httpx
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from backend.interchange.trial_file import trial_bytes
from bench.store_synthetic import synthetic_trial
from tests.support import operator_client

RUNS_TRIALS = False
pytestmark = pytest.mark.slow
MB = 10**6


def _rss(server, key: str = "VmHWM") -> float:
    """The server process's peak (VmHWM) or current (VmRSS) resident memory, MB."""
    for line in open(f"/proc/{server.pid}/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024 / MB
    raise AssertionError(key)


def _counts(op) -> tuple[int, int]:
    return len(op.get("/api/trials").json()), len(op.get("/api/subjects").json())


def _post(op, name: str, data: bytes) -> httpx.Response:
    return op.post("/api/interchange/import", files={"file": (name, data)}, timeout=120)


def _detail(r: httpx.Response) -> str:
    assert r.status_code == 422, r.text
    d = r.json()["detail"][0]
    assert d["loc"] == ["body", "file"], d
    return d["msg"]


def _zip(members: dict[str, bytes], method=zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def _manifest(files: list[tuple[str, bytes]]) -> bytes:
    return json.dumps(
        {
            "format": "aclab-study",
            "format_version": 1,
            "files": [{"path": p, "sha256": hashlib.sha256(d).hexdigest()} for p, d in files],
        }
    ).encode()


@pytest.fixture(scope="module")
def task(op):
    t = next(t for t in op.get("/api/tasks").json() if t["kind"] == "path")
    return {"kind": "path", "name": t["name"], "spec": t["spec"]}


def _trial(task: dict, *, code: str | None = "BX-1", seed: int = 0, **trial) -> bytes:
    return trial_bytes(synthetic_trial(400, seed=seed), {"task": task, "subject_code": code, "trial": trial})


def test_a_zip_bomb_is_refused_from_its_directory_with_flat_memory(server, op):
    """A 1 MiB zip of 1 GiB of zeros (the issue's bomb): 422 from the central directory alone, nothing
    unpacked, peak RSS unchanged."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        with z.open("trials/bomb.parquet", "w", force_zip64=True) as f:
            block = bytes(1 << 20)
            for _ in range(1024):
                f.write(block)
    data = buf.getvalue()
    assert len(data) < 1.1 * 2**20
    before, peak0 = _counts(op), _rss(server)
    t0 = time.monotonic()
    msg = _detail(_post(op, "bomb.zip", data))
    assert "unpack to 1073741824 bytes" in msg and "ACLAB_IMPORT_MAX_UNPACKED_MB" in msg and "bomb.zip" in msg
    assert time.monotonic() - t0 < 30 and _counts(op) == before
    assert _rss(server) - peak0 < 100, (peak0, _rss(server))


def test_a_manifest_listing_one_member_many_times_is_refused_while_the_server_answers(server, op):
    """The issue's 32 KiB zip whose manifest lists one 32 MiB member 64 times (it froze the server for
    24.5 s, websockets too): a 422 naming the manifest, the member unpacked at most once, and /api/health
    answering within 1 s all along."""
    member = bytes(32 * 2**20)
    data = _zip({"manifest.json": _manifest([("trials/t.parquet", member)] * 64), "trials/t.parquet": member})
    assert len(data) < 64 * 1024
    result: dict = {}

    def upload():
        with operator_client(server.base_url) as c:
            result["r"] = _post(c, "repeat.zip", data)

    lags = []
    worker = threading.Thread(target=upload)
    worker.start()
    with httpx.Client(base_url=server.base_url, timeout=60) as probe:
        while worker.is_alive() or len(lags) < 5:
            t0 = time.monotonic()
            assert probe.get("/api/health").status_code == 200
            lags.append(time.monotonic() - t0)
            time.sleep(0.02)
    worker.join()
    msg = _detail(result["r"])
    assert "repeat.zip/manifest.json" in msg and "listed more than once" in msg
    assert max(lags) < 1.0, f"health answered in up to {max(lags):.2f} s while the import ran"


def test_a_parquet_row_bomb_is_refused_from_its_footer(server, op, task):
    """A few KiB of Parquet claiming 3 M rows (it kept +893 MB): refused from the footer, RSS flat."""
    n = 3_000_000
    z = pa.array(np.zeros(n))
    table = pa.table({"t_sim [s]": z, "x [m]": z, "y [m]": z, "fx [N]": z, "fy [N]": z})
    doc = {"format": "aclab-trial", "format_version": 1, "task": task}
    table = table.replace_schema_metadata({b"aclab.trial": json.dumps(doc).encode()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd", row_group_size=n, data_page_size=1 << 30)
    data = sink.getvalue().to_pybytes()
    assert len(data) < 128 * 1024  # ~70 KB claiming 3 M rows × 5 float64 columns (120 MB as numbers)
    before, peak0 = _counts(op), _rss(server)
    msg = _detail(_post(op, "rows.parquet", data))
    assert "rows.parquet" in msg and "3000000 samples" in msg and "ACLAB_IMPORT_MAX_ROWS" in msg
    assert _counts(op) == before and _rss(server) - peak0 < 50


def test_deeply_nested_json_is_a_422_not_a_500(op, task):
    deep = b'{"format": "aclab-study", "format_version": 1, "files": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    msg = _detail(_post(op, "nested.zip", _zip({"manifest.json": deep})))
    assert "nested.zip/manifest.json" in msg and "nested too deeply" in msg
    good = _trial(task)
    subjects = b"[" * 50_000 + b"]" * 50_000
    files = [("subjects.json", subjects), ("trials/a.parquet", good)]
    msg = _detail(_post(op, "subj.zip", _zip({"manifest.json": _manifest(files), **dict(files)})))
    assert "subj.zip/subjects.json" in msg and "nested too deeply" in msg
    table = pq.read_table(pa.BufferReader(good))
    meta = b'{"format": "aclab-trial", "format_version": 1, "x": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    sink = pa.BufferOutputStream()
    pq.write_table(table.replace_schema_metadata({b"aclab.trial": meta}), sink)
    msg = _detail(_post(op, "deep.parquet", sink.getvalue().to_pybytes()))
    assert "deep.parquet" in msg and "nested too deeply" in msg
    params = {"p": 1}
    for _ in range(100):
        params = {"p": params}  # deep but parseable: refused before it is stored as JSON
    msg = _detail(_post(op, "params.parquet", _trial(task, params=params)))
    assert "params.parquet" in msg and "nested deeper than 64 levels" in msg


@pytest.mark.parametrize("code", ["<img src=x onerror=alert(1)>", "A\x00B", "../../etc", "x" * 65, " S1"])
def test_hostile_subject_codes_are_refused_like_the_api_refuses_them(op, task, code):
    before = _counts(op)
    msg = _detail(_post(op, "code.parquet", _trial(task, code=code)))
    assert "code.parquet" in msg and "subject_code" in msg
    # the same code through the API: refused by the same rule
    assert op.post("/api/subjects", json={"code": code}).status_code == 422
    subjects = json.dumps([{"code": code}]).encode()
    files = [("subjects.json", subjects), ("trials/a.parquet", _trial(task, code="BX-2"))]
    msg = _detail(_post(op, "s.zip", _zip({"manifest.json": _manifest(files), **dict(files)})))
    assert "s.zip/subjects.json" in msg and "[0].code" in msg
    assert _counts(op) == before


@pytest.mark.parametrize(
    "change, field",
    [
        ({"n_obstacles": 10**6}, "metadata task.spec.n_obstacles"),
        ({"K": float("nan")}, "metadata task.spec.K"),
        ({"K": -1.0}, "metadata task.spec.K"),
        ({"tube_radius": 1.0}, "metadata task.spec.tube_radius"),
        ({"bogus": 1}, "metadata task.spec.bogus"),
    ],
)
def test_hostile_task_snapshots_are_refused_like_the_api_refuses_them(op, task, change, field):
    before = _counts(op)
    bad = {**task, "spec": {**task["spec"], **change}}
    msg = _detail(_post(op, "spec.parquet", _trial(bad)))
    assert "spec.parquet" in msg and field in msg, msg
    body = json.dumps({"kind": "path", "name": "hostile", "spec": bad["spec"]})  # NaN as Python's json writes it
    r = op.post("/api/tasks", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422  # the API's own verdict on the same spec
    assert _counts(op) == before


def test_bad_workspace_times_and_member_names_name_the_field(op, task):
    ws = {"x_min": float("nan"), "x_max": 0.09, "y_min": -0.07, "y_max": 0.005, "z_min": -0.03, "z_max": 0.03}
    msg = _detail(_post(op, "ws.parquet", _trial({**task, "workspace": {**ws, "tau_max": [0.35] * 3}})))
    assert "metadata task.workspace.x_min" in msg
    msg = _detail(_post(op, "t.parquet", _trial(task, started_at="yesterday")))
    assert "metadata trial.started_at" in msg
    msg = _detail(_post(op, "slip.zip", _zip({"../evil.parquet": _trial(task)})))
    assert "member name is not a plain relative path" in msg
    before = _counts(op)
    many = _zip({f"f{i}.txt": b"" for i in range(10_001)}, zipfile.ZIP_STORED)
    msg = _detail(_post(op, "many.zip", many))
    assert "10001 entries" in msg
    assert _counts(op) == before
