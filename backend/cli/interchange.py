"""`aclab export`, `aclab import` (study folders of Parquet trial files) and `aclab import-recording` (a
rig's ROS bag, XDF or CSV recording) — docs/interchange.md."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from backend.db.engine import Database
from backend.interchange.export import export_study
from backend.interchange.importer import import_path
from backend.interchange.limits import ImportLimits
from backend.interchange.rigs.mapping import RigMapping
from backend.interchange.rigs.store import format_of
from backend.interchange.trial_file import InterchangeError


def export(args: argparse.Namespace) -> int:
    settings = args.settings
    Database(settings.database_url).upgrade()
    ids = [int(x) for x in args.trials.split(",") if x.strip()] if args.trials else None
    try:
        manifest = export_study(
            settings.database_url, Path(args.out), protocol=args.protocol, cohort=args.cohort, trial_ids=ids
        )
    except InterchangeError as exc:
        print(f"aclab export: {exc}", file=sys.stderr)
        return 2
    print(
        f"exported {manifest['n_trials']} trials to {args.out} (manifest.json: {len(manifest['files'])} files "
        f"with sha256)"
    )
    return 0


def import_(args: argparse.Namespace) -> int:
    settings = args.settings
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    Database(settings.database_url).upgrade()
    t0 = time.perf_counter()
    try:
        out = import_path(settings.database_url, Path(args.path), limits=ImportLimits.from_settings(settings))
    except InterchangeError as exc:
        print(f"aclab import: {exc}", file=sys.stderr)
        return 2
    dt = time.perf_counter() - t0
    derived = ", ".join(out["derived"]) or "none"
    first = f"first id {out['trial_ids'][0]}; " if out["trial_ids"] else ""
    print(
        f"imported {out['trials']} trials ({out['samples']} samples, {dt:.1f} s) as source 'imported'; "
        f"{first}channels derived: {derived}"
    )
    for w in out["warnings"]:
        print(f"warning: {w}", file=sys.stderr)
    if out["skipped"]:
        print(f"skipped {len(out['skipped'])} file(s) whose samples are already stored (nothing duplicated):")
        for s in out["skipped"]:
            print(f"  {s['file']}: {s['reason']}")
    return 0


def _mapping(args: argparse.Namespace):
    fmt = args.format or format_of(args.path) or ("bag" if Path(args.path).is_dir() else None)
    doc: dict = {"format": fmt}
    for item in args.map:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--map {item!r}: expected KEY=VALUE")
        field = RigMapping.model_fields.get(key)
        if field is None:
            raise ValueError(f"--map {key}: not a mapping field ({', '.join(RigMapping.model_fields)})")
        listy = "list" in str(field.annotation)
        doc[key] = [float(v) if key == "offset_m" else v for v in value.split(",")] if listy else value
    return RigMapping.model_validate(doc)


def import_recording(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from backend.interchange.rigs.store import import_recording as run

    settings = args.settings
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    Database(settings.database_url).upgrade()
    try:
        mapping = _mapping(args)
        out = run(
            settings.database_url, Path(args.path), args.path, mapping, task_id=args.task,
            subject_code=args.subject, limits=ImportLimits.from_settings(settings),
        )  # fmt: skip
    except ValidationError as exc:
        err = exc.errors()[0]
        print(f"aclab import-recording: mapping {'.'.join(map(str, err['loc']))}: {err['msg']}", file=sys.stderr)
        return 2
    except (InterchangeError, ValueError) as exc:
        print(f"aclab import-recording: {exc}", file=sys.stderr)
        return 2
    if out["skipped"] is not None:
        print(f"skipped: the same samples are already stored as trial {out['skipped']} (nothing duplicated)")
        return 0
    streams = "; ".join(
        f"{k}: {v['source']} ({v['samples']} at {v['rate_hz']:.0f} Hz)" for k, v in out["provenance"]["streams"].items()
    )
    print(f"imported trial {out['trial_id']} (source 'device', {out['samples']} samples at 1 kHz) from {streams}")
    print(f"channels derived from the task's geometry: {', '.join(out['derived'])}")
    return 0
