"""The aclab trial file (docs/interchange.md): one Parquet file per trial, one row per 1 kHz sample.

Columns: one float64 column per channel, named as in device/contract.py; each field carries its SI unit in
its Arrow field metadata (`unit`).  The schema metadata key `aclab.trial` holds a JSON object:

    {"format": "aclab-trial", "format_version": 1, "fs": 1000.0,
     "channels": [[name, unit], ...],                      # the columns, in order
     "task": {"kind", "name", "spec", "workspace"},        # the trial's task snapshot (SI units)
     "subject_code": "S01" | null,
     "protocol": {"name": "thesis-default", "position": 3} | null,
     "trial": {"source", "status", "m", "q", "dt_real", "params", "started_at", "ended_at", "id"},
     "checksum": {"samples_sha256", "metadata_sha256"}}    # the file's own check (content_hash, metadata_hash)

`read_trial_file` checks a file and returns the full (N, C) sample array of the contract: wrong units,
missing required channels, unknown columns, non-finite required values, non-monotonic time and a sample
rate other than 1 kHz are each an `InterchangeError` naming the file, the column and the (0-based) row.
Files made elsewhere need only the minimal channel set (REQUIRED); backend/interchange/derive.py fills in
the rest.  A unit may be given in the field metadata or in the column name ("x [m]").

A file that declares its `channels` (an aclab-written one) is held to them: its columns are exactly those
names and units, in that order, every one float64 (a float32 copy is refused, not widened); a `checksum`
it carries must match its samples and its metadata (one flipped byte in a single file is found).  Pages are
written with Parquet's own CRC32 and verified on read.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from backend.interchange.errors import InterchangeError, load_json
from device import contract

__all__ = [
    "InterchangeError",
    "content_hash",
    "metadata_hash",
    "read_trial_file",
    "trial_bytes",
    "trial_table",
    "write_trial_file",
]

FORMAT = "aclab-trial"
FORMAT_VERSION = 1
META_KEY = b"aclab.trial"
UNITS = dict(contract.CHANNELS)
REQUIRED = ("t_sim", "x", "y", "fx", "fy")  # the minimal channel set of a foreign recording
ALIASES = {"t": "t_sim", "time": "t_sim"}  # other names accepted for the time column
RATE_TOLERANCE = 0.01  # a step may differ from T by 1 % (clock jitter)


def content_hash(samples: np.ndarray) -> str:
    """sha256 of a trial's samples: shape, then the float64 values bit for bit (little-endian, row-major)."""
    a = np.ascontiguousarray(samples, dtype="<f8")
    return hashlib.sha256(f"{a.shape[0]}x{a.shape[1]}:".encode() + a.tobytes()).hexdigest()


def metadata_hash(doc: dict) -> str:
    """sha256 of the metadata without its `checksum`, as canonical JSON (sorted keys, no spaces)."""
    body = {k: v for k, v in doc.items() if k != "checksum"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def trial_table(samples: np.ndarray, meta: dict) -> pa.Table:
    """A trial as an Arrow table: the contract's channels as float64 columns + the JSON metadata."""
    samples = np.asarray(samples, dtype=np.float64)
    channels = [tuple(c) for c in meta.get("channels") or contract.CHANNELS]
    if samples.ndim != 2 or samples.shape[1] != len(channels):
        raise ValueError(f"samples: expected shape (n, {len(channels)}), got {samples.shape}")
    fields = [pa.field(n, pa.float64(), nullable=False, metadata={b"unit": u.encode()}) for n, u in channels]
    doc = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "fs": contract.FS,
        "channels": [list(c) for c in channels],
        "task": meta["task"],
        "subject_code": meta.get("subject_code"),
        "protocol": meta.get("protocol"),
        "trial": meta.get("trial") or {},
    }
    doc = json.loads(json.dumps(doc, default=str))  # what a reader will see (times as ISO strings)
    doc["checksum"] = {"samples_sha256": content_hash(samples), "metadata_sha256": metadata_hash(doc)}
    schema = pa.schema(fields, metadata={META_KEY: json.dumps(doc).encode()})
    return pa.Table.from_arrays([pa.array(samples[:, i]) for i in range(len(channels))], schema=schema)


def write_trial_file(path: Path | pa.NativeFile, samples: np.ndarray, meta: dict) -> None:
    """Write one trial file (zstd-compressed Parquet; float64 values are stored bit for bit)."""
    pq.write_table(trial_table(samples, meta), path, compression="zstd", write_page_checksum=True)


