"""Where the training time of the default cohort goes: CPU per recogniser on one dataset, and a cProfile
summary of the HMM fit — with hmmlearn's own posterior normalisation (scipy.special.logsumexp per sequence,
what main did before issue 31) and with models/hmm_em.py's, in one run.

    .venv/bin/python bench/profile_training.py --data DIR [--kind path] [--top 14]

DIR holds the default cohort (bench/bench_training.py without --data simulates one; so does
`ACLAB_DATA_DIR=DIR aclab simulate`).  The dataset is built as `aclab analyse` builds it (random, seed 0).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402


def _table(prof: cProfile.Profile, key: str, top: int) -> str:
    out = io.StringIO()
    pstats.Stats(prof, stream=out).strip_dirs().sort_stats(key).print_stats(top)
    body = out.getvalue()
    return body[body.index("   ncalls") :].rstrip()


def _profile(fit, top: int) -> tuple[float, str]:
    """CPU seconds of `fit` under cProfile (timed by CPU, not wall: the load does not enter) and its tables."""
    prof = cProfile.Profile(time.process_time)
    c = time.process_time()
    prof.enable()
    fit()
    prof.disable()
    cpu = time.process_time() - c
    tables = f"by cumulative CPU:\n{_table(prof, 'cumulative', top)}\nby own CPU:\n{_table(prof, 'tottime', top)}"
    return cpu, tables


def main() -> int:
    from hmmlearn.hmm import GaussianHMM

    import models.hmm_em as hmm_em
    from backend.analysis.datasets import build_datasets, load_dataset
    from backend.analysis.progress import no_progress
    from backend.analysis.training import classifier_params
    from backend.db.engine import Store
    from models.registry import DEFAULT_CLASSIFIERS, create

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="data folder holding the default cohort")
    ap.add_argument("--kind", default="path", choices=("path", "target"))
    ap.add_argument("--top", type=int, default=14, help="functions listed per profile")
    args = ap.parse_args()
    print(header())
    url = f"sqlite:///{Path(args.data) / 'aclab.db'}"
    built = build_datasets(no_progress, Store(url), {}, "random", seed=0)
    did = next(d["id"] for d in built["datasets"] if d["kind"] == args.kind)
    _, train, _ = load_dataset(Store(url), did)
    print(f"{args.kind} dataset of the default cohort (random split, seed 0): {len(train)} training segments")
    for name in DEFAULT_CLASSIFIERS:  # CPU per recogniser, unprofiled
        model = create(name, **classifier_params(name, "whole", 0))
        c = time.process_time()
        model.fit(train)
        print(f"  {name:<14} fit: {time.process_time() - c:6.2f} s CPU")
    ours = hmm_em._GaussianHMM
    variants = (
        ("hmmlearn's own posterior normalisation (main before issue 31)", GaussianHMM),
        ("models/hmm_em.py", ours),
    )
    for label, cls in variants:  # side by side, unprofiled
        hmm_em._GaussianHMM = cls
        c = time.process_time()
        create("hmm", seed=0).fit(train)
        print(f"  hmm fit with {label}: {time.process_time() - c:6.2f} s CPU")
    for label, cls in variants:
        hmm_em._GaussianHMM = cls
        cpu, tables = _profile(lambda: create("hmm", seed=0).fit(train), args.top)
        print(f"\nHMM fit, {label}: {cpu:.2f} s CPU under cProfile; top {args.top} {tables}")
    hmm_em._GaussianHMM = ours
    print(f"\nload average {', '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
