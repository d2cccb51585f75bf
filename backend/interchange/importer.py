"""`aclab import FOLDER|FILE`: trial files into the store (docs/interchange.md).

A study folder (or its zip) is checked first as a whole: the manifest's format, every listed file present
with its sha256, then every trial file read and checked (trial_file.read_trial_file) and completed
(derive.full_samples).  Only when all pass is anything written: one transaction per trial (its subject,
created by code if new, in the same one), so a failure leaves no partial trial.  Imported trials get
source "imported", the task snapshot of the file, the task id of a stored task with the same kind and
spec (else none), and params = the file's params plus `import` = {file, sha256, original trial id,
channels derived, content_sha256}.

Re-import: a trial whose samples are already in the store (same content hash, `content_hash`: sha256 of the
completed (N, C) float64 samples — what would be stored) is skipped, never stored twice; so is a second file
with the same samples within one import.  The result lists each skipped file with the stored trial it
duplicates.  Candidates are the stored trials with the same sample count (read and hashed); a trial's samples
are its content, whatever its source or metadata.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from sqlalchemy import insert, select

from backend.db.engine import get_engine
from backend.db.models import Subject, Task, Trial
from backend.db.sample_writer import insert_trial
from backend.db.samples import read_samples
from backend.interchange.derive import full_samples
from backend.interchange.export import STUDY_FORMAT
from backend.interchange.trial_file import FORMAT_VERSION, InterchangeError, read_trial_file

Item = tuple[str, Callable[[], bytes]]  # (file name in the study, reader of its bytes)


def _manifest(items: dict[str, Callable[[], bytes]], where: str) -> list[dict]:
    try:
        doc = json.loads(items["manifest.json"]())
    except ValueError as exc:
        raise InterchangeError(f"{where}/manifest.json", f"not JSON ({exc})") from None
    if (
        not isinstance(doc, dict)
        or doc.get("format") != STUDY_FORMAT
        or not isinstance(doc.get("format_version"), int)
        or doc["format_version"] > FORMAT_VERSION
    ):
        raise InterchangeError(
            f"{where}/manifest.json", f"not an {STUDY_FORMAT} manifest of version ≤ {FORMAT_VERSION}"
        )
    files = doc.get("files")
    if not isinstance(files, list) or not all(
        isinstance(f, dict) and isinstance(f.get("path"), str) and isinstance(f.get("sha256"), str) for f in files
    ):
        raise InterchangeError(f"{where}/manifest.json", "files: must be a list of {path, sha256}")
    return files


def _study_items(items: dict[str, Callable[[], bytes]], where: str) -> tuple[list[Item], dict[str, dict]]:
    """The trial files of a study (checksums verified against the manifest) and its subjects by code."""
    subjects: dict[str, dict] = {}
    if "manifest.json" not in items:  # a bare folder of trial files
        return [(n, r) for n, r in sorted(items.items()) if n.endswith(".parquet")], subjects
    trials: list[Item] = []
    for f in _manifest(items, where):
        name = f["path"]
        if name not in items:
            raise InterchangeError(f"{where}/{name}", "listed in the manifest but missing")
        data = items[name]()
        if hashlib.sha256(data).hexdigest() != f["sha256"]:
            raise InterchangeError(f"{where}/{name}", "sha256 differs from the manifest (file changed or damaged)")
        if name == "subjects.json":
            try:
                subjects = {str(x["code"]): x for x in json.loads(data) if isinstance(x, dict) and "code" in x}
            except (ValueError, TypeError) as exc:
                raise InterchangeError(f"{where}/{name}", f"not a list of subjects ({exc})") from None
        elif name.endswith(".parquet"):
            trials.append((name, items[name]))
    return trials, subjects


def folder_items(path: Path) -> tuple[list[Item], dict[str, dict]]:
    path = Path(path)
    if path.is_file():
        if path.suffix == ".zip":
            return zip_items(path.read_bytes(), str(path))
        return [(str(path), path.read_bytes)], {}
    if not path.is_dir():
        raise InterchangeError(str(path), "no such file or folder")
    files = {p.relative_to(path).as_posix(): p.read_bytes for p in path.rglob("*") if p.is_file()}
    return _study_items(files, str(path))


def zip_items(data: bytes, where: str = "upload.zip") -> tuple[list[Item], dict[str, dict]]:
    try:
        z = zipfile.ZipFile(io.BytesIO(data))
        names = [i.filename for i in z.infolist() if not i.is_dir()]
    except zipfile.BadZipFile as exc:
        raise InterchangeError(where, f"not a zip archive ({exc})") from None
    prefix = ""
    if "manifest.json" not in names:  # a zip of the study folder itself
        tops = {n.split("/", 1)[0] for n in names}
        if len(tops) == 1 and f"{next(iter(tops))}/manifest.json" in names:
            prefix = next(iter(tops)) + "/"
    items = {n[len(prefix) :]: (lambda n=n: z.read(n)) for n in names if n.startswith(prefix)}
    return _study_items(items, where)


def _task_id(conn, cache: dict, snapshot: dict) -> int | None:
    kind = snapshot["kind"]
    if kind not in cache:
        cache[kind] = conn.execute(select(Task.id, Task.spec).where(Task.kind == kind).order_by(Task.id)).all()
    return next((tid for tid, spec in cache[kind] if spec == snapshot["spec"]), None)


def _subject_id(conn, code: str | None, info: dict) -> int | None:
    if code is None:
        return None
    sid = conn.execute(select(Subject.id).where(Subject.code == code)).scalar()
    if sid is None:
        age, hand = info.get("age_band"), info.get("handedness")
        sid = conn.execute(
            insert(Subject)
            .values(
                code=code,
                age_band=age if isinstance(age, str) and len(age) <= 32 else None,
                handedness=hand if hand in ("left", "right", "ambidextrous") else None,
            )
            .returning(Subject.id)
        ).scalar_one()
    return sid


def _load(name: str, read: Callable[[], bytes]):
    data = read()
    cols, doc = read_trial_file(data, name)
    try:
        samples, filled = full_samples(cols, doc["task"])
    except (ValueError, TypeError, KeyError) as exc:  # a task spec the geometry refuses
        raise InterchangeError(name, f"metadata task: {exc}") from None
    return data, samples, filled, doc


def content_hash(samples: np.ndarray) -> str:
    """sha256 of a trial's samples: shape, then the float64 values bit for bit (little-endian, row-major)."""
    a = np.ascontiguousarray(samples, dtype="<f8")
    return hashlib.sha256(f"{a.shape[0]}x{a.shape[1]}:".encode() + a.tobytes()).hexdigest()


