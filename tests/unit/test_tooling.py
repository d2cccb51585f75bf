"""The repository's own checks, run as tests so `make test` enforces them: ruff lint (config in
pyproject.toml), ruff format (enabled after the one-time format commit), mypy on device/, models/ and the
whole backend/ package (pyproject.toml), and no tracked file refers to a path outside the repository."""

import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def _run(*cmd: str) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_ruff_lint():
    r = _run(str(BIN / "ruff"), "check", "--no-cache", ".")
    assert r.returncode == 0, r.stdout + r.stderr


def test_ruff_format():
    r = _run(str(BIN / "ruff"), "format", "--check", ".")
    assert r.returncode == 0, r.stdout + r.stderr


TYPED = ("device", "models", "backend")  # whole packages (issue 28 §3), no per-module list


def test_mypy_device_models_and_backend():
    r = _run(str(BIN / "mypy"))  # files and options: [tool.mypy] in pyproject.toml
    assert r.returncode == 0, r.stdout + r.stderr
    assert set(TYPED) <= set(_mypy_files())
    assert "ignore_errors" not in (ROOT / "pyproject.toml").read_text()  # no blanket ignores


def _mypy_files() -> list[str]:

    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]["files"]


OUTSIDE = ("../" + "shared", "/" + "work/")  # built from parts, so this file does not name them itself


def test_no_tracked_file_refers_outside_the_repository():
    files = _run("git", "ls-files", "-z").stdout.split("\0")
    hits = []
    for name in filter(None, files):
        path = ROOT / name
        if name == "tests/unit/test_tooling.py" or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:  # binary fixtures (.npz)
            continue
        for no, line in enumerate(text.splitlines(), 1):
            hits += [f"{name}:{no}: {line.strip()}" for s in OUTSIDE if s in line]
    assert not hits, "paths outside the repository:\n" + "\n".join(hits)


def _pins() -> dict[str, str]:
    from packaging.requirements import Requirement

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    out = {}
    for text in project["dependencies"] + project["optional-dependencies"]["test"]:
        req = Requirement(text)
        (spec,) = req.specifier  # every direct dependency is pinned exactly
        assert spec.operator == "==", text
        out[req.name.lower().replace("_", "-")] = spec.version
    return out


def _lock() -> dict[str, str]:
    lines = (ROOT / "constraints.txt").read_text().splitlines()
    return dict(line.split("==") for line in lines if line and not line.startswith("#"))


def test_every_directly_imported_package_is_pinned():
    import ast

    dist_of = {
        "PIL": "pillow",
        "pinocchio": "pin",
        "pywt": "pywavelets",
        "sklearn": "scikit-learn",
        "sqlalchemy": "sqlalchemy",
        "swagger_ui_bundle": "swagger-ui-bundle",
        "yaml": "pyyaml",
    }
    local = {"backend", "device", "models", "tests", "bench", "frontend"}
    imported = set()
    for folder in local:
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    imported |= {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    imported.add(node.module.split(".")[0])
    third_party = imported - set(sys.stdlib_module_names) - local
    pins = _pins()
    unpinned = sorted(m for m in third_party if dist_of.get(m, m).lower().replace("_", "-") not in pins)
    assert not unpinned, f"imported but not pinned in pyproject.toml: {unpinned}"


def test_constraints_match_the_pins_and_the_closure():
    from backend.lock import closure, roots

    pins, lock = _pins(), _lock()
    assert {k: lock.get(k) for k in pins} == pins  # the lock agrees with every pin
    assert lock["torch"] == "2.13.0" and not [k for k in lock if k.startswith("nvidia")]
    assert "aclab" not in lock
    expected = closure(roots())
    expected.pop("aclab", None)
    assert lock == expected, "constraints.txt is stale: run `make lock`"
