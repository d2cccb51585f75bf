"""Training of the default cohort's two datasets (issue 31 goal: ≤ 30 s wall on 2 cores), serially and on a
pool of 2 processes, side by side in one run, with a check that both stored the same models.

The default cohort (`aclab simulate`: 12 subjects, seed 1, 2 workers) is simulated into a temporary store
unless --data names a data folder that holds one; the two datasets are built as `aclab analyse` builds
them (random split, seed 0).  Then, --rounds times in alternation, every default classifier is fitted on
both datasets
  serially — backend/analysis/train_pool.fit_pairs with workers=1 (`aclab analyse --workers 1`), one pair at
             a time, so each recogniser's wall and CPU time are its own;
  pooled   — fit_pairs with workers=2 (`aclab analyse --workers 2`, POST /api/training): the HMMs' EM
             restarts on a pool of 2 spawned processes while the nets and baselines fit in this process;
             per recogniser its wall time from start to stored (they overlap).
CPU of the pooled stage = this process + the pool's processes (RUSAGE_CHILDREN once they are joined).
The median round is the figure.  Every pooled model's stored parameters are compared with the serial one's.

    .venv/bin/python bench/bench_training.py [--data DIR] [--rounds 1] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402
from bench.scratch import scratch_folder  # noqa: E402

GOAL_S = 30.0


def _cohort(data: Path) -> None:
    env = {**os.environ, "ACLAB_DATA_DIR": str(data)}
    env.pop("DATABASE_URL", None)
    cmd = [sys.executable, "-m", "backend.cli", "simulate", "--subjects", "12", "--seed", "1", "--workers", "2"]
    subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def serial(url: str, ids: list[int], names: list[str], cache: dict) -> tuple[dict, float, float]:
    from backend.analysis.progress import no_progress
    from backend.analysis.train_pool import fit_pairs
    from backend.db.engine import Store

    per, w0, c0 = {}, time.perf_counter(), time.process_time()
    for did in ids:
        for name in names:
            t, c = time.perf_counter(), time.process_time()
            (fitted,) = fit_pairs(no_progress, Store(url), [did], [name], cache=cache, workers=1)
            per[(did, name)] = (time.perf_counter() - t, time.process_time() - c, fitted[2])
    return per, time.perf_counter() - w0, time.process_time() - c0


def pooled(url: str, ids: list[int], names: list[str], cache: dict, workers: int) -> tuple:
    """(per pair (wall, None, model ids), wall, CPU, this process's CPU, the pool's processes' CPU)."""
    from backend.analysis.progress import no_progress
    from backend.analysis.train_pool import fit_pairs
    from backend.db.engine import Store

    w0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu()
    fitted = fit_pairs(no_progress, Store(url), ids, names, cache=cache, workers=workers)
    wall, here, pool = time.perf_counter() - w0, time.process_time() - c0, _children_cpu() - k0
    return {(d, n): (s, None, m) for d, n, m, s in fitted}, wall, here + pool, here, pool


def same_models(url: str, a: dict, b: dict) -> list[str]:
    """The pairs whose stored models differ in a parameter or in their metadata."""
    from backend.analysis.datasets_store import load_fitted_model
    from backend.db.engine import Store

    bad = []
    for pair in a:
        x, y = (load_fitted_model(Store(url), r[pair][2][0]) for r in (a, b))
        sx, sy = x._get_state(), y._get_state()
        equal = x.metadata == y.metadata and sx.keys() == sy.keys()
        if not (equal and all(np.array_equal(sx[k], sy[k]) for k in sx)):
            bad.append(f"{pair[1]} on dataset {pair[0]}")
    return bad


def main() -> int:
    from backend.analysis.datasets import build_datasets, load_dataset
    from backend.analysis.progress import no_progress
    from backend.db.engine import Store
    from models.registry import DEFAULT_CLASSIFIERS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="data folder holding the default cohort (default: simulate one)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary data folder")
    ap.add_argument("--rounds", type=int, default=1, help="serial + pooled rounds, alternating (median)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    print(header())
    data = scratch_folder(args.data, "aclab-bench-training-", keep=args.keep)
    if not args.data:
        _cohort(data)
    url = f"sqlite:///{data / 'aclab.db'}"
    built = build_datasets(no_progress, Store(url), {}, "random", seed=0)
    ids = [d["id"] for d in built["datasets"]]
    cache = {did: load_dataset(Store(url), did) for did in ids}
    kinds = {d["id"]: d["kind"] for d in built["datasets"]}
    sizes = ", ".join(f"{kinds[i]} {len(cache[i][1])}" for i in ids)
    where = "from --data" if args.data else "simulated here"
    print(
        f"default cohort (12 subjects, seed 1; {where}); training segments per dataset: {sizes} (random split, seed 0)"
    )
    names = list(DEFAULT_CLASSIFIERS)
    rounds = []
    for k in range(max(1, args.rounds)):
        load0 = os.getloadavg()[0]
        s = serial(url, ids, names, cache)
        p = pooled(url, ids, names, cache, args.workers)
        rounds.append((s, p, load0, os.getloadavg()[0], same_models(url, s[0], p[0])))
        print(
            f"  round {k + 1}: serial {s[1]:.1f} s wall (CPU {s[2]:.1f} s), pool of {args.workers}: {p[1]:.1f} s wall "
            f"(CPU {p[2]:.1f} s) = {s[1] / p[1]:.2f}×; load (1 min) {load0:.2f} → {rounds[-1][3]:.2f}"
        )
    s, p, _, _, _ = sorted(rounds, key=lambda r: r[1][1])[len(rounds) // 2]
    print(f"{'recogniser':<22}{'serial wall':>12}{'serial CPU':>12}{'pool wall':>11}")
    for did in ids:
        for name in names:
            sw, sc, _ = s[0][(did, name)]
            print(f"{name + ' (' + kinds[did] + ')':<22}{sw:>10.2f} s{sc:>10.2f} s{p[0][(did, name)][0]:>9.2f} s")
    met = "met" if p[1] <= GOAL_S else "NOT met"
    print(
        f"median of {len(rounds)}: training stage serial {s[1]:.1f} s wall (CPU {s[2]:.1f} s); pool of {args.workers} "
        f"processes {p[1]:.1f} s wall (CPU {p[2]:.1f} s, the pool's processes included) = {s[1] / p[1]:.2f}× "
        f"(goal ≤ {GOAL_S:g} s wall: {met})"
    )
    here, pool = p[3], p[4]
    print(
        f"CPU of that pooled stage: this process {here:.1f} s (nets, baselines, the HMMs' coordination), the pool's "
        f"{args.workers} processes {pool:.1f} s (imports and EM restarts).  On {args.workers} idle cores it would "
        f"need at least max(CPU / {args.workers}, this process's CPU) = {max(p[2] / args.workers, here):.1f} s wall, "
        f"the serial stage at least its CPU, {s[2]:.1f} s (bounds, not measurements: on a loaded machine whose "
        "scheduler shares the CPU per session, the pool's processes share one session's CPU)"
    )
    bad = sorted({b for r in rounds for b in r[4]})
    n = len(ids) * len(names)
    print(
        f"same fitted models serial and pooled (every stored parameter bit for bit, and the metadata): "
        f"{'yes' if not bad else 'NO: ' + ', '.join(bad)} ({n} models × {len(rounds)} rounds)"
    )
    print(f"load average (1 min) before {rounds[0][2]:.2f}, after {rounds[-1][3]:.2f} on {os.cpu_count()} cores")
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
