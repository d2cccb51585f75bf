"""Which recogniser keeps the adaptive constraint safe: the adaptive-vs-fixed experiment (models/adaptive_study.py,
models/adaptive_figures.py, the figures of docs/method.md §9) for the simplest rule and the learned recognisers,
over several study seeds, with the yield policy's defaults.

    .venv/bin/python docs/adaptive/findings.py [--subjects 12] [--train-subjects 24] [--seeds 1,2,3]
                                               [--workers 2] > docs/adaptive/findings.md

Prints a Markdown page: the command, time, git revision and load, the settings, then one row per
(recogniser, Sp, seed) with the paired differences adaptive − fixed and their 95 % bootstrap intervals over
subjects (B = 1000, bootstrap seed 0), and the two verdicts: the mean intentional push force lowered (interval
below 0) and accidental contacts at most ACCIDENTAL_MARGIN deeper (upper bound ≤ 0.2 mm).  Every row is one
`aclab adaptive-study` run (the same functions), so any row can be reproduced with the command it names.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
sys.path.insert(0, str(ROOT))

from bench.header import header  # noqa: E402
from device.default_protocol import DEFAULT_PROTOCOL  # noqa: E402
from models.adaptive_figures import ACCIDENTAL_MARGIN, compare  # noqa: E402
from models.adaptive_study import run_adaptive_study  # noqa: E402

TASKS = (5, 10)  # the 1-obstacle path and the 3-target task of the default protocol (the tests' pair)
# (recogniser, Sp): the simplest rule (force now) and the two learned recognisers, at the default Sp and a strict one
CONFIGS = (("baseline", 0.9), ("baseline", 0.99), ("stnn", 0.9), ("stnn", 0.99), ("hmm", 0.9), ("hmm", 0.99))
N_BOOT = 1000


def one(args: tuple) -> dict:
    """One study: (model, sp, seed, subjects, train subjects) → the comparison's figures and verdicts."""
    model, sp, seed, n, n_train = args
    study = run_adaptive_study(
        n, [DEFAULT_PROTOCOL[i] for i in TASKS], model_name=model, policy="yield", sp=sp, seed=seed, n_train=n_train
    )
    out = compare(study, n_boot=N_BOOT, boot_seed=0)
    return {"model": model, "sp": sp, "seed": seed, **out}


def _d(fig: dict, k: float = 1.0, digits: int = 3) -> str:
    d = fig["difference"]
    if d["value"] is None:
        return "—"
    ci = f" [{k * d['lo']:.{digits}f}, {k * d['hi']:.{digits}f}]" if d["lo"] is not None else ""
    return f"{k * d['value']:+.{digits}f}{ci}"


def row(r: dict) -> str:
    """One Markdown table row of a study's comparison."""
    f = r["figures"]
    fy = f["false_yields"]["adaptive"]["value"]
    lat = f["latency"]["adaptive"]["value"]
    return (
        f"| {r['model']} | {r['sp']} | {r['seed']} | {_d(f['push_mean'])} | {_d(f['push_peak'])} | "
        f"{_d(f['accidental_pen'], 1e3)} | {fy:.3f} | {'—' if lat is None else f'{lat:.2f}'} | "
        f"{'yes' if r['push_lowered'] else '**no**'} | {'yes' if r['accidental_within_margin'] else '**no**'} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subjects", type=int, default=12)
    ap.add_argument("--train-subjects", type=int, default=24)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    jobs = [(m, sp, s, a.subjects, a.train_subjects) for m, sp in CONFIGS for s in seeds]
    head = header()  # before the runs: the revision and load they start from
    with ProcessPoolExecutor(max_workers=a.workers) as ex:
        results = list(ex.map(one, jobs))
    print(f"```\n{head}\n```\n")
    print(
        f"{a.subjects} study subjects (novice), {a.train_subjects} training subjects (a separate cohort, split by "
        f"subject into fit and validation halves; Γ in the trigger convention on the validation half), tasks "
        f"{', '.join(str(i) for i in TASKS)} of the default protocol, policy yield (floor 0.1, ramp and restore "
        f"0.1 s), B = {N_BOOT}; margin +{ACCIDENTAL_MARGIN * 1e3:.1f} mm. Each row: "
        f"`aclab adaptive-study --subjects {a.subjects} --train-subjects {a.train_subjects} --tasks "
        f"{','.join(str(i) for i in TASKS)} --model MODEL --sp SP --seed SEED`.\n"
    )
    print(
        "| recogniser | Sp | seed | Δ push mean N | Δ push peak N | Δ accidental pen mm | false yields / trial "
        "| latency s | push lowered | within margin |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in results:
        print(row(r))
    print()
    for m, sp in CONFIGS:
        rs = [r for r in results if (r["model"], r["sp"]) == (m, sp)]
        both = sum(r["push_lowered"] and r["accidental_within_margin"] for r in rs)
        print(f"- {m} at Sp {sp}: push lowered and within the margin in {both} of {len(rs)} seeds")


if __name__ == "__main__":
    main()
