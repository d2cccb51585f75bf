"""A plain (non-editable) install serves the pages: frontend/ is package data.

What this proves: the wheel that `pip install .` would install contains every tracked file under frontend/
byte for byte, and Python started outside the repository (cwd = a temp dir) with only the unpacked wheel
ahead of site-packages imports `frontend`, `backend.app` and the page routers from the wheel, finds the
pages through importlib.resources, and the app built from the wheel answers GET / and GET /static/... with
the wheel's files, without having loaded torch (seconds of every start-up).  It does not install into a
fresh venv (the dependencies come from the shared venv)."""

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

PROBE = r"""
import json, sys
from pathlib import Path
from importlib.resources import files
from fastapi.testclient import TestClient
import frontend, backend.app, backend.api.pages, backend.api.demo, backend.api.runner
app = backend.app.create_app()
client = TestClient(app)                       # no lifespan: the store is never opened
index, css = client.get("/"), client.get("/static/aclab.css")
print(json.dumps({
    "frontend": frontend.__file__, "backend": backend.app.__file__, "root": str(frontend.root()),
    "resources": str(files("frontend") / "pages" / "login.html"),
    "app_frontend": str(backend.app.FRONTEND), "pages": str(backend.api.pages.PAGES),
    "demo": str(backend.api.demo.FRONTEND), "runner": str(backend.api.runner.FRONTEND),
    "index": [index.status_code, index.text], "css": [css.status_code, css.text],
    "torch": "torch" in sys.modules}))
"""


@pytest.mark.slow
def test_wheel_carries_and_serves_the_frontend(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", str(ROOT), "-w", str(wheels)],
        cwd=tmp_path,
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = wheels.glob("aclab-*.whl")
    tracked = subprocess.run(
        ["git", "ls-files", "frontend"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    assert any(n.startswith("frontend/pages/") for n in tracked) and any(
        n.startswith("frontend/static/") for n in tracked
    )
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        missing = [n for n in tracked if n not in names]
        assert not missing, f"not in the wheel: {missing}"
        assert all(z.read(n) == (ROOT / n).read_bytes() for n in tracked)
        unpacked = tmp_path / "unpacked"
        z.extractall(unpacked)

    env = {**os.environ, "PYTHONPATH": str(unpacked), "ACLAB_DATA_DIR": str(tmp_path / "data")}
    env.pop("DATABASE_URL", None)
    out = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout.strip().splitlines()[-1])
    base = unpacked / "frontend"
    for key in ("frontend", "backend", "root", "resources", "app_frontend", "pages", "demo", "runner"):
        assert Path(got[key]).resolve().is_relative_to(unpacked.resolve()), (key, got[key])
    assert Path(got["root"]) == base and Path(got["pages"]) == base / "pages"
    assert got["index"] == [200, (base / "index.html").read_text()]
    assert got["css"] == [200, (base / "static" / "aclab.css").read_text()]
    assert got["torch"] is False  # the app is built without torch (models.registry imports the nets on first use)
