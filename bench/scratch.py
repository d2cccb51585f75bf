"""The data folder a benchmark works in: the one `--data` names (kept), or a temporary one removed when the
benchmark ends unless `--keep` is given (a chain bench's temporary store is 1–3 GB: left behind, a few runs
fill a disk)."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path


def scratch_folder(given: str | None, prefix: str, keep: bool = False) -> Path:
    """`given` as a Path (created if missing, never removed), else a new temporary folder removed at exit."""
    if given:
        folder = Path(given)
        folder.mkdir(parents=True, exist_ok=True)
        return folder
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    if keep:
        print(f"--keep: the temporary data folder stays: {folder}")
    else:
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return folder
