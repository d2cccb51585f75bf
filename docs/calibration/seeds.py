"""The novice calibration over several cohort seeds, and the room the default tasks leave an accidental contact.

    .venv/bin/python docs/calibration/seeds.py [--seeds 1,2,3,4,5] [--subjects 12] [--preset novice]
                                               [--bootstrap 1000] [--workers 2] > docs/calibration/seeds.json

One 12-subject novice cohort per seed on the default protocol.  backend/calibration_pool.py
`calibrate_cohorts` gives every row on all the cohorts' segments with a 95 % two-level bootstrap interval
(cohorts, then subjects; --bootstrap rounds) and its verdict on that interval, and each cohort's own table
exactly as `aclab calibrate --seed S` gives it (interval over its subjects, 200 rounds, seed 0), with the
counts of cohorts in which each row holds, passes, fails or is undecided.  Per cohort also `intent_room`
of its recorded intent channels per task kind (how long the planned pushes last, how long the stretches
between two pushes are, and the duration AUC of pushes against those gaps) and where APP comes from
(`app_parts`: the intentional segments shorter than 0.5 s — probes, bounces before a push, aborted starts —
apart from the rest, and APP over the automatic labels instead of the truth, as the thesis computed it from
its labelled segments).  The JSON records the command, time, git revision, load and settings;
render_readme.py puts it into docs/calibration.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT))

from backend.calibration import BOOTSTRAP, BOOTSTRAP_SEED, cohort_tables, intent_room  # noqa: E402
from backend.calibration_pool import calibrate_cohorts  # noqa: E402
from bench.header import header  # noqa: E402
from device.recorder import COL  # noqa: E402
from device.virtual.cohort import simulate_cohort  # noqa: E402
from models.labels import labelled_segments  # noqa: E402
from models.segments import penetration_peaks  # noqa: E402

SHORT = 0.5  # s: an intentional segment shorter than this is a probe, a bounce or an aborted start


def app_parts(segs: list) -> dict:
    """APP (mm) of the truth-intentional segments ≥ SHORT and < SHORT, their counts, and APP by label."""
    short = [s for s in segs if s.truth == 1 and s.n < SHORT * 1000]
    long_ = [s for s in segs if s.truth == 1 and s.n >= SHORT * 1000]
    return {
        "app_long_mm": penetration_peaks(long_, use_truth=True)[0] * 1e3,
        "app_short_mm": penetration_peaks(short, use_truth=True)[0] * 1e3,
        "n_long": len(long_),
        "n_short": len(short),
        "app_by_label_mm": penetration_peaks(segs)[0] * 1e3,
    }


def one_seed(seed: int, subjects: int, ex, preset: str = "novice") -> tuple[dict, dict]:
    """One cohort: its segment tables (backend/calibration.py `cohort_tables`) and {"room": {kind:
    intent_room}, "app": {kind: app_parts}}."""
    intents: dict[str, list] = {}
    segs: dict[str, list] = {}

    def trials():
        for _, _, samples, meta in simulate_cohort(subjects, seed, executor=ex, population=preset):
            intents.setdefault(meta["task_kind"], []).append(samples[:, COL["intent"]].copy())
            segs.setdefault(meta["task_kind"], []).extend(labelled_segments(samples, meta))
            yield samples, meta

    tables = cohort_tables(trials(), preset=preset)
    extra = {"room": {k: intent_room(v) for k, v in intents.items()}, "app": {k: app_parts(v) for k, v in segs.items()}}
    return tables, extra


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3,4,5")
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--preset", default="novice")
    ap.add_argument("--bootstrap", type=int, default=1000, help="two-level rounds of the pooled intervals")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    seeds = [int(s) for s in a.seeds.split(",")]
    head = header()  # before the runs: the revision and load they start from
    cohorts, extras = {}, {}
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        for seed in seeds:
            cohorts[str(seed)], extras[str(seed)] = one_seed(seed, a.subjects, ex, a.preset)
            print(f"seed {seed} simulated", file=sys.stderr, flush=True)
    pooled = calibrate_cohorts(cohorts, bootstrap=a.bootstrap, seed=BOOTSTRAP_SEED, cohort_bootstrap=BOOTSTRAP)
    out = {
        "header": head,
        "settings": {
            "preset": a.preset,
            "subjects": a.subjects,
            "seeds": seeds,
            "protocol": "default",
            "bootstrap": pooled["bootstrap"],
            "cohort_bootstrap": {"rounds": BOOTSTRAP, "seed": BOOTSTRAP_SEED, "over": "subjects"},
        },
        "pooled": {"kinds": pooled["kinds"], "speed": pooled["speed"]},
        "seeds": {k: {**pooled["cohorts"][k], **extras[k]} for k in cohorts},
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
