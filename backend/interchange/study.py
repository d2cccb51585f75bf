"""A study to import, as files on disk (docs/interchange.md "Import"): a folder, a zip or one trial file.

`open_study` turns any of them into `StudyFiles`: the trial files (name → path) to import, the subjects of
subjects.json by code, and warnings (files outside the manifest, which are never read).  A zip is unpacked
once into a temporary folder (backend/interchange/limits.py: caps checked on the central directory first);
a folder is read where it is.  The manifest is checked before any trial file is parsed: its format, every
listed path plain, listed once and present, every sha256 equal (each file hashed once, streamed from disk).
"""

from __future__ import annotations

import hashlib
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from backend.interchange.checks import check_subject
from backend.interchange.errors import InterchangeError, load_json
from backend.interchange.limits import ImportLimits, copy_upload, extract, open_zip, safe_name, zip_listing
from backend.interchange.manifest import check_manifest

STUDY_FILES = ("manifest.json", "tasks.json", "subjects.json")


@dataclass
class StudyFiles:
    trials: list[tuple[str, Path]]  # (name in the study, file on disk), in manifest order
    subjects: dict[str, dict] = field(default_factory=dict)  # code → {code, age_band, handedness}
    warnings: list[str] = field(default_factory=list)
    entries: dict[str, dict] = field(default_factory=dict)  # manifest entry of each trial file


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _subjects(path: Path, where: str, limits: ImportLimits) -> dict[str, dict]:
    doc = load_json(path.read_bytes(), where, limits.max_metadata_bytes)
    if not isinstance(doc, list) or not all(isinstance(x, dict) for x in doc):
        raise InterchangeError(where, "not a list of subjects ({code, age_band, handedness})")
    out = {}
    for i, x in enumerate(doc):
        s = check_subject(x.get("code"), x, where, f"[{i}].code")
        out[s["code"]] = s
    return out


def _from_files(files: dict[str, Path], where: str, limits: ImportLimits, unread: list[str]) -> StudyFiles:
    """Checks a study's files (name → path on disk); `unread`: names of members never unpacked."""
    if "manifest.json" not in files:  # a bare folder of trial files
        trials = [(n, p) for n, p in sorted(files.items()) if n.endswith(".parquet")]
        skipped = sorted([n for n in files if not n.endswith(".parquet")] + unread)
        return StudyFiles(trials, warnings=[f"{n}: not a trial file (ignored)" for n in skipped])
    manifest = check_manifest(
        load_json(files["manifest.json"].read_bytes(), f"{where}/manifest.json", limits.max_metadata_bytes),
        f"{where}/manifest.json",
    )
    study = StudyFiles([])
    listed = set()
    for entry in manifest["files"]:
        name = safe_name(entry["path"], f"{where}/manifest.json")
        if name in listed:
            raise InterchangeError(f"{where}/manifest.json", f"files: {name!r} listed more than once")
        listed.add(name)
        if name not in files:
            raise InterchangeError(f"{where}/{name}", "listed in the manifest but missing")
        if sha256_file(files[name]) != entry["sha256"]:
            raise InterchangeError(f"{where}/{name}", "sha256 differs from the manifest (file changed or damaged)")
        if name == "subjects.json":
            study.subjects = _subjects(files[name], f"{where}/{name}", limits)
        elif name.endswith(".parquet"):
            study.trials.append((name, files[name]))
            study.entries[name] = entry
    outside = sorted((set(files) | set(unread)) - listed - {"manifest.json"})
    study.warnings = [f"{n}: not listed in the manifest (ignored, not imported)" for n in outside]
    return study


def _zip_files(source: BinaryIO | Path, dest: Path, where: str, limits: ImportLimits) -> StudyFiles:
    z = open_zip(source, where)
    with z:
        members = zip_listing(z, where, limits)
        prefix = ""
        if "manifest.json" not in members:  # a zip of the study folder itself
            tops = {n.split("/", 1)[0] for n in members}
            if len(tops) == 1 and f"{next(iter(tops))}/manifest.json" in members:
                prefix = next(iter(tops)) + "/"
        names = {n[len(prefix) :]: info for n, info in members.items() if n.startswith(prefix)}
        files: dict[str, Path] = {}
        if "manifest.json" in names:
            files["manifest.json"] = extract(z, names["manifest.json"], dest, "manifest.json", where=where)
            doc = load_json(files["manifest.json"].read_bytes(), f"{where}/manifest.json", limits.max_metadata_bytes)
            wanted = {e["path"] for e in check_manifest(doc, f"{where}/manifest.json")["files"]}
        else:
            wanted = {n for n in names if n.endswith(".parquet")}
        for n in sorted(wanted & set(names)):  # each member unpacked once, however often it is listed
            files[n] = extract(z, names[n], dest, n, where=where)
        unread = sorted(set(names) - set(files))
    return _from_files(files, where, limits, unread)


def _folder_files(path: Path, limits: ImportLimits) -> StudyFiles:
    files = {}
    for p in path.rglob("*"):
        if p.is_file():
            files[p.relative_to(path).as_posix()] = p
            if len(files) > limits.max_entries:
                raise InterchangeError(str(path), f"more than {limits.max_entries} files (the entry limit)")
    return _from_files(files, str(path), limits, [])


@contextmanager
def open_study(source: Path | BinaryIO, name: str | None = None, limits: ImportLimits | None = None):
    """StudyFiles of a folder, a .zip or a .parquet (a path, or an uploaded file object with its `name`);
    temporary files live as long as the context."""
    limits = limits or ImportLimits()
    where = name or str(source)
    with tempfile.TemporaryDirectory(prefix="aclab-import-") as tmp:
        dest = Path(tmp)
        if isinstance(source, Path) and source.is_dir():
            yield _folder_files(source, limits)
        elif where.endswith(".zip"):
            yield _zip_files(source, dest, where, limits)
        elif where.endswith(".parquet"):
            if not isinstance(source, Path):
                source = copy_upload(source, dest / "upload.parquet")
            yield StudyFiles([(where, source)])
        elif isinstance(source, Path) and not source.exists():
            raise InterchangeError(where, "no such file or folder")
        elif where.lower().endswith((".bag", ".xdf", ".xdfz", ".csv")):
            raise InterchangeError(
                where, "a rig recording, not a study: import it with `aclab import-recording` or the recording form"
            )
        else:
            raise InterchangeError(where, "must be a .zip study or a .parquet trial file")
