"""Render docs/calibration.md's calibration section from the committed outputs in this folder.

    .venv/bin/python docs/calibration/seeds.py > docs/calibration/seeds.json   # novice, seeds 1–5, pooled
    .venv/bin/python -m backend.cli calibrate --subjects 12 --seed 1 --preset novice --json > docs/calibration/novice.json
    (likewise expert.json, easy.json, learning.json with --subjects 4), then
    .venv/bin/python docs/calibration/render_readme.py          # rewrites docs/calibration.md between the markers
    .venv/bin/python docs/calibration/render_readme.py --check  # exit 1 if docs/calibration.md is out of date

The table gives every row for the default preset (novice) pooled over the cohorts of seeds.json (value, the
two-level interval over cohorts then subjects, the verdict on that interval, and the counts over the
cohorts), the seed-1 cohort alone (novice.json) and the value with its verdict for the other presets; then
the room the default tasks leave an accidental contact.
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


def _num(v: float | None, digits: int = 3) -> str:
    return "n/a" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _target(t: dict) -> str:
    if t["cmp"] == "±":
        return f"{t['value']:g} ± {t['tolerance']:.0%}"
    if t["cmp"] == "within":
        return f"within [{t['value'][0]:g}, {t['value'][1]:g}]"
    return f"{'≥' if t['cmp'] == '>=' else '≤'} {t['value']:g}"


def _verdict(v: str, bold: bool = True) -> str:
    return f"**{v}**" if bold and v != "PASS" else v


def _settings(cal: dict) -> str:
    s = cal.get("settings", {})
    return (
        f"`aclab calibrate --subjects {s.get('subjects')} --seed {s.get('seed')} --preset {cal.get('preset')} "
        f"--json` ({cal['bootstrap']['rounds']} bootstrap rounds over subjects, seed {cal['bootstrap']['seed']})"
    )


def _cohorts(c: dict) -> str:
    """'k/n (lo–hi); p · u · f': cohorts whose point value holds, the range of the values, and how many
    cohorts' own intervals pass, leave it undecided, fail."""
    span = f" ({_num(c['range'][0])}–{_num(c['range'][1])})" if c["range"][0] is not None else ""
    return f"{c['meets']}/{c['n']}{span}; {c['PASS']} · {c['undecided']} · {c['FAIL']}"


def _room(seeds: dict) -> list[str]:
    """The room lines: per task kind, the planned pushes and the stretches between two of them, pooled
    over the seeds' cohorts (medians and 90th percentiles of the per-seed figures' ranges)."""
    st = seeds["settings"]
    out = [
        "",
        f"Over cohort seeds {', '.join(map(str, st['seeds']))} ({st['subjects']} novice subjects each; "
        '`python docs/calibration/seeds.py`, header in docs/calibration/seeds.json): the column "cohorts" '
        "counts those whose value holds the target and those whose own interval passes, leaves the row "
        "undecided or fails. What the default tasks leave an accidental contact, from the "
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


def render(cals: dict, seeds: dict) -> str:
    pooled, one = seeds["pooled"], cals["novice"]
    st = seeds["settings"]
    others = [p for p in PRESETS[1:] if p in cals]
    names = "/".join(map(str, st["seeds"]))
    head = [
        "figure",
        "task",
        "target",
        f"novice, seeds {names} pooled [95 % interval]",
        "result",
        "cohorts: holds (range); own intervals PASS · undecided · FAIL",
        "novice, seed 1 alone [95 % interval]",
    ] + others
    lines = [
        f"Produced by `python docs/calibration/seeds.py --seeds {','.join(map(str, st['seeds']))} --subjects "
        f"{st['subjects']} --preset {st['preset']}` (the pooled interval: {st['bootstrap']['rounds']} two-level "
        f"bootstrap rounds, {st['bootstrap']['over']}, seed {st['bootstrap']['seed']}; each cohort's own: "
        f"{st['cohort_bootstrap']['rounds']} rounds over its subjects); seed 1 alone: {_settings(one)}"
        + "".join(f"; {p}: {_settings(cals[p])}" for p in others)
        + ". A result looks at the interval: PASS when it lies inside the target, **FAIL** when it lies "
        "wholly outside, **undecided** when it straddles a bound.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + " --- |" * len(head),
    ]
    for key, desc in ROWS:
        for kind in ("path", "target"):
            r, o = pooled["kinds"][kind][key], one["kinds"][kind][key]
            cells = [
                desc,
                KIND[kind],
                _target(r["target"]),
                f"{_num(r['value'])} [{_num(r['lo'])}, {_num(r['hi'])}]",
                _verdict(r["verdict"]),
                _cohorts(r["cohorts"]),
                f"{_num(o['value'])} [{_num(o['lo'])}, {_num(o['hi'])}] {_verdict(o['verdict'], False)}",
            ]
            for p in others:
                c = cals[p]["kinds"][kind][key]
                cells.append(f"{_num(c['value'])} {c['verdict']}")
            lines.append("| " + " | ".join(cells) + " |")
    sp = [pooled["speed"], one["speed"]] + [cals[p]["speed"] for p in others]
    lines.append(
        "| cohort speed, × real time per core (CPU time of the trials) | both | "
        f"≥ {sp[0]['target']:g} | {_num(sp[0]['x_real_time_per_core'], 1)}{_load(sp[0])} | "
        f"{_verdict(sp[0]['verdict'])} | n/a | "
        + " | ".join(f"{_num(s['x_real_time_per_core'], 1)}{_load(s)} {s['verdict']}" for s in sp[1:])
        + " |"
    )
    counts = "; ".join(
        f"{KIND[k]} {t['n_intentional']} intentional / {t['n_unintentional']} unintentional"
        for k, t in pooled["kinds"].items()
    )
    lines += ["", f"Segments (novice, the {len(st['seeds'])} cohorts of {st['subjects']} subjects): {counts}."]
    return "\n".join(lines + _misses(pooled) + _room(seeds))


def _misses(pooled: dict) -> list[str]:
    """The novice rows whose pooled interval does not pass, with their measurement."""
    out = ["", "Novice rows not passed (pooled interval; the text below says why):"]
    for key, desc in ROWS:
        for kind in ("path", "target"):
            r = pooled["kinds"][kind][key]
            if r["verdict"] != "PASS":
                c = r["cohorts"]
                out.append(
                    f"- {desc}, {KIND[kind]}: {_num(r['value'])} [{_num(r['lo'])}, {_num(r['hi'])}] against "
                    f"{_target(r['target'])}: {r['verdict']}; the value holds in {c['meets']} of {c['n']} cohorts."
                )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only check that docs/calibration.md is up to date")
    args = ap.parse_args(argv)
    cals = {p: json.loads((HERE / f"{p}.json").read_text()) for p in PRESETS if (HERE / f"{p}.json").exists()}
    seeds = json.loads((HERE / "seeds.json").read_text())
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
