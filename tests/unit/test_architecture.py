"""The architecture holds: import-linter's contracts (pyproject.toml: layers backend → models → device, no
import cycles among the modules of each package) and a response model on every API route."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import typing
from pathlib import Path

from fastapi.datastructures import DefaultPlaceholder
from fastapi.routing import APIRoute
from pydantic import BaseModel

from backend.app import create_app

ROOT = Path(__file__).resolve().parents[2]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def test_import_contracts_hold():
    """`lint-imports` (the venv's) keeps every contract; a new cycle or an upward import fails here."""
    assert LINT_IMPORTS.is_file(), f"{LINT_IMPORTS}: import-linter is not installed (pyproject [test] pins it)"
    res = subprocess.run([str(LINT_IMPORTS), "--no-cache"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    n = len(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"])
    assert n >= 5 and "0 broken" in res.stdout and f"{n} kept" in res.stdout, res.stdout


def test_every_source_folder_is_a_package():
    """A folder of modules without __init__.py is a namespace package that import-linter does not see:
    backend/runner/ was one, so no contract covered the live side (issue 28 §3)."""
    folders = {p.parent for top in ("backend", "models", "device") for p in (ROOT / top).rglob("*.py")}
    missing = sorted(str(f.relative_to(ROOT)) for f in folders if not (f / "__init__.py").is_file())
    assert missing == []


def _routes(routes, prefix: str = ""):
    """Every route of the app, also inside included routers (FastAPI includes them lazily)."""
    for r in routes:
        inner = getattr(r, "original_router", None)
        if inner is not None:
            yield from _routes(inner.routes, prefix + inner.prefix)
        else:
            yield prefix, r


def _is_schema(model) -> bool:
    if isinstance(model, type) and issubclass(model, BaseModel):
        return True
    return typing.get_origin(model) is list and _is_schema(typing.get_args(model)[0])


def test_every_api_route_declares_a_response_model(tmp_path, monkeypatch):
    """JSON routes name a pydantic response model (not a bare dict); pages, files, downloads and 204s declare
    their response class instead."""
    monkeypatch.setenv("ACLAB_DATA_DIR", str(tmp_path))
    monkeypatch.setenv("DATABASE_URL", f"sqlite:///{tmp_path / 'a.db'}")
    app = create_app()
    api = [(p, r) for p, r in _routes(app.routes) if isinstance(r, APIRoute)]
    assert len(api) > 60  # the walk reached the included routers
    bad = [
        f"{sorted(r.methods)} {p}{r.path}"
        for p, r in api
        if not _is_schema(r.response_model) and isinstance(r.response_class, DefaultPlaceholder)
    ]
    assert bad == [], "routes without a response model: " + ", ".join(bad)
    json_routes = [r for _, r in api if isinstance(r.response_class, DefaultPlaceholder)]
    assert len(json_routes) >= 50 and all(_is_schema(r.response_model) for r in json_routes)
