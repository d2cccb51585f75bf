"""A rig recording into the store as one trial with source "device" (docs/interchange.md "Recordings from
real rigs").

read (rigs/ros.py, rigs/tables.py) → per stream checks and the 1 kHz grid (rigs/resample.py) → aclab's
axes and SI units (the mapping) → the channels aclab's geometry gives (derive.full_samples: penetration,
closest point and element from the chosen task, velocity by finite differences, intent 0 = unknown) → the
same checks as any import (1 kHz steps, force scale against the task's stiffness) → one transaction.  The
trial's params keep the provenance: format, file and its sha256, the mapping, each stream's source, sample
count, rate and span, the resampling method and its t0 in the source clock.  The same samples stored before
(content hash) are not stored twice.
"""

from __future__ import annotations

import tempfile
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import BinaryIO

import numpy as np
from sqlalchemy import insert, select

from backend.db.engine import get_engine
from backend.db.models import Subject, Task, TrialSource, TrialStatus, WorkspaceSettings
from backend.db.sample_writer import insert_trial
from backend.design import FIELDS as WORKSPACE_FIELDS
from backend.interchange.checks import check_subject, parse_time
from backend.interchange.derive import full_samples
from backend.interchange.errors import InterchangeError
from backend.interchange.importer import stored_duplicate
from backend.interchange.limits import ImportLimits, copy_upload, extract, open_zip, zip_listing
from backend.interchange.plausible import check_force_scale
from backend.interchange.rigs import resample
from backend.interchange.rigs.mapping import RigMapping
from backend.interchange.rigs.ros import read_bag
from backend.interchange.rigs.tables import read_csv, read_xdf
from backend.interchange.study import sha256_file
from backend.interchange.trial_file import check_samples, content_hash
from device.contract import T
from device.workspace import DEFAULT_WORKSPACE

SUFFIXES = {"bag": (".bag", ".zip"), "xdf": (".xdf", ".xdfz"), "csv": (".csv",)}
READERS = {"bag": read_bag, "xdf": read_xdf, "csv": read_csv}
METHOD = "linear interpolation of each stream onto t0 + k·1 ms over the span all streams cover (no filter)"


def format_of(name: str) -> str | None:
    return next((f for f, ends in SUFFIXES.items() if name.lower().endswith(ends)), None)


def _materialise(source: Path | BinaryIO, name: str, fmt: str, tmp: Path, limits: ImportLimits) -> Path:
    """The recording as a path: a file or a ROS 2 bag folder (unpacked from its zip, within the caps)."""
    if not name.lower().endswith(SUFFIXES[fmt]):
        raise InterchangeError(name, f"a {fmt} recording must end in {' or '.join(SUFFIXES[fmt])}")
    if isinstance(source, Path) and (source.is_dir() or not name.lower().endswith(".zip")):
        if not source.exists():
            raise InterchangeError(name, "no such file or folder")
        return source
    if not name.lower().endswith(".zip"):
        assert not isinstance(source, Path)  # a path that is no zip was returned above
        return copy_upload(source, tmp / ("recording" + Path(name).suffix.lower()))
    with open_zip(source, name) as z:
        for member, info in zip_listing(z, name, limits).items():
            extract(z, info, tmp / "bag", member, where=name)
    metas = sorted((tmp / "bag").rglob("metadata.yaml"))
    if len(metas) != 1:
        raise InterchangeError(name, f"a ROS 2 bag zip holds one bag folder with metadata.yaml ({len(metas)} found)")
    return metas[0].parent


def _axes(v: np.ndarray, m: RigMapping, offset: bool) -> np.ndarray:
    out = np.empty_like(v)
    for i, ax in enumerate(m.axes):
        sign = -1.0 if ax.startswith("-") else 1.0
        out[:, i] = sign * v[:, "xyz".index(ax[-1])] + (m.offset_m[i] if offset else 0.0)
    return out


