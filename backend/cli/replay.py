"""`aclab replay`: a stored trial through a fitted model and an adaptation policy (backend/analysis/replay.py):
prints a summary per segment (first decision, lowest scale) and optionally writes the channels as CSV."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from backend.analysis.replay import replay_trial
from backend.analysis_error import AnalysisError
from backend.db.engine import Database

CSV_COLUMNS = ("t_sim", "segment", "score", "decision", "scale", "p")


def _hard(text: str) -> list[int]:
    try:
        return [int(h) for h in text.split(",") if h.strip()]
    except ValueError:
        raise AnalysisError("hard", f"comma-separated element indices, got {text!r}") from None


def policy_params(args: argparse.Namespace) -> dict:
    """The policy's keyword arguments from the options given (unset options keep the policy's defaults)."""
    params: dict = {"hard": _hard(args.hard)}
    allowed = {"none": (), "yield": ("floor", "ramp", "restore"), "modulate": ("floor",)}[args.policy]
    for name in ("floor", "ramp", "restore"):
        value = getattr(args, name)
        if value is None:
            continue
        if name not in allowed:
            raise AnalysisError(name, f"does not apply to the {args.policy} policy")
        params[name] = value
    return params


def write_csv(path: str, t: np.ndarray, channels: dict[str, np.ndarray]) -> None:
    cols = np.column_stack([t] + [channels[c] for c in CSV_COLUMNS[1:]])
    header = "t_sim [s],segment [1],score [1],decision [1],scale [1],p [1]"
    np.savetxt(path, cols, fmt="%.17g", delimiter=",", header=header, comments="")


def run(args: argparse.Namespace) -> int:
    db = Database(args.settings.database_url)
    db.upgrade()
    try:
        params = policy_params(args)
        out = replay_trial(
            db.store,
            args.trial,
            args.model,
            policy=args.policy,
            sp=args.sp,
            gamma=args.gamma,
            period=args.period,
            rule=args.rule,
            calibration=args.calibration,
            policy_params=params,
        )
    except AnalysisError as exc:
        print(f"aclab replay: --{exc.field}: {exc.reason}", file=sys.stderr)
        return 2
    if args.csv:
        write_csv(args.csv, out["t"], out["channels"])
    s = out["summary"]
    head = {
        k: out[k]
        for k in (
            "trial_id",
            "task_kind",
            "model",
            "calibration_subjects",
            "policy",
            "policy_params",
            "sp",
            "gamma",
            "period",
            "rule",
        )
    }
    if args.json:
        print(json.dumps({**head, "summary": s, "csv": args.csv}, indent=2))
        return 0
    print(
        f"trial {out['trial_id']} ({out['task_kind']}), model {out['model']['ref']} ({out['model']['classifier']}), "
        f"policy {out['policy']}, Γ = {out['gamma']:.6g} (Sp {out['sp']:g}), decisions every {out['period']} ms, "
        f"rule {out['rule']}"
    )
    cal = out.get("calibration_subjects")
    if cal is not None:
        print(f"Γ chosen on {len(cal)} subject(s) of the model's validation half, never the replayed trial's own")
    print(f"{s['n_segments']} segment(s), {s['n_decided']} with a decision; lowest scale {s['min_scale']:.3f}")
    for g in s["segments"]:
        first = "never" if g["first_decision"] is None else f"{1000 * g['first_decision']:.0f} ms"
        print(
            f"  segment {g['id']}: t = {g['t_start']:.3f} s, {g['n_samples']} samples, first decision {first}, "
            f"lowest scale {g['min_scale']:.3f}"
        )
    if args.csv:
        print(f"channels written to {args.csv}")
    return 0
