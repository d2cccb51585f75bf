"""The calibration table: exact on hand-built trials, sensible on a small virtual cohort."""
from __future__ import annotations

import numpy as np
import pytest

from backend.cohorts import calibration, early_force
from device.default_protocol import DEFAULT_PATH_TASKS, DEFAULT_TARGET_TASKS
from device.recorder import COL, N_CHANNELS
from device.virtual.cohort import simulate_cohort
from models.segments import segments_from_trial


def _trial(kind: str, bumps: list[tuple[int, int, float, float, int]], n: int = 6000) -> tuple[np.ndarray, dict]:
    """Samples with rectangular-ish force bumps (start, length, peak force N, peak penetration m, intent)."""
    a = np.zeros((n, N_CHANNELS))
    a[:, COL["t_sim"]] = np.arange(n) * 1e-3
    a[:, COL["intent"]] = -1
    for s, L, f, p, it in bumps:
        shape = np.sin(np.linspace(0, np.pi, L + 2)[1:-1])      # > 0 inside, peak at the middle
        a[s:s + L, COL["fx"]] = f * shape
        a[s:s + L, COL["penetration"]] = p * shape
        a[s:s + L, COL["intent"]] = it
    return a, {"task_kind": kind, "trial_id": 1}


def test_calibration_is_exact_on_constructed_segments():
    trials = [_trial("path", [(100, 2001, 2.0, 1.8e-3, 1), (3000, 1001, 0.5, 0.2e-3, -1), (4500, 401, 0.1, 0.1e-3, -1)])]
    row = calibration(trials)["path"]
    assert row["n_intentional"] == 1 and row["n_unintentional"] == 2
    assert row["APP_mm"] == pytest.approx(1.8, rel=1e-6)
    assert row["ATP_s"] == pytest.approx(1.0, abs=1e-3)                # peak at the middle of 2001 samples
    assert row["APP_ok"] is False                                      # |1.8/1.28 − 1| = 41 % > 30 %
    assert row["ATP_ok"] is True
    # one threshold at 100 ms separates these perfectly: the intentional bump is largest at 100 ms
    assert row["auc_100ms"] == 1.0 and row["balanced_accuracy_100ms"] == 1.0


def test_early_force_uses_the_last_sample_of_short_segments():
    class S:
        force = np.arange(1.0, 41.0)
    assert early_force(S(), 0.1) == 40.0
    S.force = np.arange(1.0, 301.0)
    assert early_force(S(), 0.1) == 100.0


@pytest.mark.slow
def test_small_cohort_calibration_in_a_sensible_range():
    specs = DEFAULT_PATH_TASKS[:3] + DEFAULT_TARGET_TASKS[3:5]
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=1) as ex:
        trials = [(a, m) for _, _, a, m in simulate_cohort(2, 3, specs, ex)]
    assert all(m["completed"] for _, m in trials)
    table = calibration(trials)
    for kind in ("path", "target"):
        row = table[kind]
        assert row["n_intentional"] >= 4 and row["n_unintentional"] >= 2, row
        assert 0.3 < row["APP_mm"] < 4.0 and 0.3 < row["ATP_s"] < 6.0, row
    assert 0.6 < table["path"]["APP_mm"] < 2.5                         # near the thesis's 1.28 mm
    assert 0.4 < table["target"]["APP_mm"] < 1.2                       # near the thesis's 0.75 mm
    assert 0.5 <= table["path"]["auc_100ms"] < 0.97                    # informative, but far from perfect
    # the early force of the two classes overlaps: some intentional segment starts weaker than some
    # unintentional one at 100 ms, in both task kinds
    for kind in ("path", "target"):
        segs = [s for a, m in trials if m["task_kind"] == kind for s in segments_from_trial(a, m)]
        f_int = [early_force(s) for s in segs if s.truth == 1]
        f_un = [early_force(s) for s in segs if s.truth == -1]
        assert min(f_int) < max(f_un), kind
