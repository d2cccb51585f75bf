"""The first line every bench prints: its command, the UTC time, the git revision (with "+changes" when the
work tree differs from it) and the machine's load, so a committed output says what produced it."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def header() -> str:
    def git(*a: str) -> str:
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout.strip()

    rev = git("rev-parse", "--short", "HEAD") + (
        "+changes" if git("status", "--porcelain", "--untracked-files=no") else ""
    )
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    script = (
        Path(sys.argv[0]).resolve().relative_to(ROOT)
        if Path(sys.argv[0]).resolve().is_relative_to(ROOT)
        else sys.argv[0]
    )
    return (
        f"$ python {script} {' '.join(sys.argv[1:])}".rstrip()
        + f"   # {stamp}, git {rev}, {os.cpu_count()} CPUs, load average: {load}"
    )
