"""A sweep end to end (`aclab sweep`: start-up, every point's cohort and analysis chain, the report) on one
worker, on a pool of two, and on a 2-worker Dask LocalCluster, in one run (issue 29 §3).  Each engine gets a
fresh SQLite store with the same protocol; the points' stored figures are compared across engines.

    .venv/bin/python bench/bench_sweep_engines.py [--presets novice,expert] [--seeds 1,2] [--subjects 6]
                                                   [--tasks 10] [--classifiers baseline,contact_time,hmm]

The protocol is the default protocol's first --tasks path-following tasks (as tests/unit/test_sweep.py's).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sqlalchemy import select  # noqa: E402

from backend.db.engine import Database  # noqa: E402
from backend.db.models import Protocol, ProtocolTask, SweepPoint, Task  # noqa: E402
from bench.header import header  # noqa: E402

ENGINES = {  # name → the CLI's engine flags
    "pool, 1 worker": ["--workers", "1"],
    "pool, 2 workers": ["--workers", "2"],
    "Dask LocalCluster, 2 workers": ["--workers", "2", "--dask"],
}


def _store(folder: Path, n_tasks: int) -> str:
    """A SQLite store with protocol "bench": the default protocol's first n_tasks path-following tasks."""
    url = f"sqlite:///{folder / 'aclab.db'}"
    db = Database(url)
    db.startup()
    with db.session() as s, s.begin():
        tasks = s.scalars(select(Task).where(Task.kind == "path").order_by(Task.id)).all()[:n_tasks]
        p = Protocol(name="bench")
        p.items = [ProtocolTask(position=i, task_id=t.id) for i, t in enumerate(tasks)]
        s.add(p)
    return url


def _figures(url: str) -> list:
    with Database(url).session() as s:
        return [
            (p.status, json.dumps(p.results.get("kinds"), sort_keys=True))
            for p in s.scalars(select(SweepPoint).order_by(SweepPoint.position))
        ]


def run(flags: list[str], args, folder: Path) -> tuple[float, list, str]:
    url = _store(folder, args.tasks)
    env = {**os.environ, "DATABASE_URL": url, "ACLAB_DATA_DIR": str(folder)}
    cmd = [sys.executable, "-m", "backend.cli", "sweep", "--protocol", "bench", "--preset", args.presets]
    cmd += ["--seeds", args.seeds, "--subjects", str(args.subjects), "--classifiers", args.classifiers]
    cmd += ["--boot", str(args.boot), *flags]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(flags)}: aclab sweep failed:\n{r.stderr[-3000:]}")
    return wall, _figures(url), r.stdout


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default="novice,expert")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--subjects", type=int, default=6)
    ap.add_argument("--tasks", type=int, default=10, help="path-following tasks of the protocol")
    ap.add_argument("--classifiers", default="baseline,contact_time,hmm", help="default: aclab sweep's")
    ap.add_argument("--boot", type=int, default=200)
    args = ap.parse_args()
    n_points = len(args.presets.split(",")) * len(args.seeds.split(","))
    print(header())
    print(
        f"sweep: {n_points} points x {args.subjects} subjects x {args.tasks} path tasks "
        f"(presets {args.presets}, seeds {args.seeds}), classifiers {args.classifiers}, boot {args.boot}; "
        f"load {os.getloadavg()[0]:.1f}, {os.cpu_count()} CPUs"
    )
    walls, figures = {}, {}
    for name, flags in ENGINES.items():
        with tempfile.TemporaryDirectory(prefix="aclab-bench-sweep-") as tmp:
            walls[name], figures[name], _ = run(flags, args, Path(tmp))
        done = sum(st == "done" for st, _ in figures[name])
        print(f"  {name}: {walls[name]:.1f} s wall, {done}/{n_points} points done; load {os.getloadavg()[0]:.1f}")
    one, two, dask = (walls[k] for k in ENGINES)
    same = all(f == figures["pool, 1 worker"] for f in figures.values())
    print(
        f"speed-up 2 workers / 1 worker: {one / two:.2f}x; Dask / pool (2 workers): {dask / two:.2f}x; "
        f"same figures on every engine: {same}; load {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    main()
