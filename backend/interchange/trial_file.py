"""The aclab trial file (docs/interchange.md): one Parquet file per trial, one row per 1 kHz sample.

Columns: one float64 column per channel, named as in device/contract.py; each field carries its SI unit in
its Arrow field metadata (`unit`).  The schema metadata key `aclab.trial` holds a JSON object:

    {"format": "aclab-trial", "format_version": 1, "fs": 1000.0,
     "channels": [[name, unit], ...],                      # the columns, in order
     "task": {"kind", "name", "spec", "workspace"},        # the trial's task snapshot (SI units)
     "subject_code": "S01" | null,
     "protocol": {"name": "thesis-default", "position": 3} | null,
     "trial": {"source", "status", "m", "q", "dt_real", "params", "started_at", "ended_at", "id"}}

`read_trial_file` checks a file and returns the full (N, C) sample array of the contract: wrong units,
missing required channels, unknown columns, non-finite required values, non-monotonic time and a sample
rate other than 1 kHz are each an `InterchangeError` naming the file, the column and the (0-based) row.
Files made elsewhere need only the minimal channel set (REQUIRED); backend/interchange/derive.py fills in
the rest.  A unit may be given in the field metadata or in the column name ("x [m]").
pyarrow is imported inside the functions that read or write a file: the server imports this module (for
InterchangeError) at start-up, where pyarrow would cost a tenth of a second.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from device import contract

if TYPE_CHECKING:
    import pyarrow as pa

FORMAT = "aclab-trial"
FORMAT_VERSION = 1
META_KEY = b"aclab.trial"
UNITS = dict(contract.CHANNELS)
REQUIRED = ("t_sim", "x", "y", "fx", "fy")  # the minimal channel set of a foreign recording
ALIASES = {"t": "t_sim", "time": "t_sim"}  # other names accepted for the time column
RATE_TOLERANCE = 0.01  # a step may differ from T by 1 % (clock jitter)


class InterchangeError(ValueError):
    """A file that cannot be imported: `file`, `column`, `row` (None where they do not apply), `reason`."""

    def __init__(self, file: str, reason: str, column: str | None = None, row: int | None = None):
        self.file, self.column, self.row, self.reason = file, column, row, reason
        where = "".join([f", column {column!r}" if column else "", f", row {row}" if row is not None else ""])
        super().__init__(f"{file}{where}: {reason}")


def trial_table(samples: np.ndarray, meta: dict) -> pa.Table:
    """A trial as an Arrow table: the contract's channels as float64 columns + the JSON metadata."""
    import pyarrow as pa  # lazy (see the module docstring)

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
    schema = pa.schema(fields, metadata={META_KEY: json.dumps(doc, default=str).encode()})
    return pa.Table.from_arrays([pa.array(samples[:, i]) for i in range(len(channels))], schema=schema)


def write_trial_file(path: Path | pa.NativeFile, samples: np.ndarray, meta: dict) -> None:
    """Write one trial file (zstd-compressed Parquet; float64 values are stored bit for bit)."""
    import pyarrow.parquet as pq  # lazy (see the module docstring)

    pq.write_table(trial_table(samples, meta), path, compression="zstd")


def trial_bytes(samples: np.ndarray, meta: dict) -> bytes:
    """One trial file's bytes.  Arrow's own in-memory streams, not io.BytesIO: pyarrow 26 with a Python
    file object and its thread pool aborts the interpreter at exit about half the time ("terminate called
    without an active exception"; tests/unit/test_interchange.py::test_cli_export_and_import)."""
    import pyarrow as pa  # lazy (see the module docstring)

    buf = pa.BufferOutputStream()
    write_trial_file(buf, samples, meta)
    return buf.getvalue().to_pybytes()


def _column_name_and_unit(field: pa.Field) -> tuple[str, str | None]:
    name, unit = field.name.strip(), None
    if name.endswith("]") and " [" in name:  # "x [m]"
        name, _, unit = name[:-1].partition(" [")
    md = field.metadata or {}
    if b"unit" in md:
        unit = md[b"unit"].decode()
    return ALIASES.get(name, name), unit


def _metadata(table: pa.Table, file: str) -> dict:
    raw = (table.schema.metadata or {}).get(META_KEY)
    if raw is None:
        raise InterchangeError(file, "no aclab.trial metadata (task spec and subject code are needed)")
    try:
        doc = json.loads(raw)
    except ValueError as exc:
        raise InterchangeError(file, f"aclab.trial metadata is not JSON ({exc})") from None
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
    code = doc.get("subject_code")
    if code is not None and (not isinstance(code, str) or not 0 < len(code) <= 64):
        raise InterchangeError(file, "metadata subject_code: must be a string of 1 to 64 characters")
    if doc.get("fs", contract.FS) != contract.FS:
        raise InterchangeError(file, f"metadata fs: {doc.get('fs')!r} Hz, aclab records at {contract.FS:g} Hz")
    return doc


def _columns(table: pa.Table, file: str) -> dict[str, np.ndarray]:
    import pyarrow as pa  # lazy (see the module docstring)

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


def read_trial_file(source: Path | bytes, name: str | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """(checked columns by channel name, the aclab.trial metadata) of one file (a path or its bytes)."""
    import pyarrow as pa  # lazy (see the module docstring)
    import pyarrow.parquet as pq

    file = name or (str(source) if isinstance(source, Path) else "upload")
    try:
        table = pq.read_table(pa.BufferReader(source) if isinstance(source, bytes) else source)  # see trial_bytes
    except (pa.ArrowException, OSError) as exc:
        raise InterchangeError(file, f"not a readable Parquet file ({exc})") from None
    doc = _metadata(table, file)
    cols = _columns(table, file)
    check_samples(cols, file)
    for key in ("m", "q", "dt_real"):
        v = (doc.get("trial") or {}).get(key)
        if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise InterchangeError(file, f"metadata trial.{key}: must be a finite number or null")
    return cols, doc
