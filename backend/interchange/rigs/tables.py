"""XDF files (pyxdf) and CSV files (pyarrow's CSV reader) of a rig, by stream and channel label or by
column name (rigs/mapping.py).

XDF: pyxdf.load_xdf with its clock synchronisation (every stream's times in the recording computer's LSL
clock) and without dejittering (the sample times as stamped); a channel's unit, when the stream's
description gives one, must be the mapping's unit or its SI equivalent (else the file is refused naming the
stream and channel).  CSV: a header row, then one row per sample; a cell that is not a number is refused
naming the column and the 0-based row.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pcsv

from backend.interchange.errors import InterchangeError
from backend.interchange.rigs.mapping import FORCE, LENGTH, TIME, RigMapping
from backend.interchange.rigs.resample import Stream


def _xdf_channels(stream: dict) -> list[tuple[str, str | None]]:
    try:
        chans = stream["info"]["desc"][0]["channels"][0]["channel"]
        return [(c["label"][0], (c.get("unit") or [None])[0]) for c in chans]
    except (KeyError, IndexError, TypeError):
        return []


def _xdf_pick(streams: list[dict], name: str, labels: list[str], unit: str, scale: float, file: str) -> Stream:
    where = f"stream {name!r}"
    found = [s for s in streams if (s["info"].get("name") or [None])[0] == name]
    if not found:
        have = sorted({(s["info"].get("name") or ["?"])[0] for s in streams})
        raise InterchangeError(file, f"no such stream in the XDF file (streams: {', '.join(have) or 'none'})", where)
    s = found[0]
    chans = _xdf_channels(s)
    by_label = {lab: (i, u) for i, (lab, u) in enumerate(chans)}
    idx = []
    for lab in labels:
        if lab not in by_label:
            raise InterchangeError(file, f"no channel labelled {lab!r} (channels: {[c for c, _ in chans]})", where)
        i, u = by_label[lab]
        if u not in (None, "", unit):
            raise InterchangeError(file, f"channel {lab!r} is in {u!r}, the mapping says {unit!r}", where)
        idx.append(i)
    data = np.asarray(s["time_series"], dtype=float)
    t = np.asarray(s["time_stamps"], dtype=float)
    if data.ndim != 2 or len(data) != len(t):
        raise InterchangeError(file, "not a numeric stream", where)
    values = data[:, idx] * scale
    if values.shape[1] == 2:
        values = np.column_stack([values, np.zeros(len(values))])
    return Stream(where, t, values)


class _Errors(logging.Handler):
    """pyxdf logs a damaged chunk and skips ahead; an import must not lose samples silently."""

    def __init__(self):
        super().__init__(logging.ERROR)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


def read_xdf(path: Path, m: RigMapping, file: str, limit: int) -> dict:
    import pyxdf

    log, errors = logging.getLogger("pyxdf.pyxdf"), _Errors()
    log.addHandler(errors)
    try:
        streams, header = pyxdf.load_xdf(str(path), dejitter_timestamps=False)
    except Exception as exc:  # noqa: BLE001 — a third-party parser on an uploaded file
        raise InterchangeError(file, f"not a readable XDF file ({type(exc).__name__}: {exc})") from None
    finally:
        log.removeHandler(errors)
    if errors.messages:
        raise InterchangeError(file, f"damaged XDF file ({errors.messages[0][:200]})")
    pos = _xdf_pick(streams, m.position_stream, m.position_channels, m.position_unit, LENGTH[m.position_unit], file)
    force = _xdf_pick(streams, m.force_stream, m.force_channels, m.force_unit, FORCE[m.force_unit], file)
    for s in (pos, force):
        if len(s.t) > limit:
            raise InterchangeError(file, f"more than {limit} samples (the import's row limit)", s.name)
    started = ((header.get("info") or {}).get("datetime") or [None])[0]
    return {"position": pos, "force": force, "joints": None, "started_at": started}


def _number_column(table: pa.Table, name: str, file: str) -> np.ndarray:
    where = f"column {name!r}"
    if name not in table.column_names:
        raise InterchangeError(file, f"no such column (columns: {table.column_names})", where)
    col = table.column(name)
    if col.null_count:
        raise InterchangeError(file, "missing value", where, int(np.flatnonzero(np.asarray(col.is_null()))[0]))
    try:
        return pc.cast(col, pa.float64()).to_numpy(zero_copy_only=False)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        for k, v in enumerate(col.to_pylist()):
            try:
                float(v)
            except (TypeError, ValueError):
                raise InterchangeError(file, f"not a number ({str(v)[:40]!r})", where, k) from None
        raise InterchangeError(file, "not a numeric column", where) from None


def read_csv(path: Path, m: RigMapping, file: str, limit: int) -> dict:
    opts = pcsv.ConvertOptions(
        column_types={c: pa.string() for c in [m.time_column, *m.position_columns, *m.force_columns]},
        strings_can_be_null=True,
    )
    try:
        table = pcsv.read_csv(path, convert_options=opts)
    except (pa.ArrowInvalid, OSError) as exc:
        raise InterchangeError(file, f"not a readable CSV file ({exc})") from None
    if table.num_rows > limit:
        raise InterchangeError(file, f"{table.num_rows} rows, more than the limit of {limit} (ACLAB_IMPORT_MAX_ROWS)")
    t = _number_column(table, m.time_column, file) * TIME[m.time_unit]

    def vectors(cols: list[str], scale: float) -> np.ndarray:
        v = np.column_stack([_number_column(table, c, file) for c in cols]) * scale
        return v if v.shape[1] == 3 else np.column_stack([v, np.zeros(len(v))])

    pos = Stream(f"columns {m.position_columns}", t, vectors(m.position_columns, LENGTH[m.position_unit]))
    force = Stream(f"columns {m.force_columns}", t, vectors(m.force_columns, FORCE[m.force_unit]))
    return {"position": pos, "force": force, "joints": None, "started_at": m.started_at}
