"""The recogniser's channels of a live adaptive trial (table `trial_adaptive`, docs/contracts.md "Adaptive
protocol items"): one row per trial, written by the servo process when the trial ends, holding the
per-sample channels of models/replay.py CHANNELS (segment, score, decision, scale, p) as one
np.savez_compressed archive — float64 / int64 arrays, bit for bit what the loop computed."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from backend.db.engine import get_engine
from backend.db.models import TrialAdaptive

ENCODING = "npz"


def write_channels(database, trial_id: int, channels: dict[str, np.ndarray], meta: dict | None = None) -> None:
    """Store (or replace) the channels of trial `trial_id`; all arrays have one value per recorded row."""
    lengths = {len(v) for v in channels.values()}
    if len(lengths) > 1:
        raise ValueError(f"channels: arrays of different lengths {sorted(lengths)}")
    buf = io.BytesIO()
    arrays: dict[str, Any] = {k: np.asarray(v) for k, v in channels.items()}  # (numpy's stub: ** could be allow_pickle)
    np.savez_compressed(buf, **arrays)
    n = lengths.pop() if lengths else 0
    with Session(get_engine(database)) as s, s.begin():
        row = s.get(TrialAdaptive, int(trial_id))
        if row is None:
            row = TrialAdaptive(trial_id=int(trial_id))
            s.add(row)
        row.n, row.encoding, row.meta, row.data = n, ENCODING, dict(meta or {}), buf.getvalue()


def read_channels(database, trial_id: int) -> tuple[dict[str, np.ndarray], dict] | None:
    """(channels, meta) of trial `trial_id`, or None when it ran without live recognition."""
    with Session(get_engine(database)) as s:
        row = s.get(TrialAdaptive, int(trial_id))
        if row is None:
            return None
        data, meta = bytes(row.data), dict(row.meta or {})
    with np.load(io.BytesIO(data)) as z:
        return {k: z[k] for k in z.files}, meta
