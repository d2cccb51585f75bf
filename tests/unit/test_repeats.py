"""models.evaluation.repeats: one repeat per (kind, method, seed), leave-one-subject-out folds, and the
mean with its 95 % t-interval over repeats (against scipy.stats.t.interval computed here)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from models.evaluation import repeats as rp
from tests.unit.synthetic_segments import synthetic_segments

SPECS = ("baseline", "contact_time")


@pytest.fixture(scope="module")
def segs():
    return synthetic_segments(24, seed=5, n_subjects=3)  # odd: every subject has both classes


def test_repeat_splits_and_records_its_seeds(segs):
    a = rp.run_repeat(segs, "path", "random", 3, SPECS, n_boot=0)
    b = rp.run_repeat(segs, "path", "random", 4, SPECS, n_boot=0)
    assert a["seed"] == a["init_seed"] == 3 and a["names"] == ["baseline", "contact time"]
    assert a["n_train"] + a["n_validation"] == len(segs) and a["point"] != b["point"]
    np.testing.assert_array_equal(a["point"], rp.run_repeat(segs, "path", "random", 3, SPECS)["point"])  # reproducible
    keys = [tuple(k) for k in a["keys"]]
    assert ("baseline|contact time", "d_tmin", 0.9) in keys and len(keys) == len(a["point"])
    tm = dict(zip(keys, a["point"]))
    assert tm[("baseline|contact time", "d_tmin", 0.9)] == pytest.approx(
        tm[("baseline", "tmin", 0.9)] - tm[("contact time", "tmin", 0.9)]
    )


def test_leave_one_subject_out_holds_out_exactly_one_subject(segs):
    train, val = rp.split(segs, "path", "loso", 2)
    assert {s.subject for s in val} == {"S02"} and "S02" not in {s.subject for s in train}
    with pytest.raises(ValueError, match="seed"):
        rp.split(segs, "path", "loso", 3)


def test_aggregate_is_the_mean_and_t_interval_over_repeats(segs):
    runs = [rp.run_repeat(segs, "path", "subject", r, SPECS) for r in range(4)]
    agg = rp.aggregate(runs)
    assert agg["n_repeats"] == 4 and agg["seeds"] == [0, 1, 2, 3] and agg["skipped"] == []
    k = [tuple(x) for x in runs[0]["keys"]].index(("baseline", "false_alarm", 0.8))
    vals = np.array([r["point"][k] for r in runs])
    row = next(r for r in agg["rows"] if (r["who"], r["figure"], r["at"]) == ("baseline", "false_alarm", 0.8))
    lo, hi = stats.t.interval(0.95, len(vals) - 1, loc=vals.mean(), scale=stats.sem(vals))
    assert row["value"] == pytest.approx(vals.mean()) and row["n"] == 4
    if vals.std() > 0:
        assert (row["lo"], row["hi"]) == pytest.approx((lo, hi))
    one = rp.aggregate(runs[:1])
    assert all(r["lo"] == r["hi"] == r["value"] for r in one["rows"] if r["value"] is not None)


def test_mean_interval_ignores_missing_repeats():
    m, lo, hi, n = rp.mean_interval(np.array([[1.0, np.nan], [3.0, np.nan], [2.0, 5.0]]))
    assert n.tolist() == [3, 1] and m[0] == 2.0 and m[1] == 5.0
    assert (lo[0], hi[0]) == pytest.approx(stats.t.interval(0.95, 2, loc=2.0, scale=stats.sem([1.0, 3.0, 2.0])))
