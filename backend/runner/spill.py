"""The spill file of a live trial: chunks the store could not take yet, kept on the station's disk beside
the store and replayed into it in order (docs/recording.md "Spill file").

Layout: one header line `ACLABSPILL 1 {json}\n` (trial_id, encoding, store = the database URL without its
password), then records, each a fixed header `<4sBdII` = (b"ACSR", kind, t_first, n, length), the payload
and its CRC-32 (`<I`).  kind 1: a chunk (payload = the encoded samples, backend/db/sample_codec.py); kind
2: the trial's end (payload = JSON of TrialWriter.finish's keywords), written when the store refused even
that.  A torn last record (the process died while appending) fails its length or CRC check and ends the
replay there: what came before it is kept.

The writer (backend/runner/chunk_writer.py) holds an exclusive flock on its file while it runs; `replay`
takes the same lock without waiting, so a station replays only files no live writer owns: after a servo
process died, or when its trial ended while the store was still refusing writes.  Replay skips chunks the
store already holds (t_first at or before the newest stored chunk's), so replaying twice adds nothing.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import struct
import zlib
from pathlib import Path

from sqlalchemy.engine import make_url

log = logging.getLogger("aclab.runner")
MAGIC = b"ACLABSPILL 1 "
REC = struct.Struct("<4sBdII")
CRC = struct.Struct("<I")
CHUNK, END = 1, 2
SUFFIX = ".spill"


def spill_dir(database_url: str, data_dir: Path) -> Path:
    """Where a station spills: `<store file>.spill/` beside a SQLite file, else `<data dir>/spill/`."""
    u = make_url(database_url)
    if u.get_backend_name() == "sqlite" and u.database and u.database != ":memory:":
        db = Path(u.database)
        return db.with_name(db.name + ".spill")
    return Path(data_dir) / "spill"


def store_name(database_url: str) -> str:
    return make_url(database_url).render_as_string(hide_password=True)


class SpillFile:
    """Append-only spill of one trial, read back from the front (`take`) as the store recovers."""

    def __init__(self, path: Path, trial_id: int, encoding: str, store: str):
        self.path = Path(path)
        self.header = {"trial_id": int(trial_id), "encoding": encoding, "store": store}
        self._f = None
        self._read_at = 0  # offset of the first record not yet handed to the store
        self.pending = 0  # records written and not yet taken
        self.pending_samples = 0

    def _open(self):
        if self._f is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            f = open(self.path, "a+b")
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)  # this writer's: replay leaves it alone
            if f.tell() == 0:
                f.write(MAGIC + json.dumps(self.header).encode() + b"\n")
            f.flush()
            self._f = f
            self._read_at = self._read_at or len(MAGIC) + len(json.dumps(self.header).encode()) + 1
        return self._f

    def append(self, kind: int, t_first: float, n: int, payload: bytes) -> None:
        """Append one record (OSError, e.g. ENOSPC, when the disk refuses it: nothing is half-counted)."""
        f = self._open()
        end = f.seek(0, os.SEEK_END)
        try:
            f.write(REC.pack(b"ACSR", kind, float(t_first), int(n), len(payload)) + payload)
            f.write(CRC.pack(zlib.crc32(payload)))
            f.flush()
        except OSError:
            f.truncate(end)  # never leave a torn record behind a good one
            raise
        self.pending += 1
        self.pending_samples += int(n) if kind == CHUNK else 0

    def take(self, max_records: int) -> list[tuple[int, float, int, bytes]]:
        """Up to `max_records` records from the front, not yet consumed: call `consumed(k)` once stored."""
        if not self.pending:
            return []
        f = self._open()
        f.seek(self._read_at)
        out = []
        for _ in range(min(max_records, self.pending)):
            rec = _read_record(f)
            if rec is None:
                break
            out.append(rec)
        return out

    def consumed(self, records: list[tuple[int, float, int, bytes]]) -> None:
        """The records handed out by `take` are in the store: move past them; an emptied file is truncated."""
        for _kind, _t, n, payload in records:
            self._read_at += REC.size + len(payload) + CRC.size
            self.pending -= 1
            self.pending_samples -= n if _kind == CHUNK else 0
        if self.pending == 0 and self._f is not None:
            self._f.truncate(0)
            self._f.seek(0)
            self._f.write(MAGIC + json.dumps(self.header).encode() + b"\n")
            self._f.flush()
            self._read_at = self._f.tell()

    def close(self, keep: bool) -> None:
        """Release the lock; remove the file unless records are left for a later replay (`keep`)."""
        if self._f is None:
            return
        self._f.flush()
        os.fsync(self._f.fileno())
        if not (keep and self.pending):
            self.path.unlink(missing_ok=True)
        fcntl.flock(self._f, fcntl.LOCK_UN)
        self._f.close()
        self._f = None


def _read_record(f) -> tuple[int, float, int, bytes] | None:
    head = f.read(REC.size)
    if len(head) < REC.size:
        return None
    magic, kind, t_first, n, length = REC.unpack(head)
    if magic != b"ACSR" or kind not in (CHUNK, END):
        return None
    payload = f.read(length)
    crc = f.read(CRC.size)
    if len(payload) < length or len(crc) < CRC.size or CRC.unpack(crc)[0] != zlib.crc32(payload):
        return None
    return kind, t_first, n, payload


def read_spill(path: Path) -> tuple[dict, list[tuple[int, float, int, bytes]]]:
    """(header, records) of a spill file, up to its first torn or unreadable record."""
    with open(path, "rb") as f:
        line = f.readline()
        if not line.startswith(MAGIC):
            raise ValueError(f"{path}: not an aclab spill file")
        header = json.loads(line[len(MAGIC) :])
        records = []
        while (rec := _read_record(f)) is not None:
            records.append(rec)
    return header, records
