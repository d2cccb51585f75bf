"""Issue 24 §3, the import's bounded work, measured on a real `aclab serve`: for each hostile upload of the
issue — a 1 MiB zip of 1 GiB of zeros, a 32 KiB zip whose manifest lists one 32 MiB member 64 times, a small
Parquet file claiming 3 M rows, a deeply nested manifest — and a legal but heavy one (960 MB to unpack and
hash) — the answer (status, message), the time to it,
the server's peak-RSS growth (VmHWM from /proc), and the longest /api/health answer while it ran (polled every
20 ms from another thread).  The issue measured on main 048c214: the repeated-member zip froze the server for
24.5 s; the zip bomb took RSS 538 → 2,580 MB; the row bomb kept +893 MB; the nested manifest was a 500.

    .venv/bin/python bench/bench_import_bounds.py
"""

from __future__ import annotations

import hashlib
import io
import json
import sys
import tempfile
import threading
import time
import zipfile
from pathlib import Path

import httpx
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402
from tests.support import live_server, operator_client  # noqa: E402

MB = 10**6


def hwm(pid: int) -> float:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024 / MB
    return float("nan")


def zip_bomb() -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        with z.open("trials/bomb.parquet", "w", force_zip64=True) as f:
            for _ in range(1024):
                f.write(bytes(1 << 20))
    return buf.getvalue()


def repeated_member() -> bytes:
    member = bytes(32 * 2**20)
    sha = hashlib.sha256(member).hexdigest()
    manifest = {
        "format": "aclab-study",
        "format_version": 1,
        "files": [{"path": "trials/t.parquet", "sha256": sha}] * 64,
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("manifest.json", json.dumps(manifest))
        z.writestr("trials/t.parquet", member)
    return buf.getvalue()


def heavy_but_within_the_caps() -> bytes:
    """30 distinct 32 MiB members (960 MB unpacked, under the 1024 MB cap), each listed once: unpacked to disk
    and hashed in the worker thread — real work, so the health probe shows whether the server stays free."""
    files = [(f"trials/t{k:02d}.parquet", bytes([k]) * (32 * 2**20)) for k in range(30)]
    manifest = {
        "format": "aclab-study",
        "format_version": 1,
        "files": [{"path": p, "sha256": hashlib.sha256(d).hexdigest()} for p, d in files],
    }
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("manifest.json", json.dumps(manifest))
        for p, d in files:
            z.writestr(p, d)
    return buf.getvalue()


def row_bomb(task: dict) -> bytes:
    z = pa.array(np.zeros(3_000_000))
    table = pa.table({"t_sim [s]": z, "x [m]": z, "y [m]": z, "fx [N]": z, "fy [N]": z})
    doc = {"format": "aclab-trial", "format_version": 1, "task": task}
    sink = pa.BufferOutputStream()
    pq.write_table(table.replace_schema_metadata({b"aclab.trial": json.dumps(doc).encode()}), sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def nested() -> bytes:
    deep = b'{"format": "aclab-study", "format_version": 1, "files": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("manifest.json", deep)
    return buf.getvalue()


def measure(server, name: str, data: bytes) -> str:
    lags: list[float] = []
    done = threading.Event()

    def probe():
        with httpx.Client(base_url=server.base_url, timeout=120) as c:
            while not done.is_set():
                t0 = time.monotonic()
                c.get("/api/health")
                lags.append(time.monotonic() - t0)
                time.sleep(0.02)

    peak0 = hwm(server.pid)
    th = threading.Thread(target=probe)
    th.start()
    with operator_client(server.base_url) as op:
        t0 = time.monotonic()
        r = op.post("/api/interchange/import", files={"file": (name, data)}, timeout=300)
        dt = time.monotonic() - t0
    done.set()
    th.join()
    msg = r.json()["detail"][0]["msg"] if r.status_code == 422 else r.text[:120]
    return (
        f"  {name} ({len(data) / 1024:.0f} KiB): HTTP {r.status_code} in {dt:.2f} s; peak RSS +{hwm(server.pid) - peak0:.0f} MB; "
        f"/api/health answered {len(lags)} times, slowest {1e3 * max(lags):.0f} ms\n      {msg[:160]}"
    )


def main() -> int:
    print(header())
    print("bench_import_bounds — the issue's hostile uploads against a real server")
    with tempfile.TemporaryDirectory() as tmp, live_server(Path(tmp), wait_servo=False) as server:
        with operator_client(server.base_url) as op:
            t = next(t for t in op.get("/api/tasks").json() if t["kind"] == "path")
        task = {"kind": "path", "name": t["name"], "spec": t["spec"]}
        print(f"  server peak RSS at the start {hwm(server.pid):.0f} MB")
        for name, data in (
            ("bomb.zip", zip_bomb()),
            ("repeat.zip", repeated_member()),
            ("heavy.zip", heavy_but_within_the_caps()),
            ("rows.parquet", row_bomb(task)),
            ("nested.zip", nested()),
        ):
            print(measure(server, name, data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
