"""Import rate of an exported study (issue 18 §4): a virtual cohort is simulated once into a scratch store,
exported (`aclab export` code path), and imported into a fresh store; prints samples/s of the import (both
passes: every file checked before any is written, then one transaction per trial) and of the export.

    .venv/bin/python bench/bench_import.py [--subjects 12] [--tasks 20] [--workers 2]

--tasks N uses the first N tasks of the default protocol (20 = the whole protocol).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from backend.cohorts import run_cohort  # noqa: E402
from backend.db.engine import Database  # noqa: E402
from backend.db.models import Protocol, ProtocolTask  # noqa: E402
from backend.interchange.export import export_study  # noqa: E402
from backend.interchange.importer import import_path  # noqa: E402
from bench.header import header  # noqa: E402
from device.contract import DEFAULT_PROTOCOL_NAME  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--tasks", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        src = f"sqlite:///{tmp / 'source.db'}"
        db = Database(src)
        db.startup()
        with db.session() as s, s.begin():
            full = s.query(Protocol).filter_by(name=DEFAULT_PROTOCOL_NAME).one()
            p = Protocol(name="bench")
            p.items = [ProtocolTask(position=k, task_id=t) for k, t in enumerate(full.task_ids[: args.tasks])]
            s.add(p)
        t0 = time.perf_counter()
        run_cohort(src, args.subjects, args.seed, "bench", workers=args.workers)
        t_sim = time.perf_counter() - t0
        t0 = time.perf_counter()
        manifest = export_study(src, tmp / "study", protocol="bench")
        t_exp = time.perf_counter() - t0
        n = sum(f.get("samples", 0) for f in manifest["files"])
        mb = sum(f["bytes"] for f in manifest["files"]) / 1e6  # every file the manifest lists (BIDS TSVs too)
        mb_pq = sum(f["bytes"] for f in manifest["files"] if str(f.get("path", "")).endswith(".parquet")) / 1e6
        dest = f"sqlite:///{tmp / 'dest.db'}"
        Database(dest).startup()
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        out = import_path(dest, tmp / "study")
        t_imp = time.perf_counter() - t0
        assert out["samples"] == n
    print(header())
    print(
        f"study: {args.subjects} subjects x {args.tasks} tasks = {manifest['n_trials']} trials, {n:,} samples, "
        f"{mb:.1f} MB in the manifest's files, {mb_pq:.1f} MB of it Parquet (seed {args.seed}; simulated in {t_sim:.0f} s, not timed below)"
    )
    print(f"export: {t_exp:.1f} s = {n / t_exp:,.0f} samples/s")
    print(
        f"import: {t_imp:.1f} s = {n / t_imp:,.0f} samples/s (check pass, duplicate check, one transaction per trial, SQLite)"
    )
    print(f"load: {load:.1f} at the import start, {os.getloadavg()[0]:.1f} after; {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
