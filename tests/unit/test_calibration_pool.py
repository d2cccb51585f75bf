"""The calibration table over several cohorts (backend/calibration_pool.py): the two-level bootstrap against
its closed-form variance, the pooled rows against the rows of the concatenated segments, each cohort's own
table against `calibrate`'s, and the counts over the cohorts."""

from __future__ import annotations

import numpy as np
import pytest

from backend.calibration import ROWS, kind_table, rows_of, segment_table
from backend.calibration_pool import calibrate_cohorts, members_of, pool_tables
from models.evaluation.two_level import two_level_bootstrap, two_level_indices
from tests.unit.test_virtual_calibration import _seg


def test_a_two_level_resample_draws_whole_cohorts_then_whole_subjects():
    members = [[np.array([0, 1]), np.array([2])], [np.array([3]), np.array([4, 5]), np.array([6])]]
    rng = np.random.default_rng(3)
    seen_cohorts = set()
    for _ in range(200):
        idx = two_level_indices(rng, members)
        # each drawn cohort brings as many subjects as it has, each whole: rebuild the draw from the indices
        k, n_subjects = 0, 0
        while k < len(idx):
            c = 0 if idx[k] <= 2 else 1
            s = next(m for m in members[c] if m[0] == idx[k])
            assert list(idx[k : k + len(s)]) == list(s)
            k += len(s)
            n_subjects += 1
            seen_cohorts.add(c)
        assert n_subjects in (4, 5, 6)  # 2 + 2, 2 + 3 or 3 + 3 subjects: two cohorts drawn
    assert seen_cohorts == {0, 1}


def test_the_two_level_variance_of_a_mean_equals_its_closed_form():
    """C cohorts × S subjects, one value each: the resampled mean's variance is (B + W/S)/C, B the variance
    of the cohort means about the grand mean and W the mean within-cohort variance (both 1/n)."""
    C, S = 5, 6
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 1.0, (C, S)) + rng.normal(0.0, 2.0, (C, 1))  # cohorts differ
    members = [[np.array([c * S + s]) for s in range(S)] for c in range(C)]
    flat = x.ravel()
    draws = np.array([flat[two_level_indices(rng, members)].mean() for _ in range(20000)])
    m = x.mean(axis=1)
    want = (np.mean((m - x.mean()) ** 2) + np.mean(x.var(axis=1)) / S) / C
    assert draws.var() == pytest.approx(want, rel=0.05)
    assert draws.mean() == pytest.approx(x.mean(), abs=4 * np.sqrt(want / 20000))


def test_the_two_level_bootstrap_gives_the_point_and_a_percentile_interval_in_range():
    rng = np.random.default_rng(1)
    cohort = np.repeat(np.arange(4), 10)
    subject = np.tile(np.repeat(np.arange(5), 2), 4)
    x = rng.uniform(0.0, 1.0, 40)

    def stat(idx):
        return np.array([x[idx].mean(), np.nan])  # a second figure that is never defined

    point, lo, hi = two_level_bootstrap(stat, cohort, subject, n_resamples=400, seed=2)
    assert point[0] == pytest.approx(x.mean()) and 0.0 <= lo[0] < point[0] < hi[0] <= 1.0
    assert np.isnan(point[1]) and np.isnan(lo[1]) and np.isnan(hi[1])
    again = two_level_bootstrap(stat, cohort, subject, n_resamples=400, seed=2)
    assert np.array_equal(again[1][:1], lo[:1]) and np.array_equal(again[2][:1], hi[:1])  # seeded


def _cohort(seed: int, n_subjects: int) -> dict:
    """A constructed cohort: per subject a long intentional and a shorter unintentional segment (and a
    mislabelled one), sizes drawn from `seed`."""
    rng = np.random.default_rng(seed)
    segs = []
    for i in range(n_subjects):
        s = f"S{i}"
        segs.append(_seg(s, int(rng.integers(1500, 3000)), rng.uniform(0.5, 2), rng.uniform(0.5, 1.5) * 1e-3, 1, 1))
        segs.append(_seg(s, int(rng.integers(150, 1400)), rng.uniform(0.1, 1), rng.uniform(0.1, 0.5) * 1e-3, -1, -1))
        segs.append(_seg(s, int(rng.integers(150, 600)), rng.uniform(0.1, 1), 0.2e-3, -1, int(rng.choice([-1, 1]))))
    tab = segment_table(segs)
    tab["oof"] = np.full(len(segs), np.nan)
    return {"preset": "novice", "tables": {"path": tab}, "sim_s": 100.0, "cpu_s": 1.0}


def test_pooled_rows_are_the_rows_of_all_segments_and_each_cohort_is_its_own_table():
    cohorts = {str(k): _cohort(k, 4 + k) for k in range(3)}
    out = calibrate_cohorts(cohorts, bootstrap=40, seed=0, cohort_bootstrap=30)
    tab = pool_tables([c["tables"]["path"] for c in cohorts.values()])
    assert len(set(tab["subject"].tolist())) == 4 + 5 + 6 == out["kinds"]["path"]["n_subjects"]
    assert [len(m) for m in members_of(tab)] == [4, 5, 6]
    want = rows_of(tab, np.arange(len(tab["y"])))
    own_tables = [kind_table(c["tables"]["path"], "path", 30, np.random.default_rng(0)) for c in cohorts.values()]
    for key, *_ in ROWS:
        r = out["kinds"]["path"][key]
        assert r["value"] == pytest.approx(want[key], nan_ok=True)
        if np.isfinite(r["lo"]):
            assert r["lo"] <= r["hi"]
        own = [t[key] for t in own_tables]
        assert [o["value"] for o in own] == pytest.approx(
            [out["cohorts"][n]["kinds"]["path"][key]["value"] for n in cohorts], nan_ok=True
        )
        assert [o["verdict"] for o in own] == [out["cohorts"][n]["kinds"]["path"][key]["verdict"] for n in cohorts]
        c = r["cohorts"]
        assert c["n"] == 3 and c["meets"] == sum(o["meets"] for o in own)
        assert c["PASS"] + c["undecided"] + c["FAIL"] == 3
    assert out["speed"]["x_real_time_per_core"] == pytest.approx(100.0)
    assert out["bootstrap"] == {"rounds": 40, "seed": 0, "over": "cohorts, then subjects"}


def test_no_cohort_is_refused():
    with pytest.raises(ValueError, match="cohorts"):
        calibrate_cohorts({})
