"""The novice calibration over several cohort seeds, and the room the default tasks leave an accidental contact.

    .venv/bin/python docs/calibration/seeds.py [--seeds 1,2,3,4,5] [--subjects 12] [--workers 2] > docs/calibration/seeds.json

One 12-subject novice cohort per seed on the default protocol, each through backend/calibration.py
`calibrate` exactly as `aclab calibrate` does (values on the whole cohort, no bootstrap: the seed-to-seed
spread is the interval here), `intent_room` of its recorded intent channels per task kind (how long the
planned pushes last, how long the stretches between two pushes are, and the duration AUC of pushes against
those gaps) and where APP comes from (`app_parts`: the intentional segments shorter than 0.5 s — probes,
bounces before a push, aborted starts — apart from the rest, and APP over the automatic labels instead of
the truth, as the thesis computed it from its labelled segments).  The JSON records the command, time,
git revision, load and settings; render_readme.py puts it into the README's calibration section.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT))

from backend.calibration import ROWS, calibrate, intent_room  # noqa: E402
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


def one_seed(seed: int, subjects: int, ex, preset: str = "novice") -> dict:
    """{"kinds": {kind: {row: {"value", "pass"}}}, "room": {kind: intent_room}, "app": {kind: app_parts}}."""
    intents: dict[str, list] = {}
    segs: dict[str, list] = {}

    def trials():
        for _, _, samples, meta in simulate_cohort(subjects, seed, executor=ex, population=preset):
            intents.setdefault(meta["task_kind"], []).append(samples[:, COL["intent"]].copy())
            segs.setdefault(meta["task_kind"], []).extend(labelled_segments(samples, meta))
            yield samples, meta

    table = calibrate(trials(), preset=preset, bootstrap=0)
    kinds = {
        kind: {key: {"value": tab[key]["value"], "pass": tab[key]["pass"]} for key, *_ in ROWS}
        for kind, tab in table["kinds"].items()
    }
    return {
        "kinds": kinds,
        "room": {k: intent_room(v) for k, v in intents.items()},
        "app": {k: app_parts(v) for k, v in segs.items()},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3,4,5")
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    seeds = [int(s) for s in a.seeds.split(",")]
    out = {
        "header": header(),
        "settings": {"preset": "novice", "subjects": a.subjects, "seeds": seeds, "protocol": "default", "bootstrap": 0},
        "seeds": {},
    }
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        for seed in seeds:
            out["seeds"][str(seed)] = one_seed(seed, a.subjects, ex)
            print(f"seed {seed} done", file=sys.stderr, flush=True)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
