"""headline.json: the reproducible headline of an analysis with repeats (issue "trustworthy answers").

It records every seed (cohort, split, initialisation, bootstrap), the command, the convention, and per task
kind and split method: every figure as mean with the 95 % interval over repeats, the paired comparisons,
baseline flags and findings over repeats, and the cluster-bootstrap intervals of the first split.  The
labeller agreement (and, from bench/bench_chain.py, the calibration table) go in too, so docs/results.md renders
every table from this one committed file (bench/render_readme.py).
"""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path

from backend.analysis.repeats import clean

FIGURES = ("tmin", "latency", "false_alarm", "auc", "auc_gain")


def _section(agg: dict) -> dict:
    from models.evaluation.compare import baseline_flags, findings, paired_comparisons
    from models.evaluation.thesis import ROC_TIMES, SP_LEVELS

    names = agg.get("names", [])
    rows = agg.get("rows", [])
    out = {
        "n_repeats": agg.get("n_repeats", 0),
        "seeds": agg.get("seeds", []),
        "skipped": agg.get("skipped", []),
        "sizes": agg.get("sizes", []),
        "names": names,
        "figures": [r for r in rows if r["figure"] in FIGURES],
        "comparisons": paired_comparisons(rows, names, SP_LEVELS, ROC_TIMES),
        "flags": baseline_flags(rows, names),
        "findings": findings(rows, names),
    }
    boot = agg.get("bootstrap")
    if boot:
        b = boot["rows"]
        out["bootstrap"] = {
            "B": boot["B"],
            "seed": boot["seed"],
            "split_seed": 0,
            "clusters": "subjects",
            "figures": [r for r in b if r["figure"] in FIGURES],
            "comparisons": paired_comparisons(b, names, SP_LEVELS, ROC_TIMES),
            "flags": baseline_flags(b, names),
            "findings": findings(b, names),
        }
    return out


def build_headline(
    rep: dict,
    cache: dict,
    dataset_ids: Sequence[int],
    *,
    seed: int,
    mode: str,
    repeats: int,
    methods: Sequence[str],
    n_boot: int,
    boot_seed: int,
    command: str = "",
    cohort: dict | None = None,
    timings: dict | None = None,
) -> dict:
    from models.labels import agreement

    labeller = {}
    for did in dataset_ids:
        if did in cache:
            info, train, validation = cache[did]
            labeller[info["kind"]] = agreement(train + validation)
    return clean(
        {
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "command": command,
            "convention": "trigger",
            "seeds": {
                "cohort": cohort,
                "split": list(range(repeats)),
                "init": list(range(repeats)),
                "report split seed": seed,
                "bootstrap": {"B": n_boot, "seed": boot_seed, "split seed": 0},
            },
            "settings": {
                "methods": list(methods),
                "nets mode of the report's split": mode,
                "interval over repeats": "95 % t-interval of the mean",
                "t_min never reached": "censored one grid step past the last time (shown as > t_max)",
            },
            "machine": {"cpus": os.cpu_count(), "load": list(os.getloadavg()), "python": platform.python_version()},
            "timings": timings or {},
            "labeller": labeller,
            "results": {kind: {m: _section(agg) for m, agg in by.items()} for kind, by in rep["by"].items()},
            "runs": rep["runs"],
        }
    )


def write_headline(path: Path, rep: dict, cache: dict, dataset_ids: Sequence[int], **kw) -> Path:
    path = Path(path)
    path.write_text(
        json.dumps(build_headline(rep, cache, dataset_ids, **kw), indent=1, allow_nan=False) + "\n", encoding="utf-8"
    )
    return path
