"""`aclab simulate`: run a virtual cohort through the servo loop and store its trials (progress bar)."""

from __future__ import annotations

import argparse
import sys
from contextlib import nullcontext

from tqdm import tqdm

from backend.cohorts import CohortError, run_cohort
from backend.db.engine import Database
from backend.engine import DaskEngineError, dask_executor
from backend.interrupts import interrupt_on_signals
from backend.limits import MAX_COHORT_SUBJECTS, workers_problem
from device.virtual.params import PRESETS


def _notes(exc: BaseException) -> str:
    """The notes run_cohort adds to an error (which cohort it marked, and how)."""
    return "".join(f"; {n}" for n in getattr(exc, "__notes__", []))


def run(args: argparse.Namespace) -> int:
    for name, ok, reason in (
        ("workers", workers_problem(args.workers) is None or bool(args.scheduler), workers_problem(args.workers)),
        ("subjects", 1 <= args.subjects <= MAX_COHORT_SUBJECTS, f"must be an integer from 1 to {MAX_COHORT_SUBJECTS}"),
        ("seed", args.seed >= 0, "must be a non-negative integer"),
        ("preset", args.preset in PRESETS, f"must be one of {', '.join(PRESETS)}, got {args.preset!r}"),
        ("worker-timeout", 0 < args.worker_timeout <= 86400, "must be a number of seconds in (0, 86400]"),
    ):
        if not ok:
            print(f"aclab simulate: --{name}: {reason}", file=sys.stderr)
            return 2
    settings = args.settings
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    Database(settings.database_url).startup()
    bar = tqdm(total=1.0, unit="cohort", bar_format="{l_bar}{bar}| {postfix} [{elapsed}<{remaining}]")

    def progress(fraction: float, message: str) -> None:
        bar.n = fraction
        bar.set_postfix_str(message)
        bar.refresh()

    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://", "inproc://")):
        print("aclab simulate: --scheduler: must be a Dask scheduler address like tcp://HOST:PORT", file=sys.stderr)
        return 2
    engine = (
        dask_executor(args.scheduler, args.workers, args.worker_timeout)
        if (args.scheduler or args.dask)
        else nullcontext(None)
    )
    interrupt_on_signals()  # a `kill` ends it like Ctrl-C, never mid-write: the cohort is marked interrupted
    try:
        with engine as executor:
            out = run_cohort(
                settings.database_url,
                args.subjects,
                args.seed,
                args.protocol,
                workers=args.workers,
                executor=executor,
                progress=progress,
                preset=args.preset,
                max_trial_s=settings.max_trial_s,
            )
    except OSError as exc:  # the scheduler cannot be reached
        bar.close()
        print(f"aclab simulate: --scheduler: {exc}", file=sys.stderr)
        return 2
    except DaskEngineError as exc:  # no worker left, or workers that differ from this process
        bar.close()
        print(f"aclab simulate: --scheduler: {exc}{_notes(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        bar.close()
        print(f"aclab simulate: interrupted{_notes(exc)}", file=sys.stderr)
        return 130
    except CohortError as exc:
        bar.close()
        print(
            f"aclab simulate: --{'subjects' if exc.field == 'subjects' else exc.field.split('_')[0]}: {exc.reason}",
            file=sys.stderr,
        )
        return 2
    bar.close()
    print(
        f"cohort {out['cohort_id']}: {out['trials']} trials of {out['subjects']} virtual subjects "
        f"(seed {out['seed']}, protocol {out['protocol_id']}, preset {out['preset']})"
    )
    return 0
