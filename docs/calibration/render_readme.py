"""Render docs/calibration.md's calibration section from the committed `aclab calibrate --json` outputs in this folder.

    .venv/bin/python -m backend.cli calibrate --subjects 12 --seed 1 --preset novice --json > docs/calibration/novice.json
    (likewise expert.json, easy.json, learning.json with --subjects 4), then
    .venv/bin/python docs/calibration/render_readme.py          # rewrites docs/calibration.md between the markers
    .venv/bin/python docs/calibration/render_readme.py --check  # exit 1 if docs/calibration.md is out of date

The table has every row for the default preset (novice) and the value with its PASS/FAIL for the others;
with seeds.json (docs/calibration/seeds.py) also how many novice cohorts of other seeds pass each row, and the
room the default tasks leave an accidental contact.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
TARGET = HERE.parent / "calibration.md"  # docs/calibration.md
BEGIN, END = "<!-- calibration:begin (docs/calibration/render_readme.py) -->", "<!-- calibration:end -->"
PRESETS = ("novice", "expert", "easy", "learning")
ROWS = [
    ("APP_mm", "APP mm (intentional)"),
    ("ATP_s", "ATP s (intentional)"),
    ("unint_in_contact_0.5s", "unintentional still in contact at 0.5 s"),
    ("unint_in_contact_1s", "unintentional still in contact at 1 s"),
    ("force_auc_100ms", "force AUC at 100 ms (among contacts still in contact)"),
    ("duration_auc", "total-duration AUC"),
    ("labeller_agreement", "labeller vs truth: agreement"),
    ("labeller_kappa", "labeller vs truth: κ"),
    ("best_auc_1s", "best simple score AUC at 1 s (active convention)"),
]
KIND = {"path": "path-following", "target": "target-reaching"}
WHY_SHORT = {"path": "", "target": ": probes, bounces off the wall before a push, aborted starts"}


def _load(speed: dict) -> str:
    """' (load L)': the 1-minute load average when the cohort ran (outputs from before it was recorded: none)."""
    load = speed.get("load")
    return f" (load {load[0]:g})" if load else ""


def _num(v: float, digits: int = 3) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _target(t: dict) -> str:
    if t["cmp"] == "±":
        return f"{t['value']:g} ± {t['tolerance']:.0%}"
    return f"{'≥' if t['cmp'] == '>=' else '≤'} {t['value']:g}"


def _settings(cal: dict) -> str:
    s = cal.get("settings", {})
    return (
        f"`aclab calibrate --subjects {s.get('subjects')} --seed {s.get('seed')} --preset {cal.get('preset')} "
        f"--json` ({cal['bootstrap']['rounds']} bootstrap rounds over subjects, seed {cal['bootstrap']['seed']})"
    )


def _over_seeds(seeds: dict, kind: str, key: str) -> str:
    """'k/n (lo–hi)': how many seeds' cohorts pass the row, and the range of its values."""
    rows = [s["kinds"][kind][key] for s in seeds["seeds"].values()]
    vals = [r["value"] for r in rows if r["value"] is not None and math.isfinite(r["value"])]
    span = f" ({_num(min(vals))}–{_num(max(vals))})" if vals else ""
    return f"{sum(r['pass'] for r in rows)}/{len(rows)}{span}"


