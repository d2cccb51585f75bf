"""The calibration table over several cohorts (cohort seeds) of one preset.

Each row is computed on the segments of all the cohorts together, with a 95 % percentile interval of a
two-level bootstrap — the cohorts resampled with replacement, then the subjects of each drawn cohort with
replacement (`two_level_indices`) — so the interval carries the spread between cohorts as well as between
subjects.  The row's verdict is backend/calibration.py `verdict` on that interval (PASS: inside the target
band, FAIL: wholly outside, undecided: across a bound).  Beside it, every cohort's own table (its value,
its interval over its subjects and its verdict, exactly what `calibrate` gives for that cohort alone) and
the counts over the cohorts: in how many the row holds (point value inside the band) and how many cohorts'
own intervals pass, fail or leave it undecided.

The out-of-fold logistic-regression scores of the "best simple score" row stay those of each cohort (fitted
within a cohort, out-of-fold over its subjects).  The resampling is models/evaluation/two_level.py's.
"""

from __future__ import annotations

import math

import numpy as np

from backend.calibration import ROWS, kind_table, row_cells, rows_of, speed_row
from models.evaluation.two_level import members_from_ids, two_level_indices

VERDICTS = ("PASS", "undecided", "FAIL")


def pool_tables(tables: list[dict]) -> dict:
    """One segment table from several cohorts' (backend/calibration.py `segment_table` + "oof"): subjects
    renamed "c:subject" (c = the cohort's place in the list), a "cohort" array added."""
    keys = [k for k in tables[0] if k != "subject"]
    out = {k: np.concatenate([t[k] for t in tables]) for k in keys}
    out["subject"] = np.concatenate([np.array([f"{c}:{s}" for s in t["subject"]], dtype=object) for c, t in
                                     enumerate(tables)])  # fmt: skip
    out["cohort"] = np.concatenate([np.full(len(t["y"]), c) for c, t in enumerate(tables)])
    return out


def members_of(tab: dict) -> list[list[np.ndarray]]:
    """Segment indices per cohort, then per subject of that cohort, of a pooled table."""
    return members_from_ids(tab["cohort"], tab["subject"])


def _counts(per_cohort: list[dict], key: str) -> dict:
    cells = [t[key] for t in per_cohort]
    vals = [c["value"] for c in cells if c["value"] is not None and math.isfinite(c["value"])]
    return {
        "n": len(cells),
        "meets": sum(bool(c["meets"]) for c in cells),
        **{v: sum(c["verdict"] == v for c in cells) for v in VERDICTS},
        "range": [min(vals), max(vals)] if vals else [math.nan, math.nan],
    }


def calibrate_cohorts(cohorts: dict, bootstrap: int = 200, seed: int = 0, cohort_bootstrap: int = 200) -> dict:
    """The pooled calibration table of several cohorts.

    Parameters
    ----------
    cohorts : dict
        {name (e.g. the cohort seed as str): backend/calibration.py `cohort_tables` output}, at least one.
    bootstrap : int, optional
        Two-level bootstrap rounds of the pooled intervals; default 200.
    seed : int, optional
        Seed of every bootstrap (each cohort's own uses a fresh generator of this seed, as `calibrate` does).
    cohort_bootstrap : int, optional
        Rounds of each cohort's own interval over its subjects; default 200.

    Returns
    -------
    dict
        {"preset", "bootstrap", "kinds": {kind: {n_intentional, n_unintentional, n_subjects, n_cohorts,
        row: {value, lo, hi, target, band, meets, verdict, "cohorts": {n, meets, PASS, undecided, FAIL,
        range}}}}, "cohorts": {name: {"kinds", "speed"}}, "speed"}.
    """
    if not cohorts:
        raise ValueError("cohorts: at least one cohort")
    names = list(cohorts)
    own = {}
    for name in names:
        rng = np.random.default_rng(seed)  # as `calibrate` on this cohort alone
        ct = cohorts[name]
        own[name] = {
            "kinds": {k: kind_table(t, k, cohort_bootstrap, rng) for k, t in ct["tables"].items()},
            "speed": speed_row(ct["sim_s"], ct["cpu_s"]),
        }
    rng = np.random.default_rng(seed)
    kinds = {}
    for kind in cohorts[names[0]]["tables"]:
        tab = pool_tables([cohorts[n]["tables"][kind] for n in names])
        members = members_of(tab)
        value = rows_of(tab, np.arange(len(tab["y"])))
        boots = [rows_of(tab, two_level_indices(rng, members)) for _ in range(int(bootstrap))]
        cells = row_cells(kind, value, boots)
        per = [own[n]["kinds"][kind] for n in names]
        for key, *_ in ROWS:
            cells[key]["cohorts"] = _counts(per, key)
        kinds[kind] = {
            "n_intentional": int(tab["y"].sum()),
            "n_unintentional": int((~tab["y"]).sum()),
            "n_subjects": len(set(tab["subject"].tolist())),
            "n_cohorts": len(names),
            **cells,
        }
    return {
        "preset": cohorts[names[0]]["preset"],
        "bootstrap": {"rounds": int(bootstrap), "seed": int(seed), "over": "cohorts, then subjects"},
        "kinds": kinds,
        "cohorts": own,
        "speed": speed_row(sum(c["sim_s"] for c in cohorts.values()), sum(c["cpu_s"] for c in cohorts.values())),
    }
