"""`aclab import FOLDER|FILE`: trial files into the store (docs/interchange.md).

A study (folder, zip or one file; backend/interchange/study.py) is checked first as a whole: the manifest,
every listed file present with its sha256, then every trial file read and checked (trial_file.read_trial_file
within the row caps of backend/interchange/limits.py; the task snapshot and subject through the API's own
rules, backend/interchange/checks.py; dtype, own checksum and force scale, backend/interchange/plausible.py)
and completed (derive.full_samples).  Only when all pass is anything written: one transaction per trial (its
subject, created by code if new, in the same one), so a failure leaves no partial trial.  Imported trials get
source "imported", the task snapshot of the file, the task id of a stored task with the same kind and spec
(else none), the file's recording times, and params = the file's params plus `import` = {file, sha256,
original trial id, original source, channels derived, content_sha256}.

Re-import: a trial whose samples are already in the store (same content hash, `content_hash`: sha256 of the
completed (N, C) float64 samples — what would be stored) is skipped, never stored twice; so is a second file
with the same samples within one import.  The result lists each skipped file with the stored trial it
duplicates.  Candidates are the stored trials with the same sample count (read and hashed).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

import numpy as np
from sqlalchemy import insert, select

from backend.db.engine import get_engine
from backend.db.models import ENDED_TRIAL_STATUSES, Subject, Task, Trial, TrialStatus
from backend.db.sample_writer import insert_trial
from backend.db.samples import read_samples
from backend.interchange.checks import check_snapshot, check_subject, json_problem, recording_times
from backend.interchange.derive import full_samples
from backend.interchange.errors import InterchangeError
from backend.interchange.limits import ImportLimits
from backend.interchange.plausible import check_force_scale
from backend.interchange.study import StudyFiles, open_study, sha256_file
from backend.interchange.trial_file import content_hash, read_trial_file

__all__ = ["content_hash", "import_path", "import_study", "import_upload"]


def _task_id(conn, cache: dict, snapshot: dict) -> int | None:
    kind = snapshot["kind"]
    if kind not in cache:
        cache[kind] = conn.execute(select(Task.id, Task.spec).where(Task.kind == kind).order_by(Task.id)).all()
    return next((tid for tid, spec in cache[kind] if spec == snapshot["spec"]), None)


def _subject_id(conn, subject: dict | None) -> int | None:
    if subject is None:
        return None
    sid = conn.execute(select(Subject.id).where(Subject.code == subject["code"])).scalar()
    if sid is None:
        sid = conn.execute(insert(Subject).values(**subject).returning(Subject.id)).scalar_one()
    return sid


class _Loaded:
    """One checked, completed trial file."""

    def __init__(self, name: str, path: Path, study: StudyFiles, limits: ImportLimits):
        cols, doc = read_trial_file(
            path, name, max_rows=limits.max_rows, max_columns=limits.max_columns,
            max_metadata_bytes=limits.max_metadata_bytes,
        )  # fmt: skip
        problem = json_problem(doc)
        if problem:
            raise InterchangeError(name, f"aclab.trial metadata: {problem}")
        self.snapshot = check_snapshot(doc["task"], name)
        code = doc.get("subject_code")
        self.subject = None if code is None else check_subject(code, study.subjects.get(code), name)
        self.meta = doc.get("trial") or {}
        self.times = recording_times(self.meta, name)
        try:
            self.samples, self.filled = full_samples(cols, self.snapshot)
        except (ValueError, TypeError, KeyError) as exc:  # a task spec the geometry refuses
            raise InterchangeError(name, f"metadata task: {exc}") from None
        check_force_scale(self.samples, self.snapshot, name)
        self.doc, self.name, self.path = doc, name, path


def stored_duplicate(engine, samples: np.ndarray, digest: str) -> int | None:
    """Id of a stored trial with exactly these samples (same content hash), else None."""
    with engine.connect() as conn:
        ids = list(conn.execute(select(Trial.id).where(Trial.n_samples == len(samples)).order_by(Trial.id)).scalars())
    return next((tid for tid in ids if content_hash(read_samples(engine, tid)) == digest), None)


def _check_all(engine, study: StudyFiles, limits: ImportLimits, progress) -> tuple[list[str], set[int], list[dict]]:
    """Pass 1: every file read and checked (nothing written); (content hashes, files to skip, skipped)."""
    digests: list[str] = []
    skipped: list[dict] = []
    skip: set[int] = set()
    seen: dict[str, str] = {}
    rows = 0
    for k, (name, path) in enumerate(study.trials):
        samples = _Loaded(name, path, study, limits).samples
        rows += len(samples)
        if rows > limits.max_total_rows:
            raise InterchangeError(
                name, f"the import holds more than {limits.max_total_rows} samples (ACLAB_IMPORT_MAX_TOTAL_ROWS)"
            )
        digest = content_hash(samples)
        digests.append(digest)
        if digest in seen:
            skip.add(k)
            skipped.append({"file": name, "trial_id": None, "reason": f"same samples as {seen[digest]} in this import"})
        elif (tid := stored_duplicate(engine, samples, digest)) is not None:
            skip.add(k)
            skipped.append({"file": name, "trial_id": tid, "reason": f"already in the store as trial {tid}"})
        seen.setdefault(digest, name)
        if progress:
            progress(0.5 * (k + 1) / len(study.trials), f"checked {name}")
    return digests, skip, skipped


def _store(engine, t: _Loaded, digest: str, tasks: dict) -> int:
    meta = t.meta
    params = dict(meta.get("params") or {}) if isinstance(meta.get("params"), dict) else {}
    params["import"] = {
        "file": t.name,
        "sha256": sha256_file(t.path),
        "original_trial_id": meta.get("id"),
        "original_source": meta.get("source") if isinstance(meta.get("source"), str) else None,
        "derived": t.filled,
        "protocol": t.doc.get("protocol"),
        "content_sha256": digest,
    }
    status = meta.get("status") if meta.get("status") in ENDED_TRIAL_STATUSES else TrialStatus.COMPLETED
    with engine.begin() as conn:
        return insert_trial(
            conn,
            t.samples,
            source="imported",
            status=status,
            task_snapshot=t.snapshot,
            task_id=_task_id(conn, tasks, t.snapshot),
            params=params,
            subject_id=_subject_id(conn, t.subject),
            m=meta.get("m"),
            q=meta.get("q"),
            dt_real=meta.get("dt_real"),
            started_at=t.times[0],
            ended_at=t.times[1],
        )


def import_study(
    database,
    study: StudyFiles,
    limits: ImportLimits | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> dict:
    """Check every file, then store each trial in its own transaction; returns ids and counts, the files
    skipped because their samples are already stored ({file, trial_id, reason}) and the warnings."""
    limits = limits or ImportLimits()
    if not study.trials:
        raise InterchangeError("import", "no trial file (*.parquet) found")
    engine = get_engine(database)
    digests, skip, skipped = _check_all(engine, study, limits, progress)
    ids, n_samples, derived = [], 0, set()
    tasks: dict = {}
    for k, (name, path) in enumerate(study.trials):  # pass 2: one transaction per new trial
        if k in skip:
            continue
        t = _Loaded(name, path, study, limits)
        tid = _store(engine, t, digests[k], tasks)
        ids.append(tid)
        n_samples += len(t.samples)
        derived.update(t.filled)
        if progress:
            progress(0.5 + 0.5 * (k + 1) / len(study.trials), f"imported {name} as trial {tid}")
    return {
        "trial_ids": ids,
        "trials": len(ids),
        "samples": n_samples,
        "derived": sorted(derived),
        "skipped": skipped,
        "warnings": study.warnings,
    }


def _guarded(run):
    try:
        return run()
    except RecursionError:  # a structure nested past the interpreter's limit anywhere in the input
        raise InterchangeError("import", "input nested too deeply") from None


def import_path(database, path: Path, progress=None, limits: ImportLimits | None = None) -> dict:
    """Import a study folder, a study zip or one trial file."""

    def run():
        with open_study(Path(path), str(path), limits) as study:
            return import_study(database, study, limits, progress)

    return _guarded(run)


def import_upload(database, file: BinaryIO, name: str, limits: ImportLimits | None = None) -> dict:
    """Import an uploaded .zip study or .parquet trial file (a file object; run it in a worker thread)."""

    def run():
        with open_study(file, name, limits) as study:
            return import_study(database, study, limits)

    return _guarded(run)