def to_columns(rec: dict, m: RigMapping, file: str, limits: ImportLimits) -> tuple[dict, dict]:
    """(aclab columns in SI on the 1 kHz grid, the resampling's provenance)."""
    streams = [s for s in (rec["position"], rec["force"], rec["joints"]) if s is not None]
    for s in streams:
        resample.check_stream(s, file, m.max_gap_s)
    ref = min(float(s.t[0]) for s in streams)  # times relative to the first sample: float64 keeps µs
    summary = {k: rec[k].summary() for k in ("position", "force", "joints") if rec[k] is not None}
    for s in streams:
        s.t = s.t - ref
    tk = resample.grid(streams, file, limits.max_rows)
    pos = _axes(resample.onto(rec["position"], tk), m, offset=True)
    force = _axes(resample.onto(rec["force"], tk), m, offset=False)
    cols = {"t_sim": np.arange(len(tk)) * T, "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2]}
    cols.update(fx=force[:, 0], fy=force[:, 1], fz=force[:, 2])
    if rec["joints"] is not None:
        q = resample.onto(rec["joints"], tk)
        cols.update(q0=q[:, 0], q1=q[:, 1], q2=q[:, 2])
    prov = {"streams": summary, "resampling": {"method": METHOD, "t0_source_s": ref + float(tk[0]), "samples": len(tk)}}
    return cols, prov


def _snapshot(conn, task_id: int) -> dict:
    """The chosen task as a trial's snapshot (its spec and the store's workspace, as a live trial keeps)."""
    row = conn.execute(select(Task.kind, Task.spec, Task.name).where(Task.id == task_id)).first()
    if row is None:
        raise InterchangeError("recording", f"no task {task_id}", "task_id")
    ws = conn.execute(select(WorkspaceSettings).where(WorkspaceSettings.id == 1)).first()
    workspace = {k: getattr(ws, k) for k in WORKSPACE_FIELDS} if ws is not None else DEFAULT_WORKSPACE.to_dict()
    return {"kind": row.kind, "spec": row.spec, "name": row.name, "workspace": workspace}


def _started(rec: dict, prov: dict, m: RigMapping, file: str) -> datetime | None:
    if m.format == "bag":  # ROS stamps are seconds since 1970
        return datetime.fromtimestamp(rec["epoch"] + prov["resampling"]["t0_source_s"], UTC)
    if m.format == "csv":
        return parse_time(m.started_at, file, "started_at")
    try:
        return parse_time(rec.get("started_at"), file, "datetime")
    except InterchangeError:  # an XDF header time aclab cannot read is left out, not fatal
        return None


def import_recording(
    database,
    source: Path | BinaryIO,
    name: str,
    mapping: RigMapping,
    *,
    task_id: int,
    subject_code: str | None = None,
    limits: ImportLimits | None = None,
) -> dict:
    """Store one rig recording as a trial (source "device"); {trial_id, samples, derived, provenance,
    skipped} — `skipped` names the stored trial with the same samples (then nothing is stored)."""
    limits = limits or ImportLimits()
    engine = get_engine(database)
    subject = check_subject(subject_code, {}, name) if subject_code else None
    with tempfile.TemporaryDirectory(prefix="aclab-rig-") as tmp:
        path = _materialise(source, name, mapping.format, Path(tmp), limits)
        with engine.connect() as conn:
            snapshot = _snapshot(conn, task_id)
        rec = READERS[mapping.format](path, mapping, name, limits.max_rows * 4)
        cols, prov = to_columns(rec, mapping, name, limits)
        check_samples(cols, name)
        samples, filled = full_samples(cols, snapshot)
        check_force_scale(samples, snapshot, name)
        digest = content_hash(samples)
        prov.update(
            format=mapping.format,
            file=name,
            sha256=sha256_file(path) if path.is_file() else None,
            mapping=mapping.model_dump(),
            derived=filled,
            content_sha256=digest,
        )
        started = _started(rec, prov, mapping, name)
    if (dup := stored_duplicate(engine, samples, digest)) is not None:
        return {"trial_id": None, "samples": 0, "derived": filled, "provenance": prov, "skipped": dup}
    with engine.begin() as conn:
        sid = None
        if subject is not None:
            sid = conn.execute(select(Subject.id).where(Subject.code == subject["code"])).scalar()
            if sid is None:
                sid = conn.execute(insert(Subject).values(**subject).returning(Subject.id)).scalar_one()
        tid = insert_trial(
            conn, samples, source=TrialSource.DEVICE, status=TrialStatus.COMPLETED, task_id=task_id, task_snapshot=snapshot,
            subject_id=sid, params={"rig": prov}, started_at=started,
            ended_at=started + timedelta(seconds=(len(samples) - 1) * T) if started is not None else None,
        )  # fmt: skip
    return {"trial_id": tid, "samples": len(samples), "derived": filled, "provenance": prov, "skipped": None}
