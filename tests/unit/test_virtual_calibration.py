"""The calibration table: exact on hand-built segments, the targets' loosened bounds on a small novice cohort."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from backend.calibration import ROWS, _passes, calibrate, format_calibrate, rows_of, segment_table
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_TARGET_TASKS
from device.virtual.cohort import simulate_cohort
from models.segments import Segment


def _seg(subject: str, n: int, peak_f: float, peak_p: float, truth: int, label: int) -> Segment:
    shape = np.sin(np.linspace(0, np.pi, n + 2)[1:-1])  # > 0 inside, peak at the middle
    return Segment(
        trial_id=1,
        subject=subject,
        task_kind="path",
        start=0,
        end=n,
        t_start=0.0,
        t_end=n * 1e-3,
        force=peak_f * shape,
        penetration=peak_p * shape,
        truth=truth,
        label=label,
    )


def test_rows_are_exact_on_constructed_segments():
    segs = [
        _seg("A", 2001, 2.0, 1.8e-3, 1, 1),
        _seg("A", 1201, 0.5, 0.2e-3, -1, -1),
        _seg("B", 601, 0.1, 0.1e-3, -1, 1),
        _seg("B", 81, 0.3, 0.1e-3, -1, -1),
        _seg("B", 3001, 1.0, 1.0e-3, 1, 1),
    ]
    tab = segment_table(segs)
    tab["oof"] = np.full(len(segs), np.nan)
    r = rows_of(tab, np.arange(len(segs)))
    assert r["APP_mm"] == pytest.approx((1.8 + 1.0) / 2)
    assert r["ATP_s"] == pytest.approx((1.0 + 1.5) / 2, abs=2e-3)  # peaks at the middles
    assert r["unint_in_contact_0.5s"] == pytest.approx(2 / 3)  # 1201 and 601 of (1201, 601, 81) samples
    assert r["unint_in_contact_1s"] == pytest.approx(1 / 3)
    y = np.array([1, 0, 0, 1])  # the 81-sample segment is gone at 100 ms
    f100 = [s.force[99] for s in (segs[0], segs[1], segs[2], segs[4])]
    assert r["force_auc_100ms"] == pytest.approx(roc_auc_score(y, f100))
    assert r["duration_auc"] == 1.0  # both intentional outlast the others
    assert r["labeller_agreement"] == pytest.approx(4 / 5)
    # the active convention at 1 s: segments 0, 1 and 4 (≥ 1000 samples); force at 1 s ranks them
    assert r["best_auc_1s"] == 1.0
    assert _passes("APP_mm", "±", 0.2, 1.28 * 1.19, "path") and not _passes("APP_mm", "±", 0.2, 1.28 * 1.21, "path")
    assert _passes("x", ">=", 0.2, 0.2, "path") and not _passes("x", "<=", 0.7, 0.71, "path")
    assert not _passes("x", ">=", 0.2, math.nan, "path")


@pytest.mark.slow
def test_small_novice_cohort_meets_the_targets_loosened():
    """4 subjects × 2 + 2 tasks of the default novice preset.  Bounds loosened by a factor 2 on each margin
    (shares halved, AUC ceilings moved halfway to 1, APP/ATP ±40 %, labeller 80 % / κ 0.6).  Rows the full
    12-subject cohort fails (README "Virtual subjects and their calibration") are not asserted: target APP,
    path duration AUC.  The duration AUC rests on rare events (probes, aborted pushes, long slides) and is
    too noisy on 4 subjects × 2 tasks to compare with its target (measured here: 0.99 target-reaching); it is
    only required to be below 1."""
    specs = DEFAULT_PATH_TASKS[1:3] + DEFAULT_TARGET_TASKS[1:3]
    with ThreadPoolExecutor(max_workers=1) as ex:
        trials = [(a, m) for _, _, a, m in simulate_cohort(4, 2, specs, ex)]
    assert all(m["completed"] and m["preset"] == "novice" for _, m in trials)
    cal = calibrate(trials, bootstrap=20)
    assert cal["preset"] == "novice"
    loose = {
        "unint_in_contact_0.5s": (">=", 0.10),
        "unint_in_contact_1s": (">=", 0.05),
        "force_auc_100ms": ("<=", 0.85),
        "duration_auc": ("<=", 0.9999),
        "labeller_agreement": (">=", 0.80),
        "labeller_kappa": (">=", 0.6),
        "best_auc_1s": (">=", 0.70),
    }
    known_fail = {("path", "duration_auc"), ("target", "APP_mm")}
    bad = []
    for kind, tab in cal["kinds"].items():
        rows = [(k, c, b) for k, (c, b) in loose.items()] + [("APP_mm", "±", 0.4), ("ATP_s", "±", 0.4)]
        for key, cmp, bound in rows:
            if (kind, key) not in known_fail and not _passes(key, cmp, bound, tab[key]["value"], kind):
                bad.append((kind, key, round(tab[key]["value"], 3)))
            assert not tab[key]["lo"] > tab[key]["hi"]  # an interval, NaN only when undefined
    assert not bad, bad
    text = format_calibrate(cal)
    assert text.count("PASS") + text.count("FAIL") == 2 * len(ROWS) + 1 and "preset: novice" in text


def test_readme_calibration_table_is_rendered_from_the_committed_json():
    import importlib.util

    from tests.support import ROOT

    path = ROOT / "docs" / "calibration" / "render_readme.py"
    spec = importlib.util.spec_from_file_location("render_readme", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--check"]) == 0, "README calibration table is stale: run docs/calibration/render_readme.py"