def trial_bytes(samples: np.ndarray, meta: dict) -> bytes:
    """One trial file's bytes.  Arrow's own in-memory streams, not io.BytesIO: pyarrow 26 with a Python
    file object and its thread pool aborts the interpreter at exit about half the time ("terminate called
    without an active exception"; tests/unit/test_interchange.py::test_cli_export_and_import)."""
    buf = pa.BufferOutputStream()
    write_trial_file(buf, samples, meta)
    return buf.getvalue().to_pybytes()


def _column_name_and_unit(field: pa.Field) -> tuple[str, str | None]:
    name, unit = field.name.strip(), None
    if name.endswith("]") and " [" in name:  # "x [m]"
        name, _, unit = name[:-1].partition(" [")
    md = field.metadata or {}
    if b"unit" in md:
        unit = md[b"unit"].decode(errors="replace")
    return ALIASES.get(name, name), unit


def _metadata(schema: pa.Schema, file: str, max_bytes: int) -> dict:
    raw = (schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise InterchangeError(file, "no aclab.trial metadata (task spec and subject code are needed)")
    try:
        doc = load_json(raw, file, max_bytes)
    except InterchangeError as exc:
        raise InterchangeError(file, f"aclab.trial metadata: {exc.reason}") from None
    if not isinstance(doc, dict):
        raise InterchangeError(file, "aclab.trial metadata must be a JSON object")
    version = doc.get("format_version")
    if doc.get("format") != FORMAT or not isinstance(version, int) or version > FORMAT_VERSION:
        raise InterchangeError(
            file,
            f"not an aclab trial file of format version ≤ {FORMAT_VERSION} "
            f"(format {doc.get('format')!r}, version {version!r})",
        )
    task = doc.get("task")
    if (
        not isinstance(task, dict)
        or task.get("kind") not in contract.TASK_KINDS
        or not isinstance(task.get("spec"), dict)
    ):
        raise InterchangeError(file, "metadata task: needs kind 'path' or 'target' and a spec object")
    for key in ("trial", "protocol"):
        if doc.get(key) is not None and not isinstance(doc[key], dict):
            raise InterchangeError(file, f"metadata {key}: must be an object or null")
    code = doc.get("subject_code")
    if code is not None and (not isinstance(code, str) or not 0 < len(code) <= 64):
        raise InterchangeError(file, "metadata subject_code: must be a string of 1 to 64 characters")
    if doc.get("fs", contract.FS) != contract.FS:
        raise InterchangeError(file, f"metadata fs: {doc.get('fs')!r} Hz, aclab records at {contract.FS:g} Hz")
    return doc


def _declared(table: pa.Table, doc: dict, file: str) -> None:
    """An aclab-written file (it declares `channels`): exactly those columns, units, float64."""
    declared = doc.get("channels")
    if not (isinstance(declared, list) and all(isinstance(c, list) and len(c) == 2 for c in declared)):
        raise InterchangeError(file, "metadata channels: must be a list of [name, unit]")
    if len(declared) != table.num_columns:
        raise InterchangeError(file, f"{table.num_columns} columns, the metadata declares {len(declared)}")
    for field, (name, unit) in zip(table.schema, declared):
        if field.name != name:
            raise InterchangeError(file, f"column {field.name!r} where the metadata declares {name!r}", field.name)
        got = (field.metadata or {}).get(b"unit", b"").decode(errors="replace")
        if got != unit:
            raise InterchangeError(file, f"unit {got!r}, the metadata declares {unit!r}", field.name)
        if field.type != pa.float64():
            raise InterchangeError(
                file, f"type {field.type}, expected double: an aclab trial file stores float64 (a copy in another "
                "type changes the values)", field.name,
            )  # fmt: skip


def _own_checksum(cols: dict[str, np.ndarray], doc: dict, file: str) -> None:
    check = doc.get("checksum")
    if check is None:
        return  # written before files carried one, or made elsewhere
    if not isinstance(check, dict):
        raise InterchangeError(file, "metadata checksum: must be an object")
    if check.get("metadata_sha256") != metadata_hash(doc):
        raise InterchangeError(file, "metadata differs from the file's own checksum (file changed or damaged)")
    samples = np.column_stack([cols[ALIASES.get(n, n)] for n, _ in doc["channels"]])
    if check.get("samples_sha256") != content_hash(samples):
        raise InterchangeError(file, "samples differ from the file's own checksum (file changed or damaged)")


def _columns(table: pa.Table, file: str) -> dict[str, np.ndarray]:
    cols: dict[str, np.ndarray] = {}
    for i, field in enumerate(table.schema):
        name, unit = _column_name_and_unit(field)
        if name not in UNITS:
            raise InterchangeError(file, "unknown channel (see docs/interchange.md for the names)", field.name)
        if name in cols:
            raise InterchangeError(file, "channel given twice", field.name)
        if unit is None:
            raise InterchangeError(
                file, f"no unit (field metadata 'unit' or a name like '{name} [{UNITS[name]}]')", field.name
            )
        if unit != UNITS[name]:
            raise InterchangeError(file, f"unit {unit!r}, expected {UNITS[name]!r} (SI)", field.name)
        col = table.column(i)
        if not (pa.types.is_floating(field.type) or pa.types.is_integer(field.type)):
            raise InterchangeError(file, f"type {field.type}, expected numbers", field.name)
        if col.null_count:
            row = int(np.flatnonzero(np.asarray(col.is_null()))[0])
            raise InterchangeError(file, "missing value", field.name, row)
        cols[name] = col.to_numpy().astype(np.float64, copy=False)
    for name in REQUIRED:
        if name not in cols:
            raise InterchangeError(file, "required channel missing", name)
    return cols


def check_samples(cols: dict[str, np.ndarray], file: str) -> None:
    """Finite required channels, strictly increasing time, steps of T (1 kHz) within RATE_TOLERANCE."""
    n = len(cols["t_sim"])
    if n < 2:
        raise InterchangeError(file, f"{n} samples: a trial needs at least 2")
    for name in REQUIRED:
        bad = np.flatnonzero(~np.isfinite(cols[name]))
        if len(bad):
            raise InterchangeError(file, "not a finite number", name, int(bad[0]))
    dt = np.diff(cols["t_sim"])
    back = np.flatnonzero(dt <= 0)
    if len(back):
        k = int(back[0]) + 1
        raise InterchangeError(
            file, f"time not increasing ({cols['t_sim'][k]!r} s after {cols['t_sim'][k - 1]!r} s)", "t_sim", k
        )
    off = np.flatnonzero(np.abs(dt - contract.T) > RATE_TOLERANCE * contract.T)
    if len(off):
        k = int(off[0]) + 1
        raise InterchangeError(
            file, f"sample step {dt[k - 1]:.6g} s, expected {contract.T:g} s ({contract.FS:g} Hz sampling)", "t_sim", k
        )


def _open(source: Path | bytes, file: str) -> pq.ParquetFile:
    try:
        src = pa.BufferReader(source) if isinstance(source, bytes) else source  # see trial_bytes
        return pq.ParquetFile(src, page_checksum_verification=True)
    except (pa.ArrowException, OSError) as exc:
        raise InterchangeError(file, f"not a readable Parquet file ({exc})") from None


def read_trial_file(
    source: Path | bytes,
    name: str | None = None,
    *,
    max_rows: int | None = None,
    max_columns: int = 128,
    max_metadata_bytes: int = 1 << 20,
) -> tuple[dict[str, np.ndarray], dict]:
    """(checked columns by channel name, the aclab.trial metadata) of one file (a path or its bytes).

    The footer is checked first — rows at most `max_rows`, columns at most `max_columns`, the metadata at
    most `max_metadata_bytes` of JSON — so a small file claiming millions of rows is refused unread."""
    file = name or (str(source) if isinstance(source, Path) else "upload")
    pf = _open(source, file)
    meta = pf.metadata
    if meta.num_columns > max_columns:
        raise InterchangeError(file, f"{meta.num_columns} columns, more than the limit of {max_columns}")
    rows = max(meta.num_rows, sum(meta.row_group(i).num_rows for i in range(meta.num_row_groups)))
    if max_rows is not None and rows > max_rows:
        raise InterchangeError(
            file, f"{rows} samples, more than the limit of {max_rows} per trial (ACLAB_IMPORT_MAX_ROWS)"
        )
    doc = _metadata(pf.schema_arrow, file, max_metadata_bytes)
    try:
        table = pf.read()
    except (pa.ArrowException, OSError) as exc:
        raise InterchangeError(file, f"not a readable Parquet file ({exc})") from None
    if max_rows is not None and table.num_rows > max_rows:
        raise InterchangeError(file, f"{table.num_rows} samples, more than the limit of {max_rows} per trial")
    if "channels" in doc:
        _declared(table, doc, file)
    cols = _columns(table, file)
    if "channels" in doc:
        _own_checksum(cols, doc, file)
    check_samples(cols, file)
    for key in ("m", "q", "dt_real"):
        v = (doc.get("trial") or {}).get(key)
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise InterchangeError(file, f"metadata trial.{key}: must be a finite number or null")
    return cols, doc
