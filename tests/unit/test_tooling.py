"""The repository's own checks, run as tests so `make test` enforces them: ruff lint (config in
pyproject.toml), ruff format (enabled after the one-time format commit), mypy on device/ and models/, and no
tracked file refers to a path outside the repository."""
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def _run(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_ruff_lint():
    r = _run(str(BIN / "ruff"), "check", "--no-cache", ".")
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.skip(reason="enabled after the one-time format commit")
def test_ruff_format():
    r = _run(str(BIN / "ruff"), "format", "--check", ".")
    assert r.returncode == 0, r.stdout + r.stderr


def test_mypy_device_and_models():
    r = _run(str(BIN / "mypy"))                   # files and options: [tool.mypy] in pyproject.toml
    assert r.returncode == 0, r.stdout + r.stderr
    assert "device" in " ".join(_mypy_files()) and "models" in " ".join(_mypy_files())


def _mypy_files() -> list[str]:


    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]["files"]


OUTSIDE = ("../shared", "/work/")


def test_no_tracked_file_refers_outside_the_repository():
    files = _run("git", "ls-files", "-z").stdout.split("\0")
    hits = []
    for name in filter(None, files):
        path = ROOT / name
        if name == "tests/unit/test_tooling.py" or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:                 # binary fixtures (.npz)
            continue
        for no, line in enumerate(text.splitlines(), 1):
            hits += [f"{name}:{no}: {line.strip()}" for s in OUTSIDE if s in line]
    assert not hits, "paths outside the repository:\n" + "\n".join(hits)
