"""`aclab calibrate`: the calibration table of a stored cohort (--cohort ID) or of a fresh in-memory one
(--subjects N --seed S --preset P): every row of backend/calibration.py with its value, a bootstrap
interval over subjects, the target and PASS/FAIL (--json: the same as JSON, with the settings)."""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from concurrent.futures import ProcessPoolExecutor

from backend.calibration import calibrate, format_calibrate
from backend.cohorts import CohortError, stored_trials
from backend.limits import workers_problem
from device.virtual.cohort import simulate_cohort
from device.virtual.params import DEFAULT_PRESET, PRESETS


def _fail(option: str, reason: str) -> int:
    print(f"aclab calibrate: --{option}: {reason}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    if args.bootstrap < 0:
        return _fail("bootstrap", "must be ≥ 0")
    settings = {"bootstrap": args.bootstrap}
    if args.cohort is not None:
        if args.preset is not None:
            return _fail("preset", "a stored cohort has its own preset (give --cohort or --preset, not both)")
        try:
            trials = stored_trials(args.settings.database_url, args.cohort)
            first = next(trials)
        except CohortError as exc:
            return _fail("cohort", exc.reason)
        except StopIteration:
            return _fail("cohort", f"cohort {args.cohort} has no trials")
        table = calibrate(itertools.chain([first], trials), bootstrap=args.bootstrap)
        settings["cohort"] = args.cohort
    else:
        preset = args.preset or DEFAULT_PRESET
        if preset not in PRESETS:
            return _fail("preset", f"must be one of {', '.join(PRESETS)}, got {preset!r}")
        if args.subjects < 1:
            return _fail("subjects", "must be at least 1")
        problem = workers_problem(args.workers)
        if problem:
            return _fail("workers", problem)
        with ProcessPoolExecutor(max_workers=args.workers) as ex:  # streamed: samples are not kept
            table = calibrate(
                (
                    (samples, meta)
                    for _, _, samples, meta in simulate_cohort(args.subjects, args.seed, executor=ex, population=preset)
                ),
                preset=preset,
                bootstrap=args.bootstrap,
            )
        settings.update(subjects=args.subjects, seed=args.seed, preset=preset, workers=args.workers)
    table["settings"] = settings
    if args.json:  # a committed table says what produced it (tests/unit/test_provenance.py)
        from backend.analysis.headline import git_revision

        table["revision"] = git_revision()
    print(json.dumps(table, indent=2) if args.json else format_calibrate(table))
    return 0
