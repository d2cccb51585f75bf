"""`aclab adaptive-study`: the adaptive-vs-fixed experiment with virtual subjects, offline
(models/adaptive_study.py, models/adaptive_figures.py): prints the comparison and writes the report section
(models/report/adaptive.py).  A bad option exits 2 naming it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from device.default_protocol import DEFAULT_PROTOCOL
from models import registry
from models.adaptive_figures import compare
from models.adaptive_study import run_adaptive_study
from models.evaluation.bootstrap import B_MAX, B_MIN
from models.evaluation.specs import make_classifier
from models.report.adaptive import write_report
from models.report.table import MM

# fields of the models' ValueErrors → the option that sets them
FLAGS = {"subjects": "--subjects", "train_subjects": "--train-subjects", "sp": "--sp", "policy": "--policy",
         "floor": "--floor", "ramp": "--ramp", "restore": "--restore", "specs": "--tasks", "preset": "--preset",
         "feature_set": "--model", "statistic": "--model"}  # fmt: skip


class OptionError(ValueError):
    def __init__(self, flag: str, reason: str):
        super().__init__(f"{flag}: {reason}")
        self.flag, self.reason = flag, reason


def _tasks(text: str) -> list:
    try:
        idx = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise OptionError("--tasks", f"comma-separated indices of the default protocol, got {text!r}") from None
    bad = [i for i in idx if not 0 <= i < len(DEFAULT_PROTOCOL)]
    if not idx or bad:
        raise OptionError("--tasks", f"indices in 0…{len(DEFAULT_PROTOCOL) - 1}, got {text!r}")
    return [DEFAULT_PROTOCOL[i] for i in idx]


def _check(args: argparse.Namespace) -> dict:
    if args.model.partition(":")[0] not in registry.names():  # a name, or name:variant ("pboost:device")
        raise OptionError("--model", f"one of {', '.join(registry.names())}, got {args.model!r}")
    try:
        make_classifier(args.model, 0)  # a bad variant is refused before any simulation
    except (TypeError, ValueError) as exc:
        raise OptionError("--model", str(exc)) from None
    if not B_MIN <= args.boot <= B_MAX:
        raise OptionError("--boot", f"must be a whole number from {B_MIN} to {B_MAX}, got {args.boot}")
    params = {k: getattr(args, k) for k in ("floor", "ramp", "restore") if getattr(args, k) is not None}
    if args.policy == "modulate" and set(params) - {"floor"}:
        raise OptionError("--ramp" if "ramp" in params else "--restore", "does not apply to the modulate policy")
    return params


def _line(name: str, f: dict) -> str:
    k = MM if f["unit"] == "m" else 1.0
    unit = "mm" if f["unit"] == "m" else f["unit"]

    def v(p: dict) -> str:
        return "—" if p["value"] is None else f"{k * p['value']:.3g}"

    d = f["difference"]
    ci = f" [{k * d['lo']:.3g}, {k * d['hi']:.3g}]" if d["lo"] is not None and d["hi"] is not None else ""
    return f"  {name:15} fixed {v(f['fixed']):>8}  adaptive {v(f['adaptive']):>8}  Δ {v(d)}{ci} {unit}"


def run(args: argparse.Namespace) -> int:
    settings = args.settings
    try:
        specs = _tasks(args.tasks)
        params = _check(args)
        study = run_adaptive_study(
            args.subjects,
            specs,
            model_name=args.model,
            policy=args.policy,
            sp=args.sp,
            seed=args.seed,
            n_train=args.train_subjects,
            population=args.preset,
            policy_params=params,
            max_trial_s=settings.max_trial_s,
        )
    except OptionError as exc:
        print(f"aclab adaptive-study: {exc.flag}: {exc.reason}", file=sys.stderr)
        return 2
    except ValueError as exc:
        field, _, reason = str(exc).partition(": ")
        print(f"aclab adaptive-study: {FLAGS.get(field, field)}: {reason or exc}", file=sys.stderr)
        return 2
    result = compare(study, args.boot, args.boot_seed)
    out = Path(args.out) if args.out else settings.data_dir / "adaptive" / f"seed{args.seed}"
    files = write_report(result, out)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"adaptive vs fixed: {args.subjects} subjects × {len(specs)} tasks, orders {result['orders']}")
    for name, f in result["figures"].items():
        print(_line(name, f))
    print(f"push lowered: {result['push_lowered']}; accidental within +{result['margin'] * MM:g} mm: "
          f"{result['accidental_within_margin']}")  # fmt: skip
    print(f"report: {files['html']}")
    return 0
