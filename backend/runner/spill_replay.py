"""Replaying spill files no live writer owns into the store (backend/runner/spill.py; docs/recording.md).

A station's housekeeping (backend/runner/manager.py) and its start-up call `replay_dir` on its spill folder:
each file is replayed under the file's own lock (a writer still running holds it: skipped), chunks the store
already has are skipped (replaying twice adds nothing), the trial's n_samples and quality record follow
(store.pending_samples → 0, store.replayed_samples += n, flags recomputed), a trial end left in the file is
applied (TrialWriter.finish: the status only if the store still says "running"), and the file is removed.
A store that refuses again leaves the file for the next pass.
"""

from __future__ import annotations

import fcntl
import json
import logging
from pathlib import Path

from sqlalchemy import select, update

from backend.db.engine import get_engine
from backend.db.models import Trial, TrialStatus
from backend.db.sample_writer import TrialWriter
from backend.db.store_errors import kind_of
from backend.runner.input_health import flags_of
from backend.runner.spill import CHUNK, END, SUFFIX, read_spill, store_name

log = logging.getLogger("aclab.runner")
BATCH = 64


def replay_file(database_url: str, path: Path) -> dict | None:
    """Replay one spill file; returns {trial_id, samples, ended} or None (in use, another store's, or its trial
    not ended yet: kept for a later pass)."""
    path = Path(path)
    try:
        f = open(path, "r+b")
    except FileNotFoundError:
        return None
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return None  # its writer is still running
        header, records = read_spill(path)
        if header.get("store") != store_name(database_url):
            log.warning("spill file %s belongs to store %s, not this station's: left alone", path, header.get("store"))
            return None
        out = _replay(get_engine(database_url), header, records)
        if out is not None:
            path.unlink(missing_ok=True)
        fcntl.flock(f, fcntl.LOCK_UN)
    return out


def _replay(engine, header: dict, records: list) -> dict | None:
    """None (file kept): the trial has no end yet, neither in the file nor in the store — its station (or
    the lease) ends the row first, so the replayed quality record is the last word."""
    tid = int(header["trial_id"])
    with engine.connect() as conn:
        status = conn.execute(select(Trial.status).where(Trial.id == tid)).scalar()
    if status is None:  # the trial was deleted meanwhile: nothing to add to
        return {"trial_id": tid, "samples": 0, "ended": False}
    if status == TrialStatus.RUNNING and not any(kind == END for kind, *_ in records):
        return None
    w = TrialWriter(engine, tid, header["encoding"])
    newest = w.resync()
    chunks = [(n, t, blob) for kind, t, n, blob in records if kind == CHUNK and (newest is None or t > newest)]
    for i in range(0, len(chunks), BATCH):
        w.write_encoded(chunks[i : i + BATCH])
    ends = [json.loads(blob) for kind, _t, _n, blob in records if kind == END]
    replayed = sum(c[0] for c in chunks)
    if ends:
        end = ends[-1]
        q = end.get("quality")
        if isinstance(q, dict):
            end["quality"] = _replayed_quality(q, replayed)
        w.finish(**end)
    else:
        with engine.begin() as conn:
            q = conn.execute(select(Trial.quality).where(Trial.id == tid)).scalar()
            q = _replayed_quality(q or {}, replayed)
            conn.execute(update(Trial).where(Trial.id == tid).values(quality=q, flagged=bool(q["flags"])))
    log.info("trial %s: %d samples replayed from its spill file", tid, replayed)
    return {"trial_id": tid, "samples": replayed, "ended": bool(ends)}


def _replayed_quality(q: dict, replayed: int) -> dict:
    store = dict(q.get("store") or {})
    store["pending_samples"] = 0
    store["replayed_samples"] = int(store.get("replayed_samples", 0)) + int(replayed)
    q = {**q, "store": store}
    q["flags"] = flags_of(q)
    return q


def replay_dir(database_url: str, folder: str | Path) -> list[dict]:
    """Replay every spill file in `folder` that no writer holds; a store that refuses leaves the rest."""
    done: list[dict] = []
    folder = Path(folder)
    if not folder.is_dir():
        return done
    for path in sorted(folder.glob(f"trial-*{SUFFIX}")):
        try:
            out = replay_file(database_url, path)
        except Exception as exc:
            if kind_of(exc) is not None:
                break  # the store refuses: the next pass tries again
            log.exception("spill file %s could not be replayed: kept as %s.bad", path, path.name)
            path.rename(path.with_name(path.name + ".bad"))
            continue
        if out is not None:
            done.append(out)
    return done