def _room(seeds: dict) -> list[str]:
    """The room lines: per task kind, the planned pushes and the stretches between two of them, pooled
    over the seeds' cohorts (medians and 90th percentiles of the per-seed figures' ranges)."""
    st = seeds["settings"]
    out = [
        "",
        f"Over cohort seeds {', '.join(map(str, st['seeds']))} ({st['subjects']} novice subjects each; "
        "`python docs/calibration/seeds.py`, header in docs/calibration/seeds.json): the column above counts "
        "the cohorts that pass each row. What the default tasks leave an accidental contact, from the "
        "recorded intent (runs of +1: planned pushes; runs of −1 between two pushes: gaps):",
    ]
    for kind in ("path", "target"):
        rooms = [s["room"][kind] for s in seeds["seeds"].values()]

        def span(part: str, key: str, rooms: list = rooms) -> str:
            v = [r[part][key] for r in rooms]
            return f"{min(v):.2f}–{max(v):.2f}"

        auc = [r["push_vs_gap_duration_auc"] for r in rooms]
        out.append(
            f"- {KIND[kind]}: pushes last a median {span('push', 'median')} s; gaps a median "
            f"{span('gap', 'median')} s (90th percentile {span('gap', 'q90')} s; "
            f"{span('gap', 'share_ge_1s')} of them ≥ 1 s); if every gap were one whole accidental contact, "
            f"the duration AUC of pushes against gaps would be {min(auc):.3f}–{max(auc):.3f}."
        )
    for kind in ("path", "target"):
        parts = [s["app"][kind] for s in seeds["seeds"].values()]

        def rng(key: str, digits: int = 3, parts: list = parts) -> str:
            v = [p[key] for p in parts]
            return f"{min(v):.{digits}f}–{max(v):.{digits}f}"

        short = [p["n_short"] / max(p["n_short"] + p["n_long"], 1) for p in parts]
        out.append(
            f"- APP, {KIND[kind]}: {rng('app_long_mm')} mm over the intentional segments lasting ≥ 0.5 s; "
            f"the shorter ones ({min(short):.0%}–{max(short):.0%} of them{WHY_SHORT[kind]}) peak at "
            f"{rng('app_short_mm')} mm; over the automatic labels instead of the "
            f"truth (as the thesis computed it) APP is {rng('app_by_label_mm')} mm."
        )
    return out


def render(cals: dict, seeds: dict | None = None) -> str:
    main = cals["novice"]
    others = [p for p in PRESETS[1:] if p in cals]
    over = [f"novice, seeds {'/'.join(map(str, seeds['settings']['seeds']))}: passes (range)"] if seeds else []
    head = ["figure", "task", "novice (default) [95 % interval]", "target", "result"] + over + others
    lines = [
        f"Produced by {_settings(main)}" + "".join(f"; {p}: {_settings(cals[p])}" for p in others) + ".",
        "",
        "| " + " | ".join(head) + " |",
        "|" + " --- |" * len(head),
    ]
    for key, desc in ROWS:
        for kind in ("path", "target"):
            r = main["kinds"][kind][key]
            cells = [
                desc,
                KIND[kind],
                f"{_num(r['value'])} [{_num(r['lo'])}, {_num(r['hi'])}]",
                _target(r["target"]),
                "PASS" if r["pass"] else "**FAIL**",
            ]
            if seeds:
                cells.append(_over_seeds(seeds, kind, key))
            for p in others:
                o = cals[p]["kinds"][kind][key]
                cells.append(f"{_num(o['value'])} {'PASS' if o['pass'] else 'FAIL'}")
            lines.append("| " + " | ".join(cells) + " |")
    sp = [main["speed"]] + [cals[p]["speed"] for p in others]
    lines.append(
        "| cohort speed, × real time per core (CPU time of the trials) | both | "
        f"{_num(sp[0]['x_real_time_per_core'], 1)}{_load(sp[0])} | ≥ {sp[0]['target']:g} | "
        f"{'PASS' if sp[0]['pass'] else '**FAIL**'} | "
        + ("n/a | " if seeds else "")
        + " | ".join(
            f"{_num(s['x_real_time_per_core'], 1)}{_load(s)} {'PASS' if s['pass'] else 'FAIL'}" for s in sp[1:]
        )
        + " |"
    )
    counts = "; ".join(
        f"{KIND[k]} {t['n_intentional']} intentional / {t['n_unintentional']} unintentional"
        for k, t in main["kinds"].items()
    )
    lines += ["", f"Segments (novice): {counts}."]
    if seeds:
        lines += _room(seeds)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only check that docs/calibration.md is up to date")
    args = ap.parse_args(argv)
    cals = {p: json.loads((HERE / f"{p}.json").read_text()) for p in PRESETS if (HERE / f"{p}.json").exists()}
    seeds = json.loads((HERE / "seeds.json").read_text()) if (HERE / "seeds.json").exists() else None
    block = f"{BEGIN}\n{render(cals, seeds)}\n{END}"
    text = TARGET.read_text()
    i, j = text.index(BEGIN), text.index(END) + len(END)
    new = text[:i] + block + text[j:]
    if args.check:
        return 0 if new == text else 1
    TARGET.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
