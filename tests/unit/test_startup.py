"""The server starts without the analysis and simulation stacks (issue 31: first answer ≤ 1.5 s; the figure
is bench/bench_startup.py's, not a timed test).

A fresh interpreter does what `aclab serve` does before its first answer — imports backend.cli.serve, checks
the store (`refusal`), builds the app, runs its lifespan start-up on a fresh store (migration, defaults, the
session manager whose servo spare warms in a process of its own) — and answers GET /api/health; then none of
the heavy packages may be in sys.modules.  A failure names the import chain that pulled the package in
(from `python -X importtime`), so the eager import is easy to find."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HEAVY = (
    "torch",
    "sklearn",
    "scipy",
    "numba",
    "llvmlite",
    "matplotlib",
    "plotly",
    "hmmlearn",
    "pywt",
    "pinocchio",
    "viser",
    "pyarrow",
    "rosbags",
    "pyxdf",
    "pylsl",
    "pandas",
    "dask",
    "distributed",
)
PROBE = r"""
import json, sys
import backend.cli, backend.cli.serve
from fastapi.testclient import TestClient
from backend.config import get_settings
settings = get_settings()
assert backend.cli.serve.refusal(settings.database_url, "127.0.0.1", settings.password) is None
with TestClient(backend.cli.serve.create_app(settings)) as client:   # runs the lifespan start-up
    health = client.get("/api/health")
    print(json.dumps({"status": health.status_code, "servo": health.json()["servo"], "modules": sorted(sys.modules)}))
"""


def _chain(importtime: str, module: str) -> str:
    """'module <- importer <- … <- top' from `-X importtime` output (children are listed before parents)."""
    rows = [
        (len(m[1]) // 2, m[2]) for m in re.finditer(r"^import time:\s+\d+ \|\s+\d+ \| (\s*)(\S+)$", importtime, re.M)
    ]
    hits = [i for i, (_, name) in enumerate(rows) if name == module]  # the package itself, else a submodule
    hits += [i for i, (_, name) in enumerate(rows) if name.startswith(module + ".")]
    for i in hits[:1]:
        depth, name = rows[i]
        chain = [name]
        for d, parent in rows[i + 1 :]:
            if d < depth:
                chain.append(parent)
                depth = d
        return " <- ".join(chain)
    return f"{module} (no import chain found)"


def test_serving_the_first_answer_loads_none_of_the_heavy_packages(tmp_path):
    env = {**os.environ, "ACLAB_DATA_DIR": str(tmp_path / "data")}
    env.pop("DATABASE_URL", None)
    env.pop("ACLAB_AUTO_COHORT", None)
    run = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", PROBE],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got["status"] == 200 and got["servo"] in ("warming", "warm")
    assert "backend.api.runner" in got["modules"] and "backend.db.migrate" in got["modules"]  # it did start up
    loaded = [m for m in HEAVY if m in got["modules"]]
    assert not loaded, "eager imports at server start-up:\n" + "\n".join(_chain(run.stderr, m) for m in loaded)
