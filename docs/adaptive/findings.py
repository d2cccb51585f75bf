"""Which recogniser the adaptive constraint can be driven by, as continuous figures over cohorts: the
adaptive-vs-fixed experiment (models/adaptive_study.py, models/adaptive_figures.py, docs/method.md §9) for the
simplest rule (force now) and the learned recognisers, at several specificity levels, over several cohorts.

    .venv/bin/python docs/adaptive/findings.py [--subjects 12] [--train-subjects 24] [--seeds 41,42,43,44,45]
                                               [--sps 0.8,0.9,0.95,0.99] [--workers 2] > docs/adaptive/findings.json
    .venv/bin/python docs/adaptive/render.py    # findings.md and findings.svg from findings.json

Per (recogniser, seed) one training cohort (cohort seed + 7919: other people than the study's) is fitted
once and Γ taken on its validation half at every Sp level (models/adaptive_study.py `fit_recognisers`); per
(recogniser, Sp, seed) one study of the study cohort (`seed`), exactly what `aclab adaptive-study --model M
--sp SP --seed SEED` runs.  Each study gives the paired differences adaptive − fixed with 95 % intervals
over its subjects (`compare`, B = 1000); per (recogniser, Sp) the studies pool with a two-level bootstrap,
cohorts then subjects (`pooled_compare`, B = 1000).  The JSON keeps the command, time, git revision, load,
settings, Γ, every study's figures and its per-subject block figures.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402
from device.default_protocol import DEFAULT_PROTOCOL  # noqa: E402
from models.adaptive_figures import FIGURES, compare, pooled_compare, subject_figures  # noqa: E402
from models.adaptive_study import TRAIN_SEED_OFFSET, fit_recognisers, run_adaptive_study  # noqa: E402

TASKS = (5, 10)  # the 1-obstacle path and the 3-target task of the default protocol (the tests' pair)
MODELS = ("baseline", "stnn", "hmm")  # the simplest rule (force now) and the two learned recognisers
N_BOOT = 1000


def one(args: tuple) -> list[dict]:
    """One (recogniser, seed): fit once, then one study per Sp level → each study's figures."""
    model, seed, sps, n, n_train = args
    t0 = time.process_time()
    specs = [DEFAULT_PROTOCOL[i] for i in TASKS]
    fitted = fit_recognisers(specs, model, list(sps), seed, n_train)
    out = []
    for sp, recs in zip(sps, fitted):
        study = run_adaptive_study(n, specs, model_name=model, sp=sp, seed=seed, n_train=n_train, recognisers=recs)
        res = compare(study, n_boot=N_BOOT, boot_seed=0)
        per = subject_figures(study)
        out.append(
            {
                "model": model,
                "sp": sp,
                "seed": seed,
                "gamma": study.settings["gamma"],
                "validation_unintentional": study.settings["validation_unintentional"],
                "figures": res["figures"],
                "push_lowered": res["push_lowered"],
                "incomplete": res["incomplete"],
                "per_subject": {b: np.where(np.isnan(v), None, v).tolist() for b, v in per.items()},
            }
        )
    print(f"{model} seed {seed}: {time.process_time() - t0:.0f} s CPU", file=sys.stderr, flush=True)
    return out


def _array(rows: list) -> np.ndarray:
    return np.array([[np.nan if x is None else x for x in r] for r in rows], dtype=float).reshape(-1, len(FIGURES))


def pool(studies: list[dict], models: tuple, sps: list[float]) -> list[dict]:
    """Per (recogniser, Sp): the studies of every seed pooled (two-level bootstrap), with the seeds' count of
    push force lowered (interval below 0) and of accidental contacts deeper (interval above 0)."""
    out = []
    for model in models:
        for sp in sps:
            rows = [s for s in studies if (s["model"], s["sp"]) == (model, sp)]
            per = [{b: _array(r["per_subject"][b]) for b in ("fixed", "adaptive")} for r in rows]
            pooled = pooled_compare(per, n_boot=N_BOOT, boot_seed=0)
            d_pen = [r["figures"]["accidental_pen"]["difference"] for r in rows]
            out.append(
                {
                    "model": model,
                    "sp": sp,
                    "seeds": [r["seed"] for r in rows],
                    **pooled,
                    "push_lowered_in": sum(r["push_lowered"] for r in rows),
                    "deeper_in": sum(d["lo"] is not None and d["lo"] > 0.0 for d in d_pen),
                }
            )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--train-subjects", type=int, default=24)
    ap.add_argument("--seeds", default="41,42,43,44,45")
    ap.add_argument("--sps", default="0.8,0.9,0.95,0.99")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    seeds = [int(s) for s in a.seeds.split(",")]
    sps = [float(s) for s in a.sps.split(",")]
    models = tuple(a.models.split(","))
    head = header()  # before the runs: the revision and load they start from
    jobs = [(m, s, sps, a.subjects, a.train_subjects) for m in models for s in seeds]
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        studies = [r for rs in ex.map(one, jobs) for r in rs]
    out = {
        "header": head,
        "settings": {
            "subjects": a.subjects,
            "train_subjects": a.train_subjects,
            "seeds": seeds,
            "train_seeds": [s + TRAIN_SEED_OFFSET for s in seeds],
            "sps": sps,
            "models": list(models),
            "tasks": list(TASKS),
            "preset": "novice",
            "policy": "yield (floor 0.1, ramp and restore 0.1 s)",
            "bootstrap": {"B": N_BOOT, "seed": 0},
        },
        "studies": studies,
        "pooled": pool(studies, models, sps),
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
