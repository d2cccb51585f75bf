"""`aclab calibrate`: the calibration table of a stored cohort (--cohort ID) or of a fresh in-memory one
(--subjects N --seed S): APP/ATP of intentional segments against the thesis, counts per class, and the
single-threshold baseline on the current force at 100 ms."""
from __future__ import annotations

import argparse
import itertools
import json
import sys
from concurrent.futures import ProcessPoolExecutor

from backend.cohorts import CohortError, calibration, format_calibration, stored_trials
from device.virtual.cohort import simulate_cohort


def run(args: argparse.Namespace) -> int:
    if args.cohort is not None:
        try:
            trials = stored_trials(args.settings.database_url, args.cohort)
            first = next(trials)
        except CohortError as exc:
            print(f"aclab calibrate: --cohort: {exc.reason}", file=sys.stderr)
            return 2
        except StopIteration:
            print(f"aclab calibrate: --cohort: cohort {args.cohort} has no trials", file=sys.stderr)
            return 2
        table = calibration(itertools.chain([first], trials))
    else:
        if args.subjects < 1:
            print("aclab calibrate: --subjects: must be at least 1", file=sys.stderr)
            return 2
        with ProcessPoolExecutor(max_workers=max(1, args.workers)) as ex:   # streamed: samples are not kept
            table = calibration((samples, meta) for _, _, samples, meta in
                                simulate_cohort(args.subjects, args.seed, executor=ex))
    print(json.dumps(table, indent=2) if args.json else format_calibration(table))
    return 0