def stored_duplicate(engine, samples: np.ndarray, digest: str) -> int | None:
    """Id of a stored trial with exactly these samples (same content hash), else None."""
    with engine.connect() as conn:
        ids = list(conn.execute(select(Trial.id).where(Trial.n_samples == len(samples)).order_by(Trial.id)).scalars())
    return next((tid for tid in ids if content_hash(read_samples(engine, tid)) == digest), None)


def import_items(
    database,
    items: list[Item],
    subjects: dict[str, dict] | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> dict:
    """Check every file, then store each trial in its own transaction; returns ids and counts, and the
    files skipped because their samples are already stored ({file, trial_id, reason})."""
    if not items:
        raise InterchangeError("import", "no trial file (*.parquet) found")
    engine = get_engine(database)
    digests: list[str] = []
    skipped: list[dict] = []
    skip: set[int] = set()
    seen: dict[str, str] = {}
    for k, (name, read) in enumerate(items):  # pass 1: nothing is written unless all files pass
        samples = _load(name, read)[1]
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
            progress(0.5 * (k + 1) / len(items), f"checked {name}")
    ids, n_samples, derived = [], 0, set()
    tasks: dict = {}
    for k, (name, read) in enumerate(items):  # pass 2: one transaction per new trial
        if k in skip:
            continue
        data, samples, filled, doc = _load(name, read)
        meta = doc.get("trial") or {}
        params = dict(meta.get("params") or {}) if isinstance(meta.get("params"), dict) else {}
        params["import"] = {
            "file": name,
            "sha256": hashlib.sha256(data).hexdigest(),
            "original_trial_id": meta.get("id"),
            "derived": filled,
            "protocol": doc.get("protocol"),
            "content_sha256": digests[k],
        }
        status = meta.get("status") if meta.get("status") in ("completed", "interrupted", "aborted") else "completed"
        with engine.begin() as conn:
            code = doc.get("subject_code")
            tid = insert_trial(
                conn,
                samples,
                source="imported",
                status=status,
                task_snapshot=doc["task"],
                task_id=_task_id(conn, tasks, doc["task"]),
                params=params,
                subject_id=_subject_id(conn, code, (subjects or {}).get(code or "", {})),
                m=meta.get("m"),
                q=meta.get("q"),
                dt_real=meta.get("dt_real"),
            )
        ids.append(tid)
        n_samples += len(samples)
        derived.update(filled)
        if progress:
            progress(0.5 + 0.5 * (k + 1) / len(items), f"imported {name} as trial {tid}")
    return {
        "trial_ids": ids,
        "trials": len(ids),
        "samples": n_samples,
        "derived": sorted(derived),
        "skipped": skipped,
    }


def import_path(database, path: Path, progress=None) -> dict:
    """Import a study folder, a study zip or one trial file."""
    items, subjects = folder_items(Path(path))
    return import_items(database, items, subjects, progress)
