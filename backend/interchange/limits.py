"""Bounded work for an import (docs/interchange.md "Limits"): how much a study may unpack, how many entries
and rows it may hold, and the one place a zip is unpacked.

A zip is never decompressed on the event loop nor more than once: `unpack_zip` (called in a worker thread)
first checks the central directory alone — the number of entries, every name (no absolute path, no `..`, no
NUL), each member's declared size and their sum against `max_unpacked_bytes` — then copies each member it
needs to a temporary folder in 1 MiB blocks, counting the bytes actually produced (a member that inflates past
its declared size is cut off: zipfile stops at the declared size and checks the CRC).  Everything after reads
the unpacked files from disk.  The row caps are checked from the Parquet footer before any column is read
(trial_file.read_trial_file), so a few KiB that claim millions of rows cost nothing.
"""

from __future__ import annotations

import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import BinaryIO

from backend.interchange.errors import InterchangeError

BLOCK = 1 << 20


@dataclass(frozen=True)
class ImportLimits:
    """Caps of one import (defaults: the settings' defaults, backend/config.py ACLAB_IMPORT_*)."""

    max_unpacked_bytes: int = 1024 * 10**6  # sum of the members' sizes once unpacked
    max_entries: int = 10_000  # entries of a zip (or files of a folder)
    max_rows: int = 1_000_000  # samples in one trial file (16.7 min at 1 kHz, 264 MB as float64)
    max_total_rows: int = 20_000_000  # samples in the whole import
    max_columns: int = 128  # columns of one trial file (aclab writes 33)
    max_metadata_bytes: int = 1 << 20  # the aclab.trial JSON of one file, manifest.json, subjects.json

    @classmethod
    def from_settings(cls, settings) -> ImportLimits:
        return cls(
            max_unpacked_bytes=int(settings.import_max_unpacked_mb * 1e6),
            max_entries=int(settings.import_max_entries),
            max_rows=int(settings.import_max_rows),
            max_total_rows=int(settings.import_max_total_rows),
        )


def safe_name(name: str, where: str) -> str:
    """A member name usable as a relative path inside the study (else InterchangeError naming it)."""
    p = PurePosixPath(name.replace("\\", "/"))
    if "\x00" in name or p.is_absolute() or ".." in p.parts or (p.parts and ":" in p.parts[0]) or not p.parts:
        raise InterchangeError(f"{where}/{name!r}", "member name is not a plain relative path")
    return p.as_posix()


def zip_listing(z: zipfile.ZipFile, where: str, limits: ImportLimits) -> dict[str, zipfile.ZipInfo]:
    """The zip's file members by safe name, checked against the entry and size caps (nothing decompressed)."""
    infos = z.infolist()
    if len(infos) > limits.max_entries:
        raise InterchangeError(where, f"{len(infos)} entries, more than the limit of {limits.max_entries}")
    members: dict[str, zipfile.ZipInfo] = {}
    total = 0
    for info in infos:
        if info.is_dir():
            continue
        name = safe_name(info.filename, where)
        if name in members:
            raise InterchangeError(f"{where}/{name}", "member present twice in the zip")
        members[name] = info
        total += info.file_size
    if total > limits.max_unpacked_bytes:
        raise InterchangeError(
            where,
            f"its members unpack to {total} bytes, more than the limit of {limits.max_unpacked_bytes} "
            "(ACLAB_IMPORT_MAX_UNPACKED_MB)",
        )
    return members


def extract(z: zipfile.ZipFile, info: zipfile.ZipInfo, dest: Path, name: str, *, where: str) -> Path:
    """Copy one member to `dest`/`name` in blocks; at most its declared size is ever produced."""
    out = dest / safe_name(name, where)
    out.parent.mkdir(parents=True, exist_ok=True)
    left = info.file_size
    try:
        with z.open(info) as src, out.open("wb") as dst:
            while left > 0:
                block = src.read(min(BLOCK, left))
                if not block:
                    break
                dst.write(block)
                left -= len(block)
            if src.read(1):  # zipfile never yields more than the declared size; kept as a guard
                raise InterchangeError(f"{where}/{info.filename}", "member larger than its declared size")
    except (zipfile.BadZipFile, OSError, EOFError, NotImplementedError, RuntimeError) as exc:
        raise InterchangeError(f"{where}/{info.filename}", f"cannot be unpacked ({exc})") from None
    return out


def open_zip(source: BinaryIO | Path, where: str) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(source)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as exc:
        raise InterchangeError(where, f"not a zip archive ({exc})") from None


def copy_upload(src: BinaryIO, dest: Path) -> Path:
    """An uploaded single file, copied to disk in blocks (the upload may be spooled in memory)."""
    with dest.open("wb") as out:
        shutil.copyfileobj(src, out, BLOCK)
    return dest
