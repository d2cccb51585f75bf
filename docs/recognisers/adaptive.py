"""The adaptive findings re-run with issue 27's recognisers beside the old ones, over the same seeds and settings as
docs/adaptive/findings.py (the study cohorts 41–45, 12 subjects, 24 training subjects, the 1-obstacle path and the
3-target task, yield policy): one `aclab adaptive-study` per (recogniser, Sp, seed), i.e. models/adaptive_study.py
`run_adaptive_study` and models/adaptive_figures.py `compare` (B = 1000, paired intervals over subjects).

    .venv/bin/python docs/recognisers/adaptive.py [--models pboost:force,baseline,hmm] [--seeds 41,42,43,44,45]
        [--sps 0.9] [--workers 2] > docs/recognisers/adaptive.json

The JSON keeps the command, time, git revision and load, and per study the Γ, the figures (adaptive, fixed,
difference with its interval) and the two verdicts; docs/recognisers/render.py renders it into
docs/recognisers.md.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402

TASKS = (5, 10)  # as docs/adaptive/findings.py
N_BOOT = 1000


def one(args: tuple) -> dict:
    from device.default_protocol import DEFAULT_PROTOCOL
    from models.adaptive_figures import compare
    from models.adaptive_study import run_adaptive_study

    model, sp, seed, n, n_train = args
    t0 = time.process_time()
    study = run_adaptive_study(
        n, [DEFAULT_PROTOCOL[i] for i in TASKS], model_name=model, policy="yield", sp=sp, seed=seed, n_train=n_train
    )
    res = compare(study, n_boot=N_BOOT, boot_seed=0)
    print(f"{model} Sp {sp} seed {seed}: {time.process_time() - t0:.0f} s CPU", file=sys.stderr, flush=True)
    return {"model": model, "sp": sp, "seed": seed, "gamma": study.settings["gamma"], "figures": res["figures"],
            "push_lowered": res["push_lowered"], "accidental_within_margin": res["accidental_within_margin"],
            "incomplete": res["incomplete"], "cpu_s": time.process_time() - t0}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser()
    words = lambda s: [x for x in s.split(",") if x]  # noqa: E731
    ap.add_argument("--models", type=words, default=["pboost:force", "baseline", "hmm"])
    ap.add_argument("--seeds", type=lambda s: [int(x) for x in words(s)], default=[41, 42, 43, 44, 45])
    ap.add_argument("--sps", type=lambda s: [float(x) for x in words(s)], default=[0.9])
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--train-subjects", type=int, default=24)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    head, t0 = header(), time.time()
    jobs = [(m, sp, s, a.subjects, a.train_subjects) for m in a.models for sp in a.sps for s in a.seeds]
    with ProcessPoolExecutor(a.workers, mp_context=mp.get_context("spawn")) as ex:
        studies = list(ex.map(one, jobs))
    doc = {"header": head, "command": " ".join(sys.argv), "load_end": list(os.getloadavg()), "wall_s": time.time() - t0,
           "settings": {"tasks": list(TASKS), "subjects": a.subjects, "train_subjects": a.train_subjects,
                        "seeds": a.seeds, "sps": a.sps, "policy": "yield", "boot": N_BOOT}, "studies": studies}  # fmt: skip
    json.dump(doc, sys.stdout, indent=1, allow_nan=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
