"""Which human mechanism moves which calibration row: the novice preset with one mechanism at a time set to
the `easy` preset's value (off), each cohort drawn from the same seeds (the draws are paired: a field set
to its easy value still consumes its random number, so every other parameter of every subject is the same).

    .venv/bin/python docs/calibration/ablation.py [--subjects 12] [--seed 1] [--workers 2] > docs/calibration/ablation.md

The last rows put back earlier settings of the novice preset (FORMER), to show what changing them moved.
Prints a Markdown page: the command, time, git revision and load, then one row per variant with the
calibration figures that decide the novice table (values on the whole cohort; `aclab calibrate` gives the
intervals).  Rows are computed by backend/calibration.py `calibrate`, exactly as `aclab calibrate` does.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT))

from backend.calibration import calibrate  # noqa: E402
from bench.header import header  # noqa: E402
from device.virtual.cohort import simulate_cohort  # noqa: E402
from device.virtual.params import EASY, NOVICE, Population  # noqa: E402

# mechanism → the Population fields it owns (docs/method.md, device/virtual/*_mechanisms.py)
MECHANISMS = {
    "leaning on a helpful wall": ("lean_prob", "lean_time"),
    "drift while holding": ("hold_drift_prob", "hold_drift_speed"),
    "momentum hits": ("momentum",),
    "probing touch": ("probe_prob",),
    "pauses in a push": ("pause_prob", "pause_time"),
    "aborted push": ("abort_prob",),
    "slow build-up": ("push_build",),
    "corner cutting": ("corner_preview",),
    "overshoot after a detour": ("detour_overshoot",),
    "per-event reaction times (spread, slower reflexes)": ("event_spread", "reflex_time", "contact_reaction"),
    # not a mechanism: the novice person (slower corrections, forces, wander, overshoot, caution)
    "the novice person model (easy's person, every mechanism on)": (
        "correction_tau",
        "wall_push_force",
        "path_push_force",
        "drift_sigma",
        "drift_tau",
        "overshoot",
        "wall_caution",
    ),
}
# (task kind, row key, column title, format)
COLUMNS = [
    ("target", "APP_mm", "target APP mm", "{:.3f}"),
    ("path", "unint_in_contact_1s", "path unint. at 1 s", "{:.3f}"),
    ("target", "unint_in_contact_1s", "target unint. at 1 s", "{:.3f}"),
    ("path", "duration_auc", "path duration AUC", "{:.3f}"),
    ("target", "duration_auc", "target duration AUC", "{:.3f}"),
    ("path", "force_auc_100ms", "path force AUC 100 ms", "{:.3f}"),
    ("target", "force_auc_100ms", "target force AUC 100 ms", "{:.3f}"),
    ("path", "labeller_kappa", "path labeller κ", "{:.3f}"),
    ("path", "best_auc_1s", "path best AUC 1 s", "{:.3f}"),
    ("target", "best_auc_1s", "target best AUC 1 s", "{:.3f}"),
]


# earlier novice settings, beside the ablation: what a change of the preset moved (docs/calibration.md)
FORMER = {
    "with the former momentum hits (0.2–0.7 of the reflex, population version 2)": {"momentum": (0.2, 0.7)},
}


def variants() -> list[tuple[str, Population]]:
    """[(label, population)]: novice, novice with each mechanism's fields at their easy values, then novice
    with each FORMER setting."""
    out = [("novice (every mechanism on)", NOVICE)]
    for name, fields in MECHANISMS.items():
        out.append((f"without {name}", replace(NOVICE, **{f: getattr(EASY, f) for f in fields})))
    out += [(name, replace(NOVICE, **values)) for name, values in FORMER.items()]
    return out


def row(table: dict) -> list[str]:
    cells = []
    for kind, key, _title, fmt in COLUMNS:
        r = table["kinds"][kind][key]
        cells.append(fmt.format(r["value"]) + ("" if r["meets"] else " ✗"))
    return cells


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    print("# Calibration ablation: one human mechanism off at a time (novice preset)\n")
    print(f"`{header()}`\n")
    print(
        f"Settings: {a.subjects} subjects, cohort seed {a.seed}, the default protocol; values on the whole cohort "
        "(no bootstrap); ✗ = the value lies outside the row's target (targets as in docs/calibration.md's table; "
        "one cohort's point value, not a verdict).\n"
    )
    print("| variant | " + " | ".join(c[2] for c in COLUMNS) + " |")
    print("| --- | " + " | ".join("---" for _ in COLUMNS) + " |")
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        for label, pop in variants():
            cohort = simulate_cohort(a.subjects, a.seed, executor=ex, population=pop)
            table = calibrate(((s, m) for _, _, s, m in cohort), preset="novice", bootstrap=0)
            print(f"| {label} | " + " | ".join(row(table)) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
